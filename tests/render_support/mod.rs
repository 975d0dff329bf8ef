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
    /// A polygon whose bounding box lies in one tile (closed) has that tile's colour.
    fn single_colour(&self, poly: &[Point2]) -> Option<[f64; 3]> {
        if polygon_area(poly) <= 0.0 {
            return None;
        }
        let (xmin, xmax, ymin, ymax) = bounds(poly);
        let h = 0.5 * self.side;
        let t = self.side / self.n as f64;
        if xmin < -h || xmax > h || ymin < -h || ymax > h {
            return None;
        }
        let idx = |v: f64| (((v + h) / t).floor().clamp(0.0, self.n as f64 - 1.0)) as usize;
        let (i, j) = (idx(xmin), idx(ymin));
        let (x0, y0) = (-h + i as f64 * t, -h + j as f64 * t);
        if xmax > x0 + t || ymax > y0 + t {
            return None;
        }
        Some(if (i + j) % 2 == self.dark_parity {
            self.dark
        } else {
            self.light
        })
    }
}

fn bounds(poly: &[Point2]) -> (f64, f64, f64, f64) {
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in poly {
        xmin = xmin.min(p.x);
        xmax = xmax.max(p.x);
        ymin = ymin.min(p.y);
        ymax = ymax.max(p.y);
    }
    (xmin, xmax, ymin, ymax)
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
    /// A polygon inside the square whose distances from the centre (vertices for the
    /// largest, the edges for the smallest) lie between two consecutive circles has that
    /// band's colour.
    fn single_colour(&self, poly: &[Point2]) -> Option<[f64; 3]> {
        if polygon_area(poly) <= 0.0 {
            return None;
        }
        let (xmin, xmax, ymin, ymax) = bounds(poly);
        let h = 0.5 * self.side;
        if xmin < -h || xmax > h || ymin < -h || ymax > h {
            return None;
        }
        let n = poly.len();
        let dmax = poly.iter().map(|p| p.x.hypot(p.y)).fold(0.0, f64::max);
        // The origin inside (all edges turn the same way around it): distance 0.
        let cross = |i: usize| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            a.x * b.y - a.y * b.x
        };
        let inside = (0..n).all(|i| cross(i) >= 0.0) || (0..n).all(|i| cross(i) <= 0.0);
        let dmin = if inside {
            0.0
        } else {
            (0..n)
                .map(|i| {
                    let (a, b) = (poly[i], poly[(i + 1) % n]);
                    let (dx, dy) = (b.x - a.x, b.y - a.y);
                    let l2 = dx * dx + dy * dy;
                    let s = if l2 > 0.0 {
                        (-(a.x * dx + a.y * dy) / l2).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    (a.x + s * dx).hypot(a.y + s * dy)
                })
                .fold(f64::INFINITY, f64::min)
        };
        // Bands from outside in: the square beyond the largest circle, then each disc's colour
        // down to the next circle.
        let mut outer = f64::INFINITY;
        let mut colour = self.square;
        for k in 0..=self.discs.len() {
            let inner = self.discs.get(k).map_or(0.0, |d| d.0);
            if dmin >= inner && dmax <= outer {
                return Some(colour);
            }
            if let Some(&(r, c)) = self.discs.get(k) {
                outer = r;
                colour = c;
            }
        }
        None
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
