//! Harris-Stephens corner response, 3 x 3 non-maximum suppression and the quadratic sub-pixel
//! step of the article's Eq. (3).

use super::{ImageF32, reflect101, sobel};

/// The Harris-Stephens response `Γ = det M − k (tr M)²` (article Eq. 1-2) at every pixel.
/// `M` sums `[Ix², IxIy; IxIy, Iy²]` over a `block × block` box window (odd `block`), with `Ix`,
/// `Iy` the 3 x 3 Sobel derivatives divided by 8 (intensity per pixel), borders
/// `BORDER_REFLECT_101`. Up to the constant scale of the gradients this is OpenCV's
/// `cornerHarris(blockSize = block, ksize = 3, k)`.
pub fn harris_response(img: &ImageF32, block: usize, k: f32) -> ImageF32 {
    let (gx, gy) = sobel(img);
    let (w, h) = (img.width(), img.height());
    let r = (block / 2) as isize;
    let mut out = ImageF32::new(w, h, 0.0);
    let s = 1.0 / 64.0;
    for y in 0..h {
        for x in 0..w {
            let (mut a, mut b, mut c) = (0.0f32, 0.0f32, 0.0f32);
            for dy in -r..=r {
                let yy = reflect101(y as isize + dy, h);
                for dx in -r..=r {
                    let xx = reflect101(x as isize + dx, w);
                    let ix = gx.get(xx, yy);
                    let iy = gy.get(xx, yy);
                    a += ix * ix;
                    b += ix * iy;
                    c += iy * iy;
                }
            }
            let (a, b, c) = (a * s, b * s, c * s);
            out.set(x, y, a * c - b * b - k * (a + c) * (a + c));
        }
    }
    out
}

/// The Harris response with MATLAB's conventions (`detectHarrisFeatures` / `cornermetric`):
/// central-difference gradients `[-1 0 1] / 2` (borders replicated), the products summed
/// under a `size × size` Gaussian window of σ = `size / 3` (borders replicated),
/// `Γ = det M − k (tr M)²`.
pub fn harris_response_gaussian(img: &ImageF32, size: usize, k: f32) -> ImageF32 {
    let (w, h) = (img.width(), img.height());
    let mut gx = ImageF32::new(w, h, 0.0);
    let mut gy = ImageF32::new(w, h, 0.0);
    for y in 0..h {
        for x in 0..w {
            let (xi, yi) = (x as isize, y as isize);
            gx.set(
                x,
                y,
                0.5 * (img.get_clamped(xi + 1, yi) - img.get_clamped(xi - 1, yi)),
            );
            gy.set(
                x,
                y,
                0.5 * (img.get_clamped(xi, yi + 1) - img.get_clamped(xi, yi - 1)),
            );
        }
    }
    let r = (size / 2) as isize;
    let sigma = size as f32 / 3.0;
    let mut wts: Vec<f32> = (-r..=r)
        .map(|d| (-(d * d) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let s: f32 = wts.iter().sum();
    wts.iter_mut().for_each(|v| *v /= s);
    let mut out = ImageF32::new(w, h, 0.0);
    for y in 0..h {
        for x in 0..w {
            let (mut a, mut b, mut c) = (0.0f32, 0.0f32, 0.0f32);
            for dy in -r..=r {
                for dx in -r..=r {
                    let wgt = wts[(dy + r) as usize] * wts[(dx + r) as usize];
                    let xx = (x as isize + dx).clamp(0, w as isize - 1) as usize;
                    let yy = (y as isize + dy).clamp(0, h as isize - 1) as usize;
                    let (ix, iy) = (gx.get(xx, yy), gy.get(xx, yy));
                    a += wgt * ix * ix;
                    b += wgt * ix * iy;
                    c += wgt * iy * iy;
                }
            }
            out.set(x, y, a * c - b * b - k * (a + c) * (a + c));
        }
    }
    out
}

/// A local maximum of a response surface at an integer pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResponsePeak {
    /// Column.
    pub x: usize,
    /// Row.
    pub y: usize,
    /// Response value.
    pub response: f32,
}

/// Pixels inside `x0..x1 × y0..y1` (clipped to the image, excluding its outermost ring) whose
/// response is positive and strictly greater than its 8 neighbours... or equal to those that
/// come later in raster order (so a plateau yields one peak), sorted strongest first.
pub fn local_maxima_3x3(
    resp: &ImageF32,
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
) -> Vec<ResponsePeak> {
    let (w, h) = (resp.width(), resp.height());
    let mut peaks = Vec::new();
    for y in y0.max(1)..y1.min(h.saturating_sub(1)) {
        for x in x0.max(1)..x1.min(w.saturating_sub(1)) {
            let v = resp.get(x, y);
            if v <= 0.0 {
                continue;
            }
            let mut is_max = true;
            'n: for dy in -1..=1isize {
                for dx in -1..=1isize {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let u = resp.get((x as isize + dx) as usize, (y as isize + dy) as usize);
                    let later = dy > 0 || (dy == 0 && dx > 0);
                    if u > v || (u == v && !later) {
                        is_max = false;
                        break 'n;
                    }
                }
            }
            if is_max {
                peaks.push(ResponsePeak { x, y, response: v });
            }
        }
    }
    peaks.sort_by(|a, b| {
        b.response
            .total_cmp(&a.response)
            .then((a.y, a.x).cmp(&(b.y, b.x)))
    });
    peaks
}

/// One Newton step `p = p0 − H⁻¹ ∇` (Eq. 3) from the gradient `g = (fx, fy)` and Hessian
/// `(fxx, fxy, fyy)` of a surface at the integer point `p0`. Returns the offset `p − p0`, or
/// `None` when the Hessian is singular or the step leaves the pixel's 3 x 3 neighbourhood
/// (`|offset| > 1` on an axis), where a quadratic model of the surface is not credible.
pub fn newton_offset(g: [f32; 2], hxx: f32, hxy: f32, hyy: f32) -> Option<[f32; 2]> {
    let det = hxx * hyy - hxy * hxy;
    if det.abs() <= f32::EPSILON * (hxx.abs() + hyy.abs() + hxy.abs()).powi(2) || det == 0.0 {
        return None;
    }
    let ox = -(hyy * g[0] - hxy * g[1]) / det;
    let oy = -(-hxy * g[0] + hxx * g[1]) / det;
    (ox.abs() <= 1.0 && oy.abs() <= 1.0 && ox.is_finite() && oy.is_finite()).then_some([ox, oy])
}

/// The quadratic interpolation of a sampled surface at an interior pixel from central differences
/// of its 3 x 3 neighbourhood (`fx = (f₊ − f₋)/2`, `fxx = f₊ − 2f + f₋`,
/// `fxy = (f₊₊ − f₊₋ − f₋₊ + f₋₋)/4`), through [`newton_offset`].
pub fn quadratic_peak_offset(f: &ImageF32, x: usize, y: usize) -> Option<[f32; 2]> {
    let v = |dx: isize, dy: isize| f.get((x as isize + dx) as usize, (y as isize + dy) as usize);
    let fx = 0.5 * (v(1, 0) - v(-1, 0));
    let fy = 0.5 * (v(0, 1) - v(0, -1));
    let fxx = v(1, 0) - 2.0 * v(0, 0) + v(-1, 0);
    let fyy = v(0, 1) - 2.0 * v(0, 0) + v(0, -1);
    let fxy = 0.25 * (v(1, 1) - v(1, -1) - v(-1, 1) + v(-1, -1));
    newton_offset([fx, fy], fxx, fxy, fyy)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadratic_peak_is_exact_on_a_quadratic() {
        // f = -(x - 5.3)^2 - 2 (y - 4.8)^2 + 0.5 (x - 5.3)(y - 4.8): central differences are exact.
        let f = ImageF32::from_fn(10, 10, |x, y| {
            let (a, b) = (x as f32 - 5.3, y as f32 - 4.8);
            -a * a - 2.0 * b * b + 0.5 * a * b
        });
        let o = quadratic_peak_offset(&f, 5, 5).unwrap();
        assert!(
            (o[0] - 0.3).abs() < 1e-4 && (o[1] + 0.2).abs() < 1e-4,
            "{o:?}"
        );
        let peaks = local_maxima_3x3(
            &ImageF32::from_fn(10, 10, |x, y| 100.0 + f.get(x, y)),
            0,
            0,
            10,
            10,
        );
        assert_eq!((peaks[0].x, peaks[0].y), (5, 5));
    }

    #[test]
    fn harris_peaks_on_a_checker_corner_and_not_on_an_edge() {
        // Corner at pixel boundary (9.5, 9.5): the 2 x 2 pixels around it share the maximum.
        let img = ImageF32::from_fn(
            20,
            20,
            |x, y| if (x < 10) == (y < 10) { 200.0 } else { 20.0 },
        );
        let r = harris_response(&img, 3, 0.04);
        let peaks = local_maxima_3x3(&r, 0, 0, 20, 20);
        assert_eq!(peaks.len(), 1);
        assert!((9..=10).contains(&peaks[0].x) && (9..=10).contains(&peaks[0].y));
        // On a straight edge det M = 0: the response is -k tr² < 0.
        assert!(r.get(9, 3) < 0.0);
    }
}
