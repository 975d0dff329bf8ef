//! Gaussian image pyramids (OpenCV's `pyrDown`).

use super::{ImageF32, reflect101};

/// One pyramid step as OpenCV's `pyrDown`: smoothing by the 5-tap kernel `[1 4 6 4 1] / 16` in
/// each direction (borders `BORDER_REFLECT_101`) and keeping every second pixel. The result is
/// `((w + 1) / 2) × ((h + 1) / 2)`; its pixel `(x, y)` is centred on pixel `(2x, 2y)` of the
/// input, so a position `p` at level 0 is `p / 2^L` at level `L`.
pub fn pyr_down(img: &ImageF32) -> ImageF32 {
    const K: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
    let (w, h) = (img.width(), img.height());
    let (dw, dh) = (w.div_ceil(2), h.div_ceil(2));
    // Horizontal pass at the even columns for every row.
    let mut tmp = vec![0.0f32; dw * h];
    for y in 0..h {
        let row = img.row(y);
        for x in 0..dw {
            let cx = 2 * x;
            tmp[y * dw + x] = if cx >= 2 && cx + 2 < w {
                K[0] * row[cx - 2]
                    + K[1] * row[cx - 1]
                    + K[2] * row[cx]
                    + K[3] * row[cx + 1]
                    + K[4] * row[cx + 2]
            } else {
                let mut acc = 0.0;
                for (i, &k) in K.iter().enumerate() {
                    acc += k * row[reflect101(cx as isize + i as isize - 2, w)];
                }
                acc
            };
        }
    }
    let mut out = ImageF32::new(dw, dh, 0.0);
    for y in 0..dh {
        let cy = 2 * y as isize;
        let dst = &mut out.data_mut()[y * dw..(y + 1) * dw];
        for (i, &k) in K.iter().enumerate() {
            let yy = reflect101(cy + i as isize - 2, h);
            for (d, s) in dst.iter_mut().zip(&tmp[yy * dw..(yy + 1) * dw]) {
                *d += k * s;
            }
        }
    }
    out
}

/// The pyramid `[img, pyr_down(img), ...]` with `levels` reductions (`levels + 1` images),
/// stopping early when a level would be smaller than 2 pixels on a side.
pub fn build_pyramid(img: &ImageF32, levels: usize) -> Vec<ImageF32> {
    build_pyramid_owned(img.clone(), levels)
}

/// [`build_pyramid`] taking the base image by value (no copy of it).
pub fn build_pyramid_owned(img: ImageF32, levels: usize) -> Vec<ImageF32> {
    let mut pyr = vec![img];
    for _ in 0..levels {
        let last = pyr.last().expect("non-empty");
        if last.width() < 4 || last.height() < 4 {
            break;
        }
        let next = pyr_down(last);
        pyr.push(next);
    }
    pyr
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pyr_down_sizes_and_values() {
        let img = ImageF32::from_fn(7, 5, |x, y| (x * x + 3 * y) as f32);
        let d = pyr_down(&img);
        assert_eq!((d.width(), d.height()), (4, 3));
        // Interior pixel (1, 1) is centred on (2, 2): by hand, the kernel applied to x^2 gives
        // x^2 + 1 (variance of [1 4 6 4 1]/16 is 1), and leaves 3y unchanged: 4 + 1 + 6 = 11.
        assert!((d.get(1, 1) - 11.0).abs() < 1e-5);
        // Border (0, 0) reflects: columns [2 1 0 1 2] -> (1*4 + 4*1 + 6*0 + 4*1 + 1*4)/16 = 1;
        // rows [2 1 0 1 2] of 3y -> (6 + 12 + 0 + 12 + 6)/16 = 2.25.
        assert!((d.get(0, 0) - 3.25).abs() < 1e-5);
        assert_eq!(build_pyramid(&img, 3).len(), 2);
    }
}
