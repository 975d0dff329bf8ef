//! Test-local target patterns with exact coverage (the catalogue's `Pattern` implements the same
//! trait at merge), and small helpers shared by the render tests.
#![allow(dead_code)]

use shaketrack::geometry::Point2;
use shaketrack::render::{Coverage, TargetPattern, clip_rect, disc_polygon_area, polygon_area};

/// Linear white of the Mitsuba fixtures (204/255).
pub const WHITE: [f64; 3] = [0.8; 3];
/// Linear black (10/255).
pub const BLACK: [f64; 3] = [10.0 / 255.0; 3];
/// Linear red (153/255, 10/255, 10/255).
pub const RED: [f64; 3] = [0.6, 10.0 / 255.0, 10.0 / 255.0];

/// An n x n checkerboard of side `side` m; tile (i, j) counted from the (-x, -y) corner is
/// `dark` when `(i + j) % 2 == dark_parity`.
pub struct Checker {
    pub n: usize,
    pub side: f64,
    pub dark: [f64; 3],
    pub light: [f64; 3],
    pub dark_parity: usize,
}

impl TargetPattern for Checker {
    fn half_extent_m(&self) -> f64 {
        0.5 * self.side
    }
    fn coverage(&self, poly: &[Point2]) -> Coverage {
        let a = polygon_area(poly);
        if a <= 0.0 {
            return Coverage::MISS;
        }
        let h = 0.5 * self.side;
        let t = self.side / self.n as f64;
        let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in poly {
            xmin = xmin.min(p.x);
            xmax = xmax.max(p.x);
            ymin = ymin.min(p.y);
            ymax = ymax.max(p.y);
        }
        if xmax <= -h || xmin >= h || ymax <= -h || ymin >= h {
            return Coverage::MISS;
        }
        let idx = |v: f64| (((v + h) / t).floor().clamp(0.0, self.n as f64 - 1.0)) as usize;
        let mut rgb = [0.0; 3];
        let mut covered = 0.0;
        for j in idx(ymin)..=idx(ymax) {
            for i in idx(xmin)..=idx(xmax) {
                let x0 = -h + i as f64 * t;
                let y0 = -h + j as f64 * t;
                let part = polygon_area(&clip_rect(poly, x0, x0 + t, y0, y0 + t)) / a;
                if part == 0.0 {
                    continue;
                }
                let c = if (i + j) % 2 == self.dark_parity {
                    self.dark
                } else {
                    self.light
                };
                for k in 0..3 {
                    rgb[k] += c[k] * part;
                }
                covered += part;
            }
        }
        Coverage {
            covered_rgb: rgb,
            uncovered: (1.0 - covered).max(0.0),
        }
    }
}

/// A square of side `side` and colour `square`, with concentric discs (radius, colour), largest
/// first, each painted over the previous.
pub struct Rings {
    pub side: f64,
    pub square: [f64; 3],
    pub discs: Vec<(f64, [f64; 3])>,
}

impl TargetPattern for Rings {
    fn half_extent_m(&self) -> f64 {
        0.5 * self.side
    }
    fn coverage(&self, poly: &[Point2]) -> Coverage {
        let a = polygon_area(poly);
        if a <= 0.0 {
            return Coverage::MISS;
        }
        let h = 0.5 * self.side;
        let sq = clip_rect(poly, -h, h, -h, h);
        let a_sq = polygon_area(&sq);
        if a_sq == 0.0 {
            return Coverage::MISS;
        }
        let areas: Vec<f64> = self
            .discs
            .iter()
            .map(|(r, _)| disc_polygon_area(&sq, *r))
            .collect();
        let mut rgb = [0.0; 3];
        let mut add = |c: [f64; 3], area: f64| {
            for k in 0..3 {
                rgb[k] += c[k] * area / a;
            }
        };
        add(self.square, a_sq - areas.first().copied().unwrap_or(0.0));
        for (i, (_, c)) in self.discs.iter().enumerate() {
            let inner = areas.get(i + 1).copied().unwrap_or(0.0);
            add(*c, areas[i] - inner);
        }
        Coverage {
            covered_rgb: rgb,
            uncovered: (1.0 - a_sq / a).max(0.0),
        }
    }
}

/// Centroid (x, y) of weights `|v - b|` over a `w x h` window whose top-left pixel is `(x0, y0)`,
/// `b` the median of the window's border.
pub fn contrast_centroid(v: &[f64], w: usize, h: usize, x0: f64, y0: f64) -> (f64, f64) {
    let mut border: Vec<f64> = Vec::new();
    for y in 0..h {
        for x in 0..w {
            if x == 0 || y == 0 || x == w - 1 || y == h - 1 {
                border.push(v[y * w + x]);
            }
        }
    }
    border.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let b = border[border.len() / 2];
    let (mut m, mut mx, mut my) = (0.0, 0.0, 0.0);
    for y in 0..h {
        for x in 0..w {
            let wt = (v[y * w + x] - b).abs();
            m += wt;
            mx += wt * (x0 + x as f64);
            my += wt * (y0 + y as f64);
        }
    }
    (mx / m, my / m)
}

/// Centroid of weights `v - b` for a known background level `b` (linear in the image).
pub fn signed_centroid(v: &[f64], w: usize, h: usize, x0: f64, y0: f64, b: f64) -> (f64, f64) {
    let (mut m, mut mx, mut my) = (0.0, 0.0, 0.0);
    for y in 0..h {
        for x in 0..w {
            let wt = v[y * w + x] - b;
            m += wt;
            mx += wt * (x0 + x as f64);
            my += wt * (y0 + y as f64);
        }
    }
    (mx / m, my / m)
}
