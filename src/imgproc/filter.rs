//! Linear filters: separable Gaussian smoothing and the 3 x 3 Sobel gradient.
//!
//! Borders follow OpenCV's default `BORDER_REFLECT_101` (`gfedcb|abcdefgh|gfedcba`), so results
//! match `cv::GaussianBlur` and `cv::Sobel` on the same image.

use super::ImageF32;

/// Index reflected into `0..n` the way OpenCV's `BORDER_REFLECT_101` does.
#[inline]
pub fn reflect101(i: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let period = 2 * (n - 1);
    let mut j = i.rem_euclid(period);
    if j >= n {
        j = period - j;
    }
    j as usize
}

/// A normalised 1-D Gaussian kernel of standard deviation `sigma` and half-width `radius`.
pub fn gaussian_kernel(sigma: f64, radius: usize) -> Vec<f32> {
    let mut k: Vec<f64> = (0..=2 * radius)
        .map(|i| {
            let x = i as f64 - radius as f64;
            (-0.5 * x * x / (sigma * sigma)).exp()
        })
        .collect();
    let s: f64 = k.iter().sum();
    for v in &mut k {
        *v /= s;
    }
    k.into_iter().map(|v| v as f32).collect()
}

/// The kernel half-width OpenCV picks for a float image when `ksize` is 0: `round(8σ + 1) | 1`,
/// halved.
pub fn gaussian_radius(sigma: f64) -> usize {
    let ksize = ((sigma * 8.0 + 1.0).round() as usize) | 1;
    ksize / 2
}

/// Convolves rows then columns with a symmetric 1-D kernel (odd length), borders reflected.
pub fn separable_filter(img: &ImageF32, kx: &[f32], ky: &[f32]) -> ImageF32 {
    let (w, h) = (img.width(), img.height());
    let rx = (kx.len() / 2) as isize;
    let ry = (ky.len() / 2) as isize;
    // Reflected indices, computed once (reflect101 divides; per tap it dominated small images).
    let xs: Vec<usize> = (-rx..w as isize + rx).map(|i| reflect101(i, w)).collect();
    let ys: Vec<usize> = (-ry..h as isize + ry).map(|i| reflect101(i, h)).collect();
    let mut tmp = ImageF32::new(w, h, 0.0);
    let kl = kx.len();
    let r = rx as usize;
    // Interior outputs `x` in `r..w + r - kl + 1` read contiguous taps. They are accumulated tap
    // by tap across the row (each output sums the same products in the same order as a dot
    // product per output would, so the values are identical; this order vectorises).
    let interior = r..(w + r + 1).saturating_sub(kl).max(r);
    for y in 0..h {
        let row = img.row(y);
        let out = &mut tmp.data_mut()[y * w..(y + 1) * w];
        if !interior.is_empty() {
            let o = &mut out[interior.clone()];
            for (i, &k) in kx.iter().enumerate() {
                let src = &row[interior.start - r + i..interior.end - r + i];
                for (d, &v) in o.iter_mut().zip(src) {
                    *d += k * v;
                }
            }
        }
        for x in (0..interior.start.min(w)).chain(interior.end.min(w)..w) {
            let mut acc = 0.0f32;
            for (&k, &xx) in kx.iter().zip(&xs[x..x + kl]) {
                acc += k * row[xx];
            }
            out[x] = acc;
        }
    }
    let mut out = ImageF32::new(w, h, 0.0);
    for y in 0..h {
        for (i, &k) in ky.iter().enumerate() {
            let yy = ys[y + i];
            let src = &tmp.data()[yy * w..(yy + 1) * w];
            let dst = &mut out.data_mut()[y * w..(y + 1) * w];
            for (d, s) in dst.iter_mut().zip(src) {
                *d += k * s;
            }
        }
    }
    out
}

/// The part of [`separable_filter`] that needs no border: the `(w - 2 rx) x (h - 2 ry)` outputs
/// whose taps all lie inside `img` (output `(x, y)` is input `(x + rx, y + ry)`), with the same
/// values, at the cost of those outputs only. Empty when `img` is no larger than the kernel.
pub fn separable_filter_valid(img: &ImageF32, kx: &[f32], ky: &[f32]) -> ImageF32 {
    let (w, h) = (img.width(), img.height());
    let (kl, ml) = (kx.len(), ky.len());
    if w < kl || h < ml {
        return ImageF32::new(0, 0, 0.0);
    }
    let (ow, oh) = (w + 1 - kl, h + 1 - ml);
    let mut tmp = ImageF32::new(ow, h, 0.0);
    for y in 0..h {
        let row = img.row(y);
        let o = &mut tmp.data_mut()[y * ow..(y + 1) * ow];
        for (i, &k) in kx.iter().enumerate() {
            for (d, &v) in o.iter_mut().zip(&row[i..i + ow]) {
                *d += k * v;
            }
        }
    }
    let mut out = ImageF32::new(ow, oh, 0.0);
    for y in 0..oh {
        for (i, &k) in ky.iter().enumerate() {
            let src = &tmp.data()[(y + i) * ow..(y + i + 1) * ow];
            let dst = &mut out.data_mut()[y * ow..(y + 1) * ow];
            for (d, s) in dst.iter_mut().zip(src) {
                *d += k * s;
            }
        }
    }
    out
}

/// Gaussian smoothing with standard deviation `sigma` pixels (OpenCV's kernel size for `sigma`).
pub fn gaussian_blur(img: &ImageF32, sigma: f64) -> ImageF32 {
    if sigma <= 0.0 {
        return img.clone();
    }
    let k = gaussian_kernel(sigma, gaussian_radius(sigma));
    separable_filter(img, &k, &k)
}

/// [`gaussian_blur`] without the border: the outputs at least the kernel's half-width
/// ([`gaussian_radius`]) inside `img`, shifted by it, with the same values
/// ([`separable_filter_valid`]).
pub fn gaussian_blur_valid(img: &ImageF32, sigma: f64) -> ImageF32 {
    if sigma <= 0.0 {
        return img.clone();
    }
    let k = gaussian_kernel(sigma, gaussian_radius(sigma));
    separable_filter_valid(img, &k, &k)
}

/// The 3 x 3 Sobel derivatives `(∂I/∂x, ∂I/∂y)`, unnormalised as in OpenCV
/// (`[-1 0 1] ⊗ [1 2 1]ᵀ`: a unit ramp gives 8).
pub fn sobel(img: &ImageF32) -> (ImageF32, ImageF32) {
    let d = [-1.0f32, 0.0, 1.0];
    let s = [1.0f32, 2.0, 1.0];
    (separable_filter(img, &d, &s), separable_filter(img, &s, &d))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflect101_matches_opencv() {
        // OpenCV: gfedcb|abcdefgh|gfedcba
        let n = 8;
        let got: Vec<usize> = (-6..14).map(|i| reflect101(i, n)).collect();
        assert_eq!(
            got,
            vec![6, 5, 4, 3, 2, 1, 0, 1, 2, 3, 4, 5, 6, 7, 6, 5, 4, 3, 2, 1]
        );
    }

    #[test]
    fn sobel_of_a_ramp_is_eight_times_its_slope() {
        let img = ImageF32::from_fn(9, 7, |x, y| 0.5 * x as f32 - 0.25 * y as f32);
        let (gx, gy) = sobel(&img);
        for y in 1..6 {
            for x in 1..8 {
                assert!((gx.get(x, y) - 4.0).abs() < 1e-5);
                assert!((gy.get(x, y) + 2.0).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn gaussian_preserves_mean_and_linear_ramps() {
        let img = ImageF32::from_fn(40, 30, |x, y| 2.0 + 0.1 * x as f32 + 0.05 * y as f32);
        let b = gaussian_blur(&img, 1.5);
        // Interior of a linear ramp is unchanged by a symmetric normalised kernel.
        for y in 8..22 {
            for x in 8..32 {
                assert!((b.get(x, y) - img.get(x, y)).abs() < 1e-4);
            }
        }
        assert_eq!(gaussian_radius(1.0), 4);
        let k = gaussian_kernel(1.0, 4);
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn separable_filter_is_the_reflected_convolution_at_every_pixel() {
        // Every output, interior and border, against a per-pixel dot product over reflected
        // indices (rows first, taps summed in order: the filter promises these very values),
        // on widths below, at and above the kernel's length.
        let kx = gaussian_kernel(1.3, 4);
        let ky = [0.25f32, 0.5, 0.25];
        for (w, h) in [(3, 5), (9, 4), (10, 2), (37, 11)] {
            let img = ImageF32::from_fn(w, h, |x, y| ((x * 7 + y * 13) % 11) as f32 * 0.1 - 0.3);
            let got = separable_filter(&img, &kx, &ky);
            let (rx, ry) = (kx.len() as isize / 2, ky.len() as isize / 2);
            let row_pass = |x: usize, y: usize| {
                let mut acc = 0.0f32;
                for (i, &k) in kx.iter().enumerate() {
                    acc += k * img.get(reflect101(x as isize + i as isize - rx, w), y);
                }
                acc
            };
            for y in 0..h {
                for x in 0..w {
                    let mut want = 0.0f32;
                    for (j, &k) in ky.iter().enumerate() {
                        want += k * row_pass(x, reflect101(y as isize + j as isize - ry, h));
                    }
                    assert_eq!(got.get(x, y), want, "({x}, {y}) of {w} x {h}");
                }
            }
        }
    }

    #[test]
    fn the_valid_filter_is_the_interior_of_the_full_one() {
        let kx = gaussian_kernel(1.0, 4);
        let ky = [0.2f32, 0.3, 0.5];
        for (w, h) in [(9, 3), (10, 7), (37, 11)] {
            let img = ImageF32::from_fn(w, h, |x, y| ((x * 5 + y * 11) % 13) as f32 * 0.07);
            let full = separable_filter(&img, &kx, &ky);
            let valid = separable_filter_valid(&img, &kx, &ky);
            assert_eq!((valid.width(), valid.height()), (w - 8, h - 2));
            for y in 0..h - 2 {
                for x in 0..w - 8 {
                    assert_eq!(valid.get(x, y), full.get(x + 4, y + 1), "({x}, {y})");
                }
            }
        }
        assert_eq!(
            separable_filter_valid(&ImageF32::new(8, 8, 1.0), &kx, &ky).width(),
            0
        );
    }
}
