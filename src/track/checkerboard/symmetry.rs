//! Point symmetry about an X-junction: bicubic samples of a smoothed window and the
//! Gauss-Newton fit of the centre of symmetry (the refined method's corner measurement).

use super::scaled;
use crate::geometry::Point2;
use crate::imgproc::{FrameView, ImageF32, gaussian_blur, gaussian_blur_valid, sobel};

/// Catmull-Rom (Keys, a = −½) bicubic interpolation at `(x, y)`, pixel centres at integers,
/// borders replicated. Its error is third order in the sample spacing, against second order for
/// bilinear interpolation, which matters at c ± d where the two samples sit at different phases.
#[inline]
pub(super) fn sample_cubic(img: &ImageF32, x: f32, y: f32) -> f32 {
    sample_cubic_grad(img, x, y).0
}

/// Keys (a = −½) weights of the four taps at phase `t` in `[0, 1)`, and their derivatives.
#[inline]
fn keys_weights(t: f32) -> ([f32; 4], [f32; 4]) {
    let t2 = t * t;
    let t3 = t2 * t;
    (
        [
            -0.5 * t3 + t2 - 0.5 * t,
            1.5 * t3 - 2.5 * t2 + 1.0,
            -1.5 * t3 + 2.0 * t2 + 0.5 * t,
            0.5 * t3 - 0.5 * t2,
        ],
        [
            -1.5 * t2 + 2.0 * t - 0.5,
            4.5 * t2 - 5.0 * t,
            -4.5 * t2 + 4.0 * t + 0.5,
            1.5 * t2 - t,
        ],
    )
}

/// [`sample_cubic`] and the gradient `(∂/∂x, ∂/∂y)` of the same interpolant, from the same 16
/// taps (read directly when they are inside the image, clamped otherwise).
#[inline]
fn sample_cubic_grad(img: &ImageF32, x: f32, y: f32) -> (f32, f32, f32) {
    let (x0, y0) = (x.floor(), y.floor());
    let ((wx, dwx), (wy, dwy)) = (keys_weights(x - x0), keys_weights(y - y0));
    let (xi, yi) = (x0 as isize, y0 as isize);
    let (w, h) = (img.width() as isize, img.height() as isize);
    let (mut v, mut gx, mut gy) = (0.0f32, 0.0f32, 0.0f32);
    if xi >= 1 && yi >= 1 && xi + 2 < w && yi + 2 < h {
        let stride = img.width();
        let data = img.data();
        for j in 0..4 {
            let base = (yi as usize + j - 1) * stride + xi as usize - 1;
            let r = &data[base..base + 4];
            let row = wx[0] * r[0] + wx[1] * r[1] + wx[2] * r[2] + wx[3] * r[3];
            let rowd = dwx[0] * r[0] + dwx[1] * r[1] + dwx[2] * r[2] + dwx[3] * r[3];
            v += wy[j] * row;
            gx += wy[j] * rowd;
            gy += dwy[j] * row;
        }
    } else {
        for j in 0..4 {
            let (mut row, mut rowd) = (0.0f32, 0.0f32);
            for i in 0..4 {
                let p = img.get_clamped(xi + i as isize - 1, yi + j as isize - 1);
                row += wx[i] * p;
                rowd += dwx[i] * p;
            }
            v += wy[j] * row;
            gx += wy[j] * rowd;
            gy += dwy[j] * row;
        }
    }
    (v, gx, gy)
}

/// A smoothed window of a frame with its gradients, for the symmetry fit.
pub(super) struct SymmetryWindow {
    /// Frame position of the window's pixel (0, 0).
    pub(super) origin: (isize, isize),
    /// The smoothed window.
    pub(super) img: ImageF32,
    /// Sobel/8 gradients of `img` (only for the grid orientation, at detection).
    grads: Option<(ImageF32, ImageF32)>,
}

impl SymmetryWindow {
    pub(super) fn new(
        frame: &dyn FrameView,
        origin: (isize, isize),
        w: usize,
        h: usize,
        sigma: f64,
        with_gradients: bool,
    ) -> Self {
        let crop = frame.crop(origin.0, origin.1, w, h);
        if with_gradients {
            let img = gaussian_blur(&crop, sigma);
            let (gx, gy) = sobel(&img);
            let grads = Some((scaled(&gx, 0.125), scaled(&gy, 0.125)));
            return SymmetryWindow { origin, img, grads };
        }
        // Without gradients (tracking) only the pixels the blur takes from the frame: the
        // window loses the blur's half-width on every side.
        let r = crate::imgproc::gaussian_radius(sigma) as isize * (sigma > 0.0) as isize;
        SymmetryWindow {
            origin: (origin.0 + r, origin.1 + r),
            img: gaussian_blur_valid(&crop, sigma),
            grads: None,
        }
    }

    /// The centre of point symmetry near `start` (frame pixels) over a disk of `radius` pixels;
    /// `None` when the fit is degenerate or wanders more than `radius / 2` away.
    #[cfg(test)]
    pub(super) fn centre(&self, start: Point2, radius: f64) -> Option<Point2> {
        let disk = SymmetryDisk::new(radius);
        self.fit(start, &disk, &mut Vec::new()).map(|(p, _)| p)
    }

    /// The centre of point symmetry near `start` over `disk`, and its asymmetry:
    /// `Σ w r² / Σ w (I − Ī)²` at the solution (0 for a perfectly point-symmetric
    /// neighbourhood, about 2 for an unrelated one).
    pub(super) fn centre_with_quality(
        &self,
        start: Point2,
        disk: &SymmetryDisk,
    ) -> Option<(Point2, f64)> {
        let (p, c) = self.fit(start, disk, &mut Vec::new())?;
        let (cx, cy) = (c.0 as f32, c.1 as f32);
        let (mut sr, mut sw, mut s1, mut s2) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for &(dx, dy, w) in &disk.offsets {
            let a = sample_cubic(&self.img, cx + dx, cy + dy) as f64;
            let b = sample_cubic(&self.img, cx - dx, cy - dy) as f64;
            let w = w as f64;
            sr += w * (a - b) * (a - b);
            sw += 2.0 * w;
            s1 += w * (a + b);
            s2 += w * (a * a + b * b);
        }
        let var = s2 - s1 * s1 / sw;
        (var > 0.0).then(|| (p, sr / var))
    }

    /// The symmetry fit over `disk`: the centre in frame pixels and in window pixels.
    /// `scratch` is working memory (any contents; reused between calls).
    pub(super) fn fit(
        &self,
        start: Point2,
        disk: &SymmetryDisk,
        scratch: &mut Vec<f32>,
    ) -> Option<(Point2, (f64, f64))> {
        let SymmetryDisk {
            r,
            rb,
            side,
            ref offsets,
            ref half_width,
            ref row_width,
        } = *disk;
        let (ox, oy) = (self.origin.0 as f64, self.origin.1 as f64);
        let mut c = (start.x - ox, start.y - oy);
        // Five scratch planes: the rows of the window the box's bicubic taps read, filtered
        // horizontally (`side + 3` rows of `side`, values and derivatives), and the box's values
        // and gradients. Every element read is written first in the same iteration.
        let (rows, plane) = ((side + 3) * side, side * side);
        scratch.resize(2 * rows + 3 * plane, 0.0);
        let (rows_v, rest) = scratch.split_at_mut(rows);
        let (rows_d, rest) = rest.split_at_mut(rows);
        let (val, rest) = rest.split_at_mut(plane);
        let (grad_x, grad_y) = rest.split_at_mut(plane);
        for _ in 0..30 {
            let (cx, cy) = (c.0 as f32, c.1 as f32);
            if cx - r as f32 - 2.0 < 0.0
                || cy - r as f32 - 2.0 < 0.0
                || cx + r as f32 + 2.0 > self.img.width() as f32 - 1.0
                || cy + r as f32 + 2.0 > self.img.height() as f32 - 1.0
            {
                return None;
            }
            let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
            // Every c ± d (integer d) has the phase of c: the bicubic weights and their
            // derivatives are computed once per iteration, and the interpolant and its gradient
            // at every c + d of the disk's bounding box are computed separably, rows first
            // (the same products summed in the same order as 4 x 4 taps per sample; the test
            // above keeps them inside the window).
            let (fx0, fy0) = (cx.floor(), cy.floor());
            let ((wx, dwx), (wy, dwy)) = (keys_weights(cx - fx0), keys_weights(cy - fy0));
            let (ix, iy) = (fx0 as usize, fy0 as usize);
            let stride = self.img.width();
            let data = self.img.data();
            for q in 0..side + 3 {
                let (lo, hi) = (rb - row_width[q], rb + row_width[q] + 1);
                let base = (iy + q - rb - 1) * stride + ix - rb - 1;
                let src = &data[base + lo..base + hi + 3];
                let (hv, hd) = (
                    &mut rows_v[q * side + lo..q * side + hi],
                    &mut rows_d[q * side + lo..q * side + hi],
                );
                for ((v, d), t) in hv.iter_mut().zip(hd.iter_mut()).zip(src.windows(4)) {
                    *v = wx[0] * t[0] + wx[1] * t[1] + wx[2] * t[2] + wx[3] * t[3];
                    *d = dwx[0] * t[0] + dwx[1] * t[1] + dwx[2] * t[2] + dwx[3] * t[3];
                }
            }
            for (s, &hw) in half_width.iter().enumerate() {
                // Only the disk's samples of the row (the offsets read no others).
                let (lo, hi) = (s * side + rb - hw, s * side + rb + hw + 1);
                let n = hi - lo;
                let (v, gx, gy) = (&mut val[lo..hi], &mut grad_x[lo..hi], &mut grad_y[lo..hi]);
                let hv: [&[f32]; 4] = std::array::from_fn(|j| &rows_v[lo + j * side..][..n]);
                let hd: [&[f32]; 4] = std::array::from_fn(|j| &rows_d[lo + j * side..][..n]);
                // Summed from zero in tap order, in registers.
                for x in 0..n {
                    let (mut a, mut b, mut c) = (0.0f32, 0.0f32, 0.0f32);
                    for j in 0..4 {
                        a += wy[j] * hv[j][x];
                        b += wy[j] * hd[j][x];
                        c += dwy[j] * hv[j][x];
                    }
                    v[x] = a;
                    gx[x] = b;
                    gy[x] = c;
                }
            }
            for &(dx, dy, w) in offsets {
                let (ddx, ddy) = (dx as isize, dy as isize);
                // Value and gradient of the same bicubic interpolant at both ends: the
                // Jacobian of the residual is exact, so Gauss-Newton converges in a few steps.
                let at = |sx: isize, sy: isize| {
                    ((sy + rb as isize) * side as isize + sx + rb as isize) as usize
                };
                let (p, m) = (at(ddx, ddy), at(-ddx, -ddy));
                let res = val[p] - val[m];
                let (jx, jy) = (grad_x[p] - grad_x[m], grad_y[p] - grad_y[m]);
                let (w, res, jx, jy) = (w as f64, res as f64, jx as f64, jy as f64);
                a11 += w * jx * jx;
                a12 += w * jx * jy;
                a22 += w * jy * jy;
                b1 += w * jx * res;
                b2 += w * jy * res;
            }
            let det = a11 * a22 - a12 * a12;
            if det <= 1e-12 * (a11 + a22).powi(2) || det == 0.0 {
                return None;
            }
            let step = (-(a22 * b1 - a12 * b2) / det, -(a11 * b2 - a12 * b1) / det);
            let step = (step.0.clamp(-1.0, 1.0), step.1.clamp(-1.0, 1.0));
            c = (c.0 + step.0, c.1 + step.1);
            if step.0 * step.0 + step.1 * step.1 < 1e-8 {
                break;
            }
        }
        let p = Point2::new(c.0 + ox, c.1 + oy);
        if (p - start).norm() > r * 0.5 {
            return None;
        }
        Some((p, c))
    }
}

/// The sample pattern of a symmetry fit of radius `r` (at least 1.5 px), the same for every
/// corner of a board: the half-disk offsets `(dx, dy, weight)` (the other half is their
/// reflection), the disk's bounding box `side = 2 rb + 1`, the disk's half-width in each box
/// row (`dx² + dy² <= r²`, as for the offsets) and the columns each horizontally filtered row is
/// needed for (it feeds box rows `q - 3 ..= q`).
pub(super) struct SymmetryDisk {
    r: f64,
    rb: usize,
    side: usize,
    offsets: Vec<(f32, f32, f32)>,
    half_width: Vec<usize>,
    row_width: Vec<usize>,
}

impl SymmetryDisk {
    pub(super) fn new(radius: f64) -> SymmetryDisk {
        let r = radius.max(1.5);
        let ri = r.ceil() as isize;
        let mut offsets = Vec::with_capacity(((ri + 1) * (2 * ri + 1)) as usize);
        for dy in 0..=ri {
            for dx in -ri..=ri {
                if dy == 0 && dx <= 0 {
                    continue;
                }
                let d2 = (dx * dx + dy * dy) as f64;
                if d2 <= r * r {
                    let w = (1.0 - d2 / (r * r)).powi(2);
                    offsets.push((dx as f32, dy as f32, w as f32));
                }
            }
        }
        let rb = r.floor() as usize;
        let side = 2 * rb + 1;
        let half_width: Vec<usize> = (0..side)
            .map(|s| {
                let dy = s as f64 - rb as f64;
                (0..=rb)
                    .rev()
                    .find(|&dx| (dx * dx) as f64 + dy * dy <= r * r)
                    .unwrap_or(0)
            })
            .collect();
        let row_width: Vec<usize> = (0..side + 3)
            .map(|q| {
                (q.saturating_sub(3)..=q.min(side - 1))
                    .map(|s| half_width[s])
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        SymmetryDisk {
            r,
            rb,
            side,
            offsets,
            half_width,
            row_width,
        }
    }
}

/// Dominant edge orientation mod 90° (radians) of a window, from the fourth harmonic of the
/// gradient direction weighted by the squared gradient magnitude.
pub(super) fn grid_orientation(win: &SymmetryWindow, around: Point2, half: f64) -> f64 {
    let (mut c, mut s) = (0.0f64, 0.0f64);
    let (ox, oy) = win.origin;
    let (wgx, wgy) = win
        .grads
        .as_ref()
        .expect("a window for the orientation has gradients");
    let x0 = ((around.x - half).floor() as isize - ox).max(0) as usize;
    let y0 = ((around.y - half).floor() as isize - oy).max(0) as usize;
    let x1 = (((around.x + half).ceil() as isize - ox) as usize).min(win.img.width() - 1);
    let y1 = (((around.y + half).ceil() as isize - oy) as usize).min(win.img.height() - 1);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (gx, gy) = (wgx.get(x, y) as f64, wgy.get(x, y) as f64);
            let m2 = gx * gx + gy * gy;
            let phi = gy.atan2(gx);
            c += m2 * (4.0 * phi).cos();
            s += m2 * (4.0 * phi).sin();
        }
    }
    s.atan2(c) / 4.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    pub(super) fn bicubic_gradient_is_the_derivative_of_the_interpolant() {
        let img = ImageF32::from_fn(12, 10, |x, y| {
            ((x as f32 * 0.7).sin() + (y as f32 * 0.45).cos() * 0.5) * 0.3 + 0.5
        });
        for &(x, y) in &[(4.3f32, 5.7f32), (5.0, 4.0), (6.91, 3.02), (0.4, 8.8)] {
            let (v, gx, gy) = sample_cubic_grad(&img, x, y);
            let h = 1e-2;
            let nx = (sample_cubic(&img, x + h, y) - sample_cubic(&img, x - h, y)) / (2.0 * h);
            let ny = (sample_cubic(&img, x, y + h) - sample_cubic(&img, x, y - h)) / (2.0 * h);
            assert!(
                (gx - nx).abs() < 2e-3 && (gy - ny).abs() < 2e-3,
                "({x}, {y})"
            );
            // At pixel centres the interpolant passes through the samples.
            if x.fract() == 0.0 && y.fract() == 0.0 {
                assert!((v - img.get(x as usize, y as usize)).abs() < 1e-6);
            }
        }
    }

    #[test]
    pub(super) fn symmetry_fit_sums_the_same_bicubic_samples_as_per_sample_taps() {
        // The fit filters the disk's bounding box separably; each of its Gauss-Newton steps must
        // equal the one summed from [`sample_cubic_grad`] at every c ± d, to the bit (same
        // products, same order). A reference loop of such steps, on an asymmetric image so that
        // every tap counts, and at radii whose boxes reach past the disk.
        let img = ImageF32::from_fn(41, 37, |x, y| {
            let (u, v) = (x as f64 - 19.6, y as f64 - 17.3);
            let (a, b) = (0.8 * u + 0.6 * v, -0.6 * u + 0.8 * v);
            (0.5 + 0.4 * (a / 2.5).tanh() * (b / 3.5).tanh() + 0.002 * u * v.abs()) as f32
        });
        let win = SymmetryWindow {
            origin: (0, 0),
            img: img.clone(),
            grads: None,
        };
        for (start, radius) in [
            ((20.3, 16.9), 5.0),
            ((19.1, 17.8), 6.6),
            ((20.0, 17.0), 3.2),
        ] {
            let disk = SymmetryDisk::new(radius);
            // Scratch memory left dirty by another fit must not matter.
            let mut scratch = vec![f32::NAN; 4096];
            let (p, _) = win
                .fit(Point2::new(start.0, start.1), &disk, &mut scratch)
                .expect("fit");
            let offsets = &disk.offsets;
            let mut c = start;
            for _ in 0..30 {
                let (cx, cy) = (c.0 as f32, c.1 as f32);
                let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
                for &(dx, dy, w) in offsets {
                    let (vp, gxp, gyp) = sample_cubic_grad(
                        &img,
                        cx.floor() + dx + (cx - cx.floor()),
                        cy.floor() + dy + (cy - cy.floor()),
                    );
                    let (vm, gxm, gym) = sample_cubic_grad(
                        &img,
                        cx.floor() - dx + (cx - cx.floor()),
                        cy.floor() - dy + (cy - cy.floor()),
                    );
                    let (w, res) = (w as f64, (vp - vm) as f64);
                    let (jx, jy) = ((gxp - gxm) as f64, (gyp - gym) as f64);
                    a11 += w * jx * jx;
                    a12 += w * jx * jy;
                    a22 += w * jy * jy;
                    b1 += w * jx * res;
                    b2 += w * jy * res;
                }
                let det = a11 * a22 - a12 * a12;
                let step = (-(a22 * b1 - a12 * b2) / det, -(a11 * b2 - a12 * b1) / det);
                let step = (step.0.clamp(-1.0, 1.0), step.1.clamp(-1.0, 1.0));
                c = (c.0 + step.0, c.1 + step.1);
                if step.0 * step.0 + step.1 * step.1 < 1e-8 {
                    break;
                }
            }
            assert_eq!((p.x, p.y), c, "start {start:?}, radius {radius}");
        }
    }

    #[test]
    pub(super) fn symmetry_centre_of_a_smooth_saddle_is_found() {
        // A smooth X-junction at a known sub-pixel position, point-symmetric about it. The
        // Keys interpolation error of the samples moves the fitted centre by (0.002, -0.004)
        // px here (by about 0.01 px with edges half as wide): a wrong tap or phase would be
        // off by tenths of a pixel.
        let (cx, cy) = (20.37f64, 18.81f64);
        let img = ImageF32::from_fn(40, 38, |x, y| {
            let (u, v) = (x as f64 - cx, y as f64 - cy);
            let (a, b) = (0.8 * u + 0.6 * v, -0.6 * u + 0.8 * v);
            (0.5 + 0.4 * (a / 3.0).tanh() * (b / 3.0).tanh()) as f32
        });
        let win = SymmetryWindow {
            origin: (3, -2),
            img: img.clone(),
            grads: None,
        };
        let p = win
            .centre(Point2::new(cx + 3.0 + 0.8, cy - 2.0 - 0.6), 5.0)
            .expect("fit");
        assert!(
            (p.x - (cx + 3.0)).abs() < 0.01 && (p.y - (cy - 2.0)).abs() < 0.01,
            "{p:?}"
        );
    }
}
