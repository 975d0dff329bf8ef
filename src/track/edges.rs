//! Lattice lines of a checkerboard fitted to the pixels along them with a forward model of the
//! pixel integral: each pixel is the area of its square on either side of a straight edge
//! (blurred by a Gaussian of fitted width), so sharp, unblurred edges — whose samples alias, and
//! which an interpolating fit such as the symmetry centre cannot place to a hundredth of a pixel —
//! are measured without interpolating the image at all. The junctions are the intersections of
//! the fitted lines.
//!
//! A straight edge through a unit pixel square at signed distance `d` from its centre, with unit
//! normal `n`, covers the fraction `F(d)` of it: the distribution function of `|n_x| U₁ +
//! |n_y| U₂` (`U` uniform on `[-½, ½]`), a trapezoid's. Blurred by a Gaussian of width `σ`, the
//! fraction is `E[F(d - σ Z)]` (8-point Gauss-Hermite quadrature). The pixel integral is linear
//! in radiance, not in the encoded grey level, so the grey values are first decoded with the
//! sRGB curve (the P1's video, Mitsuba and our renderer all encode sRGB; on the Mitsuba frames
//! fitting the encoded values left 0.013 px of bias where the decoded ones leave 0.007). A pixel
//! along lattice line segment `j` is then modelled as `A + B s_j E + Q E²` with `E = 2F - 1`,
//! `s_j = ±1` alternating from segment to segment (the colours swap at every junction), and `Q`
//! absorbing the even part of whatever tone curve remains (another camera curve, the grey
//! conversion of red-white boards), so the model needs neither the colours nor an exact curve.
//! Pixels near a junction, the outline or a parallel line are left out: they see a second edge.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::rings::srgb_to_linear;
use crate::geometry::Point2;
use crate::imgproc::{FrameView, ImageF32};

/// Probabilists' 8-point Gauss-Hermite rule for `E[f(Z)]`, `Z ~ N(0, 1)`: `(√2 xᵢ, wᵢ / √π)`.
const GAUSS_HERMITE: [(f64, f64); 8] = [
    (-4.144_547_186_125_894, 0.000_112_614_538_375_367_77),
    (-2.802_485_861_287_542, 0.009_635_220_120_788_265),
    (-1.636_519_042_435_108, 0.117_239_907_661_759_02),
    (-0.539_079_811_351_375_1, 0.373_012_257_679_077_3),
    (0.539_079_811_351_375_1, 0.373_012_257_679_077_3),
    (1.636_519_042_435_108, 0.117_239_907_661_759_02),
    (2.802_485_861_287_542, 0.009_635_220_120_788_265),
    (4.144_547_186_125_894, 0.000_112_614_538_375_367_77),
];

/// The projection of a unit pixel square onto an edge normal `(nx, ny)`: the larger and smaller
/// of `|nx|`, `|ny|` (`a >= b`), the trapezoid's half-width `h = (a + b) / 2` and its plateau's
/// half-width `p = (a - b) / 2`.
#[inline]
fn trapezoid(nx: f64, ny: f64) -> (f64, f64, f64, f64) {
    let (x, y) = (nx.abs(), ny.abs());
    let (a, b) = if x >= y { (x, y) } else { (y, x) };
    (a, b, 0.5 * (a + b), 0.5 * (a - b))
}

/// The fraction of a unit pixel square on the positive side of an edge at signed distance `d`
/// from its centre, for an edge normal `(nx, ny)` of unit length.
pub fn box_coverage(d: f64, nx: f64, ny: f64) -> f64 {
    let (a, b, h, p) = trapezoid(nx, ny);
    let x = d.abs();
    let upper = if x >= h {
        1.0
    } else if x > p {
        1.0 - (h - x) * (h - x) / (2.0 * a * b)
    } else {
        0.5 + x / a
    };
    if d >= 0.0 { upper } else { 1.0 - upper }
}

/// The derivative of [`box_coverage`] with respect to `d`: the trapezoid density.
fn box_density(d: f64, nx: f64, ny: f64) -> f64 {
    let (a, b, h, p) = trapezoid(nx, ny);
    let x = d.abs();
    if x >= h {
        0.0
    } else if x > p {
        (h - x) / (a * b)
    } else {
        1.0 / a
    }
}

/// [`blurred_coverage`] and its derivatives with respect to `d` and `sigma`.
fn blurred_coverage_grad(d: f64, nx: f64, ny: f64, sigma: f64) -> (f64, f64, f64) {
    if sigma < 1e-3 {
        return (box_coverage(d, nx, ny), box_density(d, nx, ny), 0.0);
    }
    let (mut f, mut fd, mut fs) = (0.0, 0.0, 0.0);
    for &(z, w) in &GAUSS_HERMITE {
        let x = d - sigma * z;
        let dens = box_density(x, nx, ny);
        f += w * box_coverage(x, nx, ny);
        fd += w * dens;
        fs -= w * z * dens;
    }
    (f, fd, fs)
}

/// [`box_coverage`] blurred by a Gaussian of standard deviation `sigma` pixels.
pub fn blurred_coverage(d: f64, nx: f64, ny: f64, sigma: f64) -> f64 {
    if sigma < 1e-3 {
        return box_coverage(d, nx, ny);
    }
    GAUSS_HERMITE
        .iter()
        .map(|&(z, w)| w * box_coverage(d - sigma * z, nx, ny))
        .sum()
}

/// Options of [`refine_lattice_by_lines`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFitOptions {
    /// Starting blur, pixels.
    pub sigma0_px: f64,
    /// Levenberg-Marquardt iterations per line and pass (the pixels are selected again once, with
    /// the fitted line and blur, and fitted again only if they changed).
    pub iterations: usize,
    /// Fewest pixels a line is fitted to.
    pub min_pixels: usize,
    /// A known blur (pixels): held instead of fitted (the optics do not change during a video,
    /// so the tracker fits it in the reference frame only).
    pub fixed_sigma_px: Option<f64>,
}

impl Default for LineFitOptions {
    fn default() -> Self {
        LineFitOptions {
            sigma0_px: 0.3,
            iterations: 12,
            min_pixels: 12,
            fixed_sigma_px: None,
        }
    }
}

/// One fitted line `n · x = rho` (frame pixels) and its blur.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FittedLine {
    /// Unit normal.
    pub normal: [f64; 2],
    /// Offset along the normal, pixels.
    pub rho: f64,
    /// Fitted Gaussian blur, pixels.
    pub sigma: f64,
    /// RMS residual, intensity units.
    pub residual: f64,
    /// Pixels used.
    pub pixels: usize,
}

/// A sample: position relative to the line's midpoint, value, and segment sign.
struct Sample {
    x: f64,
    y: f64,
    v: f64,
    s: f64,
}

/// Where one lattice line is expected: from `a` to `b` (frame pixels; the board's outline at
/// both ends), crossed by other lines at `segments - 1` equally spaced points, `spacing_px`
/// from the parallel lines; pixels within `end_margin_px` of either end are left out.
struct LineSpec {
    a: Point2,
    b: Point2,
    segments: usize,
    spacing_px: f64,
    end_margin_px: f64,
}

/// Fits the line `spec` to the pixels of `img` (whose pixel `(0, 0)` is frame pixel `origin`).
fn fit_line(
    img: &ImageF32,
    origin: (isize, isize),
    spec: &LineSpec,
    o: &LineFitOptions,
) -> Option<FittedLine> {
    let LineSpec {
        a,
        b,
        segments,
        spacing_px,
        end_margin_px,
    } = *spec;
    let len = (b - a).norm();
    if len.is_nan() || len <= 1.0 {
        return None;
    }
    let e = (b - a) / len;
    let mid = Point2::from((a.coords + b.coords) * 0.5);
    let seg_len = len / segments as f64;
    let collect = |phi: f64, rho: f64, sigma: f64| -> Vec<Sample> {
        let n = (phi.cos(), phi.sin());
        let band = (1.0 + 2.5 * sigma).min(0.5 * spacing_px - 0.2);
        let clear = 0.75 + 2.5 * sigma;
        let mut v = Vec::new();
        let (x0, y0) = (
            (a.x.min(b.x) - band - 2.0).floor() as isize,
            (a.y.min(b.y) - band - 2.0).floor() as isize,
        );
        let (x1, y1) = (
            (a.x.max(b.x) + band + 2.0).ceil() as isize,
            (a.y.max(b.y) + band + 2.0).ceil() as isize,
        );
        for py in y0..=y1 {
            for px in x0..=x1 {
                let (ix, iy) = (px - origin.0, py - origin.1);
                if ix < 0 || iy < 0 || ix >= img.width() as isize || iy >= img.height() as isize {
                    continue;
                }
                let (rx, ry) = (px as f64 - mid.x, py as f64 - mid.y);
                let d = n.0 * rx + n.1 * ry - rho;
                if d.abs() > band {
                    continue;
                }
                // Along the line, from the outline at `a`: clear of every crossing.
                let t = e.x * (px as f64 - a.x) + e.y * (py as f64 - a.y);
                let g = t / seg_len;
                let near = (g - g.round()).abs() * seg_len;
                if near < clear || t < end_margin_px || t > len - end_margin_px {
                    continue;
                }
                let j = g.floor() as i64;
                v.push(Sample {
                    x: rx,
                    y: ry,
                    v: f64::from(srgb_to_linear(img.get(ix as usize, iy as usize))),
                    s: if j % 2 == 0 { 1.0 } else { -1.0 },
                });
            }
        }
        v
    };
    let n0 = Vector3::new(-e.y, e.x, 0.0);
    let sigma0 = o.fixed_sigma_px.unwrap_or(o.sigma0_px);
    let mut p = SVector::<f64, 6>::new(0.0, n0.y.atan2(n0.x), 0.0, 0.0, 0.0, sigma0);
    let fit_sigma = if o.fixed_sigma_px.is_some() { 0.0 } else { 1.0 };
    let mut samples = collect(p[1], p[0], p[5]);
    if samples.len() < o.min_pixels {
        return None;
    }
    // Levels from the data: A the mean, B from the sign-weighted mean.
    let nf = samples.len() as f64;
    p[2] = samples.iter().map(|s| s.v).sum::<f64>() / nf;
    p[3] = samples
        .iter()
        .map(|s| {
            let d = p[1].cos() * s.x + p[1].sin() * s.y;
            s.s * d.signum() * (s.v - p[2])
        })
        .sum::<f64>()
        / nf;
    let model = |p: &SVector<f64, 6>, s: &Sample| -> f64 {
        let (c, si) = (p[1].cos(), p[1].sin());
        let d = c * s.x + si * s.y - p[0];
        let e = 2.0 * blurred_coverage(d, c, si, p[5].abs()) - 1.0;
        p[2] + p[3] * s.s * e + p[4] * e * e
    };
    let cost = |p: &SVector<f64, 6>, samples: &[Sample]| -> f64 {
        samples.iter().map(|s| (s.v - model(p, s)).powi(2)).sum()
    };
    // Analytic Jacobian (the edge's direction enters through `d` only: the pixel square's
    // projected profile changes with the angle too slowly to matter for the step).
    let jacobian = |p: &SVector<f64, 6>, s: &Sample| -> (f64, SVector<f64, 6>) {
        let (c, si) = (p[1].cos(), p[1].sin());
        let d = c * s.x + si * s.y - p[0];
        let sig = p[5].abs();
        let (f, fd, fs) = blurred_coverage_grad(d, c, si, sig);
        let e = 2.0 * f - 1.0;
        let m = p[2] + p[3] * s.s * e + p[4] * e * e;
        let de = p[3] * s.s + 2.0 * p[4] * e;
        let j = SVector::<f64, 6>::new(
            -de * 2.0 * fd,
            de * 2.0 * fd * (-si * s.x + c * s.y),
            1.0,
            s.s * e,
            e * e,
            fit_sigma * de * 2.0 * fs * p[5].signum(),
        );
        (m, j)
    };
    for pass in 0..2 {
        let mut lambda = 1e-3;
        let mut c = cost(&p, &samples);
        for _ in 0..o.iterations {
            let mut jtj = SMatrix::<f64, 6, 6>::zeros();
            let mut jtr = SVector::<f64, 6>::zeros();
            for s in &samples {
                let (m, j) = jacobian(&p, s);
                let r = s.v - m;
                jtj += j * j.transpose();
                jtr += j * r;
            }
            let mut improved = false;
            for _ in 0..8 {
                let mut a = jtj;
                for k in 0..6 {
                    a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
                }
                let Some(delta) = a.lu().solve(&jtr) else {
                    lambda *= 10.0;
                    continue;
                };
                let q = p + delta;
                let cq = cost(&q, &samples);
                if cq < c {
                    // Converged when the line moves by under 1e-4 px over its length.
                    let small = delta[0].abs() < 1e-4 && delta[1].abs() < 1e-5;
                    p = q;
                    c = cq;
                    lambda = (lambda * 0.3).max(1e-9);
                    improved = !small;
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        if pass == 0 {
            // Select the pixels again with the fitted line and blur; the same pixels need no
            // second fit.
            let again = collect(p[1], p[0], p[5].abs());
            if again.len() < o.min_pixels {
                return None;
            }
            let same = again.len() == samples.len()
                && again
                    .iter()
                    .zip(&samples)
                    .all(|(a, b)| a.x == b.x && a.y == b.y);
            samples = again;
            if same {
                break;
            }
        }
    }
    let (c, si) = (p[1].cos(), p[1].sin());
    let rho = c * mid.x + si * mid.y + p[0];
    Some(FittedLine {
        normal: [c, si],
        rho,
        sigma: p[5].abs(),
        residual: (cost(&p, &samples) / samples.len() as f64).sqrt(),
        pixels: samples.len(),
    })
}

fn apply(h: &Matrix3<f64>, x: f64, y: f64) -> Point2 {
    let q = h * Vector3::new(x, y, 1.0);
    Point2::new(q.x / q.z, q.y / q.z)
}

fn intersect(l: &FittedLine, m: &FittedLine) -> Option<Point2> {
    let det = l.normal[0] * m.normal[1] - l.normal[1] * m.normal[0];
    if det.abs() < 1e-9 {
        return None;
    }
    Some(Point2::new(
        (l.rho * m.normal[1] - m.rho * l.normal[1]) / det,
        (l.normal[0] * m.rho - m.normal[0] * l.rho) / det,
    ))
}

/// The `k × k` junctions of a board (row-major over lattice index `(i, j)`, `i` fastest) from its
/// `2k` interior lattice lines, each fitted to the pixels along it; `h` maps lattice indices to
/// frame pixels (the outline at indices -1 and `k`). Also returns the lines' median blur.
/// `None` when a line has too few clear pixels (small tiles under a wide blur) or fails.
pub fn refine_lattice_by_lines(
    frame: &dyn FrameView,
    h: &Matrix3<f64>,
    k: usize,
    o: &LineFitOptions,
) -> Option<(Vec<Point2>, f64)> {
    let kf = k as f64;
    let corners = [
        apply(h, -1.0, -1.0),
        apply(h, kf, -1.0),
        apply(h, kf, kf),
        apply(h, -1.0, kf),
    ];
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for c in &corners {
        x0 = x0.min(c.x);
        y0 = y0.min(c.y);
        x1 = x1.max(c.x);
        y1 = y1.max(c.y);
    }
    let m = 6.0;
    let origin = ((x0 - m).floor() as isize, (y0 - m).floor() as isize);
    let w = ((x1 + m).ceil() as isize - origin.0 + 1) as usize;
    let hgt = ((y1 + m).ceil() as isize - origin.1 + 1) as usize;
    let img = frame.crop(origin.0, origin.1, w, hgt);
    let spacing = |a: Point2, b: Point2| (b - a).norm();
    // A single junction's tile comes from its ROI, a few pixels uncertain: keep a quarter of a
    // tile away from the outline (a larger board's lattice gives its outline exactly).
    let end = |a: Point2, b: Point2| {
        if k == 1 {
            0.25 * spacing(a, b) / 2.0
        } else {
            0.0
        }
    };
    let mut us = Vec::with_capacity(k);
    let mut vs = Vec::with_capacity(k);
    for i in 0..k {
        let g = i as f64;
        let (a, b) = (apply(h, g, -1.0), apply(h, g, kf));
        let sp = spacing(apply(h, g, 0.0), apply(h, g + 1.0, 0.0));
        let spec = |a, b, spacing_px| LineSpec {
            a,
            b,
            segments: k + 1,
            spacing_px,
            end_margin_px: end(a, b),
        };
        us.push(fit_line(&img, origin, &spec(a, b, sp), o)?);
        let (a, b) = (apply(h, -1.0, g), apply(h, kf, g));
        let sp = spacing(apply(h, 0.0, g), apply(h, 0.0, g + 1.0));
        vs.push(fit_line(&img, origin, &spec(a, b, sp), o)?);
    }
    let mut junctions = Vec::with_capacity(k * k);
    for v in &vs {
        for u in &us {
            junctions.push(intersect(u, v)?);
        }
    }
    let mut sig: Vec<f64> = us.iter().chain(&vs).map(|l| l.sigma).collect();
    sig.sort_by(f64::total_cmp);
    Some((junctions, sig[sig.len() / 2]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_coverage_is_the_area_of_the_square_on_the_positive_side() {
        // Against a fine grid count of the unit square.
        for &(phi, d) in &[
            (0.0, 0.2),
            (0.3, -0.1),
            (0.7, 0.45),
            (1.2, 0.05),
            (0.05, 0.49),
        ] {
            let (nx, ny) = (f64::cos(phi), f64::sin(phi));
            let n = 2000;
            let mut inside = 0usize;
            for j in 0..n {
                for i in 0..n {
                    let x = (i as f64 + 0.5) / n as f64 - 0.5;
                    let y = (j as f64 + 0.5) / n as f64 - 0.5;
                    if nx * x + ny * y + d > 0.0 {
                        inside += 1;
                    }
                }
            }
            let grid = inside as f64 / (n * n) as f64;
            let exact = box_coverage(d, nx, ny);
            assert!(
                (grid - exact).abs() < 2e-3,
                "phi {phi} d {d}: {grid} vs {exact}"
            );
        }
        // The density is its derivative (the fit's Jacobian), and the blurred pair likewise.
        for &(phi, d) in &[(0.2, 0.1), (0.7, -0.6), (1.0, 0.33), (0.0, 0.2)] {
            let (nx, ny) = (f64::cos(phi), f64::sin(phi));
            let e = 1e-6;
            let num = (box_coverage(d + e, nx, ny) - box_coverage(d - e, nx, ny)) / (2.0 * e);
            assert!(
                (num - box_density(d, nx, ny)).abs() < 1e-6,
                "phi {phi} d {d}"
            );
            let (_, fd, fs) = blurred_coverage_grad(d, nx, ny, 0.4);
            let num_d = (blurred_coverage(d + e, nx, ny, 0.4)
                - blurred_coverage(d - e, nx, ny, 0.4))
                / (2.0 * e);
            let num_s = (blurred_coverage(d, nx, ny, 0.4 + e)
                - blurred_coverage(d, nx, ny, 0.4 - e))
                / (2.0 * e);
            assert!(
                (num_d - fd).abs() < 1e-6 && (num_s - fs).abs() < 1e-6,
                "phi {phi} d {d}"
            );
        }
        assert_eq!(box_coverage(0.0, 0.6, 0.8), 0.5);
        assert_eq!(box_coverage(5.0, 0.6, 0.8), 1.0);
        assert_eq!(box_coverage(-5.0, 1.0, 0.0), 0.0);
    }

    /// A 4 x 4 board (3 x 3 junctions) turned by `yaw` with `tile` px tiles centred at `c`,
    /// rendered by brute force: each pixel the mean of 32 x 32 point samples of the pattern
    /// (black 0.04, white 0.8 linear, on a 0.3 background), sRGB-encoded. Returns the image and
    /// the lattice homography (junction indices to pixels).
    fn board(c: Point2, tile: f64, yaw: f64, size: usize) -> (ImageF32, Matrix3<f64>) {
        let (cs, sn) = (yaw.cos(), yaw.sin());
        let encode = |l: f64| {
            if l <= 0.003_130_8 {
                12.92 * l
            } else {
                1.055 * l.powf(1.0 / 2.4) - 0.055
            }
        };
        let n = 32;
        let mut data = Vec::with_capacity(size * size);
        for py in 0..size {
            for px in 0..size {
                let mut acc = 0.0;
                for j in 0..n {
                    for i in 0..n {
                        let x = px as f64 - 0.5 + (i as f64 + 0.5) / n as f64 - c.x;
                        let y = py as f64 - 0.5 + (j as f64 + 0.5) / n as f64 - c.y;
                        // Board coordinates in tiles, origin at the board's corner.
                        let u = (cs * x + sn * y) / tile + 2.0;
                        let v = (-sn * x + cs * y) / tile + 2.0;
                        acc += if (0.0..4.0).contains(&u) && (0.0..4.0).contains(&v) {
                            if (u.floor() as i64 + v.floor() as i64) % 2 == 0 {
                                0.04
                            } else {
                                0.8
                            }
                        } else {
                            0.3
                        };
                    }
                }
                data.push(encode(acc / (n * n) as f64) as f32);
            }
        }
        // Junction (i, j) at board coordinates (i + 1, j + 1) tiles.
        let h = Matrix3::new(
            tile * cs,
            -tile * sn,
            c.x + tile * (-cs + sn),
            tile * sn,
            tile * cs,
            c.y + tile * (-sn - cs),
            0.0,
            0.0,
            1.0,
        );
        (ImageF32::from_vec(size, size, data).unwrap(), h)
    }

    #[test]
    fn lattice_lines_of_a_sharp_board_give_its_junctions() {
        for &(cx, cy, tile, yaw_deg) in &[
            (30.3, 29.8, 5.5, 3.0),
            (30.0, 30.0, 5.5, 0.0),
            (29.6, 30.45, 4.4, 15.0),
            (30.2, 29.9, 7.8, 31.0),
        ] {
            let c = Point2::new(cx, cy);
            let yaw = f64::to_radians(yaw_deg);
            let (img, h) = board(c, tile, yaw, 60);
            // Start from a lattice 0.3 px and 1 deg off.
            let (cs, sn) = (f64::cos(yaw + 0.017), f64::sin(yaw + 0.017));
            let start = Matrix3::new(
                tile * cs,
                -tile * sn,
                h[(0, 2)] + 0.3,
                tile * sn,
                tile * cs,
                h[(1, 2)] - 0.2,
                0.0,
                0.0,
                1.0,
            );
            let (junctions, sigma) =
                refine_lattice_by_lines(&img, &start, 3, &LineFitOptions::default()).unwrap();
            let mut worst: f64 = 0.0;
            for j in 0..3 {
                for i in 0..3 {
                    let truth = apply(&h, i as f64, j as f64);
                    worst = worst.max((junctions[j * 3 + i] - truth).norm());
                }
            }
            println!("tile {tile} yaw {yaw_deg}: worst junction {worst:.5} px, blur {sigma:.3} px");
            // Measured 0.0000-0.0031 px (the 32 x 32 point samples are themselves 1/64 px
            // coarse); the symmetry fit is 0.01-0.04 px off on such frames
            // (tests/mitsuba_checkerboard.rs).
            assert!(
                worst < 5e-3,
                "tile {tile} yaw {yaw_deg}: worst junction {worst} px"
            );
            assert!(
                sigma < 0.1,
                "tile {tile} yaw {yaw_deg}: blur {sigma} px of a sharp board"
            );
        }
    }

    #[test]
    fn blurred_coverage_is_the_gaussian_average() {
        let (nx, ny, s) = (0.8, 0.6, 0.5);
        for &d in &[-1.0, -0.3, 0.0, 0.2, 0.9] {
            // Trapezoid-rule average over the Gaussian.
            let mut acc = 0.0;
            let m = 4000;
            for i in 0..=m {
                let z = -6.0 + 12.0 * i as f64 / m as f64;
                let w =
                    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt() * 12.0 / m as f64;
                acc += w * box_coverage(d - s * z, nx, ny);
            }
            let q = blurred_coverage(d, nx, ny, s);
            // The 8-point rule on a profile with kinks: within 0.3 % (measured 0.18 % at most),
            // and exactly odd about the edge, so it moves no edge.
            assert!((acc - q).abs() < 3e-3, "d {d}: {acc} vs {q}");
            assert!((q + blurred_coverage(-d, nx, ny, s) - 1.0).abs() < 1e-12);
        }
    }
}
