//! Canny edge detection (Canny 1986) with sub-pixel edge positions.
//!
//! Pipeline: optional Gaussian smoothing, 3 x 3 Sobel gradients (scaled by 1/8 so that a unit
//! intensity ramp has gradient 1), non-maximum suppression, double threshold with hysteresis
//! (8-connected), then a sub-pixel position for every surviving edge pixel.
//!
//! Sub-pixel positions ([`SubpixelMode`]):
//! - [`SubpixelMode::Devernay`] (default): Devernay's variant (F. Devernay, "A non-maxima
//!   suppression method for edge detection with sub-pixel accuracy", INRIA RR-2724, 1995). The
//!   gradient magnitude is compared with, and a parabola fitted through, the two *integer*
//!   neighbours along the image axis closest to the gradient direction (x when |gx| >= |gy|, else
//!   y). The magnitude profile along an axis is the profile across the edge stretched by 1/cos α,
//!   still symmetric about the edge, so the vertex of the parabola lies on the edge without the
//!   bias that interpolating the magnitude introduces; no interpolation is needed.
//! - [`SubpixelMode::GradientParabola`]: the classical version: magnitudes at ±1 px along the
//!   gradient direction by bilinear interpolation, parabola vertex along the gradient.
//!
//! Pixels on the one-pixel image border are never edges (their neighbours are not all inside).

use super::{ImageF32, gaussian_blur, sobel};

/// How the hysteresis thresholds on the gradient magnitude are chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CannyThresholds {
    /// Fixed thresholds on the gradient magnitude (intensity units per pixel: a unit ramp is 1).
    Absolute {
        /// Weak-edge threshold: pixels at or above it survive when connected to a strong edge.
        low: f32,
        /// Strong-edge threshold.
        high: f32,
    },
    /// MATLAB's automatic rule (`edge(I, 'canny')`): `high` is the `non_edge_fraction` quantile of
    /// the gradient magnitude over the image, `low = low_ratio * high`. On almost noise-free images
    /// that quantile can be at the quantisation level, so `high` is also kept at or above
    /// `min_fraction_of_max` times the largest magnitude (set it to 0 for MATLAB's rule as is).
    Auto {
        /// Fraction of pixels assumed not to be edges (MATLAB: 0.7).
        non_edge_fraction: f32,
        /// `low / high` (MATLAB: 0.4).
        low_ratio: f32,
        /// Floor of `high` as a fraction of the maximum magnitude.
        min_fraction_of_max: f32,
    },
}

impl Default for CannyThresholds {
    fn default() -> Self {
        CannyThresholds::Auto {
            non_edge_fraction: 0.7,
            low_ratio: 0.4,
            min_fraction_of_max: 0.1,
        }
    }
}

/// How an edge pixel's sub-pixel position is computed (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SubpixelMode {
    /// Parabola through the integer neighbours along the axis nearest the gradient (Devernay).
    #[default]
    Devernay,
    /// Parabola through bilinearly interpolated magnitudes at ±1 px along the gradient.
    GradientParabola,
}

/// Options of [`canny`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CannyOptions {
    /// Standard deviation of the Gaussian smoothing in pixels; 0 disables it.
    pub sigma: f64,
    /// Hysteresis thresholds.
    pub thresholds: CannyThresholds,
    /// Sub-pixel localisation.
    pub subpixel: SubpixelMode,
}

impl Default for CannyOptions {
    fn default() -> Self {
        CannyOptions {
            sigma: 1.0,
            thresholds: CannyThresholds::default(),
            subpixel: SubpixelMode::default(),
        }
    }
}

/// One edge point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgePoint {
    /// Sub-pixel position `[x, y]` (OpenCV pixel-centre coordinates of the input image).
    pub position: [f64; 2],
    /// The integer pixel the point was found at.
    pub pixel: [usize; 2],
    /// Unit gradient direction `[nx, ny]` (towards increasing intensity).
    pub direction: [f64; 2],
    /// Gradient magnitude at the pixel (intensity units per pixel).
    pub strength: f32,
}

/// The result of [`canny`]: the edge points in row-major pixel order and the thresholds used.
#[derive(Debug, Clone, PartialEq)]
pub struct CannyEdges {
    /// Edge points, one per edge pixel, in row-major order of their pixels.
    pub points: Vec<EdgePoint>,
    /// Weak threshold used.
    pub low: f32,
    /// Strong threshold used.
    pub high: f32,
}

/// The `q` quantile (0..1) of `values` by the nearest-rank rule on a sorted copy.
fn quantile(values: &[f32], q: f32) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    let k = ((q.clamp(0.0, 1.0) * (v.len() - 1) as f32).round() as usize).min(v.len() - 1);
    let (_, kth, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    *kth
}

/// Canny edges of `img` with sub-pixel positions.
pub fn canny(img: &ImageF32, options: &CannyOptions) -> CannyEdges {
    let (w, h) = (img.width(), img.height());
    if w < 3 || h < 3 {
        return CannyEdges {
            points: Vec::new(),
            low: 0.0,
            high: 0.0,
        };
    }
    let smoothed;
    let src = if options.sigma > 0.0 {
        smoothed = gaussian_blur(img, options.sigma);
        &smoothed
    } else {
        img
    };
    let (mut gx, mut gy) = sobel(src);
    for v in gx.data_mut().iter_mut().chain(gy.data_mut().iter_mut()) {
        *v *= 0.125;
    }
    let (gx, gy) = (gx.data(), gy.data());
    let mag: Vec<f32> = gx
        .iter()
        .zip(gy)
        .map(|(a, b)| (a * a + b * b).sqrt())
        .collect();

    let (low, high) = match options.thresholds {
        CannyThresholds::Absolute { low, high } => (low, high),
        CannyThresholds::Auto {
            non_edge_fraction,
            low_ratio,
            min_fraction_of_max,
        } => {
            let max = mag.iter().copied().fold(0.0f32, f32::max);
            let high = quantile(&mag, non_edge_fraction).max(min_fraction_of_max * max);
            (low_ratio * high, high)
        }
    };

    // Only the gradient-parabola mode samples the magnitude between pixels.
    let magimg = (options.subpixel == SubpixelMode::GradientParabola)
        .then(|| ImageF32::from_vec(w, h, mag.clone()).expect("sizes agree"));
    // Non-maximum suppression; `sub[i]` is the sub-pixel offset found for pixel i.
    let mut keep = vec![false; w * h];
    let mut sub = vec![[0.0f64; 2]; w * h];
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let i = y * w + x;
            let m = mag[i];
            if m < low || m <= 0.0 {
                continue;
            }
            let (ax, ay) = (gx[i], gy[i]);
            let (m_minus, m_plus, step) = match options.subpixel {
                SubpixelMode::Devernay => {
                    if ax.abs() >= ay.abs() {
                        (mag[i - 1], mag[i + 1], [1.0, 0.0])
                    } else {
                        (mag[i - w], mag[i + w], [0.0, 1.0])
                    }
                }
                SubpixelMode::GradientParabola => {
                    let magimg = magimg.as_ref().expect("made for this mode");
                    let (nx, ny) = (ax / m, ay / m);
                    let (xf, yf) = (x as f32, y as f32);
                    (
                        magimg.sample_bilinear(xf - nx, yf - ny),
                        magimg.sample_bilinear(xf + nx, yf + ny),
                        [nx as f64, ny as f64],
                    )
                }
            };
            // Strict on one side, non-strict on the other, so a two-pixel plateau keeps one pixel.
            if !(m > m_minus && m >= m_plus) {
                continue;
            }
            keep[i] = true;
            let denom = m_minus as f64 - 2.0 * m as f64 + m_plus as f64;
            let eta = if denom < 0.0 {
                (0.5 * (m_minus as f64 - m_plus as f64) / denom).clamp(-0.5, 0.5)
            } else {
                0.0
            };
            sub[i] = [eta * step[0], eta * step[1]];
        }
    }

    // Hysteresis: flood from strong pixels through kept pixels, 8-connected.
    let mut edge = vec![false; w * h];
    let mut stack = Vec::new();
    for i in 0..w * h {
        if keep[i] && mag[i] >= high && !edge[i] {
            edge[i] = true;
            stack.push(i);
            while let Some(j) = stack.pop() {
                let (jx, jy) = ((j % w) as isize, (j / w) as isize);
                for dy in -1..=1isize {
                    for dx in -1..=1isize {
                        let (nx, ny) = (jx + dx, jy + dy);
                        if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                            continue;
                        }
                        let k = ny as usize * w + nx as usize;
                        if keep[k] && !edge[k] {
                            edge[k] = true;
                            stack.push(k);
                        }
                    }
                }
            }
        }
    }

    let points = (0..w * h)
        .filter(|&i| edge[i])
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let m = mag[i] as f64;
            EdgePoint {
                position: [x as f64 + sub[i][0], y as f64 + sub[i][1]],
                pixel: [x, y],
                direction: [gx[i] as f64 / m, gy[i] as f64 / m],
                strength: mag[i],
            }
        })
        .collect();
    CannyEdges { points, low, high }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// ∫ sqrt(R² - x²) dx.
    fn prim(r: f64, x: f64) -> f64 {
        let x = x.clamp(-r, r);
        0.5 * (x * (r * r - x * x).max(0.0).sqrt() + r * r * (x / r).asin())
    }

    /// Area of the origin-centred disk of radius `r` inside `{x < xm, y < ym}`, exactly.
    fn quadrant_area(r: f64, xm: f64, ym: f64) -> f64 {
        let xc = xm.clamp(-r, r);
        if ym >= r {
            return 2.0 * (prim(r, xc) - prim(r, -r));
        }
        if ym <= -r {
            return 0.0;
        }
        let s = (r * r - ym * ym).sqrt();
        // Integral of the chord length below `ym` over [a, b].
        let piece = |a: f64, b: f64, inner: bool| -> f64 {
            if b <= a {
                return 0.0;
            }
            if inner {
                // |x| < s: chord from -h to ym.
                ym * (b - a) + prim(r, b) - prim(r, a)
            } else if ym >= 0.0 {
                2.0 * (prim(r, b) - prim(r, a))
            } else {
                0.0
            }
        };
        piece(-r, xc.min(-s), false) + piece(-s, xc.min(s), true) + piece(s, xc, false)
    }

    /// A disk of radius `r` centred at `c`, rendered by exact area coverage: `bg` outside, `fg`
    /// inside, pixel (x, y) covering [x - 0.5, x + 0.5] x [y - 0.5, y + 0.5].
    pub(crate) fn disk_image(
        w: usize,
        h: usize,
        c: [f64; 2],
        r: f64,
        bg: f32,
        fg: f32,
    ) -> ImageF32 {
        ImageF32::from_fn(w, h, |x, y| {
            let (x0, x1) = (x as f64 - 0.5 - c[0], x as f64 + 0.5 - c[0]);
            let (y0, y1) = (y as f64 - 0.5 - c[1], y as f64 + 0.5 - c[1]);
            let a = quadrant_area(r, x1, y1) - quadrant_area(r, x0, y1) - quadrant_area(r, x1, y0)
                + quadrant_area(r, x0, y0);
            bg + (fg - bg) * a as f32
        })
    }

    /// Concentric disks (radii largest first) by exact area coverage: `values[0]` outside,
    /// `values[k + 1]` inside radius `k`.
    pub(crate) fn ring_image(
        w: usize,
        h: usize,
        c: [f64; 2],
        radii: &[f64],
        values: &[f32],
    ) -> ImageF32 {
        let mut img = ImageF32::new(w, h, values[0]);
        for (k, &r) in radii.iter().enumerate() {
            let d = disk_image(w, h, c, r, 0.0, 1.0);
            for (o, v) in img.data_mut().iter_mut().zip(d.data()) {
                *o += (values[k + 1] - values[k]) * v;
            }
        }
        img
    }

    #[test]
    fn coverage_sums_to_the_disk_area() {
        let img = disk_image(40, 40, [19.3, 20.1], 9.7, 0.0, 1.0);
        let sum: f64 = img.data().iter().map(|&v| v as f64).sum();
        assert!(
            (sum - std::f64::consts::PI * 9.7 * 9.7).abs() < 1e-3,
            "{sum}"
        );
        assert_eq!(img.get(19, 20), 1.0);
        assert_eq!(img.get(0, 0), 0.0);
    }

    /// (max |d|, max |d - mean d|, mean d, count) of the radial errors d of the edge points.
    fn radial_errors(mode: SubpixelMode, sigma: f64, r: f64) -> (f64, f64, f64, usize) {
        let c = [32.37, 31.81];
        let img = disk_image(64, 64, c, r, 0.2, 0.8);
        let opts = CannyOptions {
            sigma,
            subpixel: mode,
            ..Default::default()
        };
        let edges = canny(&img, &opts);
        let d: Vec<f64> = edges
            .points
            .iter()
            .map(|p| {
                let (dx, dy) = (p.position[0] - c[0], p.position[1] - c[1]);
                let rho = dx.hypot(dy);
                // The gradient points inwards (the disk is brighter).
                assert!(p.direction[0] * dx / rho + p.direction[1] * dy / rho < -0.95);
                rho - r
            })
            .collect();
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let max = d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let spread = d.iter().fold(0.0f64, |a, v| a.max((v - mean).abs()));
        (max, spread, mean, d.len())
    }

    #[test]
    fn subpixel_edges_lie_on_an_analytic_circle() {
        // sigma = 1 (the default): the points lie on a circle concentric with the disk within
        // 0.03 px, and within 0.05 px of the disk's own circle: smoothing a curved edge moves the
        // gradient maximum inwards by about σ_total² / 2R (σ_total² ≈ σ² + 1/12 + Sobel's 0.5),
        // 0.04 px here, the same all round, so a fitted centre is not biased by it.
        let (max, spread, mean, n) = radial_errors(SubpixelMode::Devernay, 1.0, 20.0);
        // An 8-connected digital circle has about 4√2 R pixels.
        assert!(n > 100, "{n} edge points");
        assert!(spread < 0.03, "spread {spread}");
        assert!(
            max < 0.07 && (-0.05..0.0).contains(&mean),
            "max {max} mean {mean}"
        );
        // No smoothing: no curvature bias, but the parabola on an unsmoothed step "pixel-locks".
        let (max, _, mean, _) = radial_errors(SubpixelMode::Devernay, 0.0, 20.0);
        assert!(max < 0.07 && mean.abs() < 0.02, "max {max} mean {mean}");
        // The bilinear along-gradient variant is worse (interpolating the magnitude biases the
        // vertex with the edge orientation) but still sub-pixel.
        let (max, spread, _, _) = radial_errors(SubpixelMode::GradientParabola, 1.0, 20.0);
        assert!(
            max < 0.15 && spread > 0.03,
            "gradient-parabola max {max} spread {spread}"
        );
    }

    #[test]
    fn thresholds_and_flat_images() {
        let flat = ImageF32::new(20, 20, 0.5);
        assert!(canny(&flat, &CannyOptions::default()).points.is_empty());
        let img = disk_image(40, 40, [20.0, 20.0], 10.0, 0.0, 1.0);
        // An absolute threshold above the largest gradient gives nothing.
        let opts = CannyOptions {
            thresholds: CannyThresholds::Absolute {
                low: 0.9,
                high: 2.0,
            },
            ..Default::default()
        };
        assert!(canny(&img, &opts).points.is_empty());
        // A closed contour: every point has an 8-neighbour edge point on each side.
        let e = canny(&img, &CannyOptions::default());
        for p in &e.points {
            let nb = e
                .points
                .iter()
                .filter(|q| {
                    let dx = q.pixel[0] as isize - p.pixel[0] as isize;
                    let dy = q.pixel[1] as isize - p.pixel[1] as isize;
                    (dx != 0 || dy != 0) && dx.abs() <= 1 && dy.abs() <= 1
                })
                .count();
            assert!(nb >= 2, "open contour at {:?}", p.pixel);
        }
    }
}
