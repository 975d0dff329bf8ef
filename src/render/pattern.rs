//! What the renderer needs from a target pattern, and exact planar clipping helpers to answer it.
//!
//! A pattern lives in its own local frame: metres, origin at the target centre, x and y in the
//! plane it is mounted on. The renderer asks for the exact share of a pixel footprint (a convex
//! quadrilateral in that frame) covered by each colour: an analytic box filter, no raster texture.

use crate::geometry::Point2;

/// The exact coverage of a footprint polygon by a pattern.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Coverage {
    /// Σ (linear RGB reflectance × fraction of the polygon's area it covers), over the parts of the
    /// polygon that lie on the target. A polygon entirely on a white tile of reflectance 0.8 gives
    /// `[0.8; 3]`; half on it and half off the target gives `[0.4; 3]`.
    pub covered_rgb: [f64; 3],
    /// The fraction of the polygon's area that is not on the target (the background shows there).
    pub uncovered: f64,
}

impl Coverage {
    /// A polygon that misses the target entirely.
    pub const MISS: Coverage = Coverage {
        covered_rgb: [0.0; 3],
        uncovered: 1.0,
    };
}

/// A target pattern as exact geometry, in its local frame (metres, origin at the centre).
pub trait TargetPattern: Sync + Send {
    /// Half the side of the smallest centred square that holds the whole pattern, metres: the
    /// pattern is empty outside `[-h, h]²`.
    fn half_extent_m(&self) -> f64;
    /// The exact coverage of a convex polygon (either orientation) by the pattern.
    fn coverage(&self, polygon: &[Point2]) -> Coverage;
    /// The linear RGB reflectance of a convex polygon that provably lies wholly on the pattern
    /// inside one colour, or `None` (always allowed: the renderer then integrates the footprint
    /// in finer parts). `Some(rgb)` must mean that [`TargetPattern::coverage`] of the polygon is
    /// `rgb` with nothing uncovered (to rounding). The default answers `None`.
    fn single_colour(&self, polygon: &[Point2]) -> Option<[f64; 3]> {
        let _ = polygon;
        None
    }
}

/// The absolute area of a simple polygon (shoelace formula).
pub fn polygon_area(polygon: &[Point2]) -> f64 {
    signed_area(polygon).abs()
}

/// The signed area of a polygon: positive when its vertices run counter-clockwise (x right, y up).
pub fn signed_area(polygon: &[Point2]) -> f64 {
    let n = polygon.len();
    if n < 3 {
        return 0.0;
    }
    let mut s = 0.0;
    for i in 0..n {
        let a = polygon[i];
        let b = polygon[(i + 1) % n];
        s += a.x * b.y - a.y * b.x;
    }
    0.5 * s
}

/// The part of `polygon` where `normal · p <= offset` (Sutherland-Hodgman against one half-plane).
pub fn clip_half_plane(polygon: &[Point2], normal: [f64; 2], offset: f64) -> Vec<Point2> {
    let n = polygon.len();
    let mut out = Vec::with_capacity(n + 2);
    if n == 0 {
        return out;
    }
    let side = |p: &Point2| normal[0] * p.x + normal[1] * p.y - offset;
    for i in 0..n {
        let a = polygon[i];
        let b = polygon[(i + 1) % n];
        let (sa, sb) = (side(&a), side(&b));
        if sa <= 0.0 {
            out.push(a);
        }
        if (sa < 0.0 && sb > 0.0) || (sa > 0.0 && sb < 0.0) {
            let t = sa / (sa - sb);
            out.push(Point2::new(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)));
        }
    }
    out
}

/// The part of `polygon` inside the axis-aligned rectangle `[x0, x1] × [y0, y1]`.
///
/// The same Sutherland-Hodgman clips as four [`clip_half_plane`] calls (same vertices, same
/// arithmetic), on stack buffers for polygons of up to 8 vertices; a half-plane that holds every
/// vertex is skipped (it would return the polygon unchanged).
pub fn clip_rect(polygon: &[Point2], x0: f64, x1: f64, y0: f64, y1: f64) -> Vec<Point2> {
    let planes = [
        ([-1.0, 0.0], -x0),
        ([1.0, 0.0], x1),
        ([0.0, -1.0], -y0),
        ([0.0, 1.0], y1),
    ];
    // A clip at most doubles the vertex count (a convex polygon gains at most one).
    const CAP: usize = 16;
    let mut a = [Point2::new(0.0, 0.0); CAP];
    let mut b = [Point2::new(0.0, 0.0); CAP];
    let mut n = polygon.len();
    if n > CAP {
        let mut v = polygon.to_vec();
        for (normal, offset) in planes {
            v = clip_half_plane(&v, normal, offset);
        }
        return v;
    }
    a[..n].copy_from_slice(polygon);
    for (stage, &(normal, offset)) in planes.iter().enumerate() {
        if n == 0 {
            break;
        }
        let side = |p: &Point2| normal[0] * p.x + normal[1] * p.y - offset;
        if a[..n].iter().all(|p| side(p) <= 0.0) {
            continue;
        }
        if 2 * n > CAP {
            let mut v = a[..n].to_vec();
            for &(nn, off) in &planes[stage..] {
                v = clip_half_plane(&v, nn, off);
            }
            return v;
        }
        let mut m = 0;
        for i in 0..n {
            let (pa, pb) = (a[i], a[(i + 1) % n]);
            let (sa, sb) = (side(&pa), side(&pb));
            if sa <= 0.0 {
                b[m] = pa;
                m += 1;
            }
            if (sa < 0.0 && sb > 0.0) || (sa > 0.0 && sb < 0.0) {
                let t = sa / (sa - sb);
                b[m] = Point2::new(pa.x + t * (pb.x - pa.x), pa.y + t * (pb.y - pa.y));
                m += 1;
            }
        }
        std::mem::swap(&mut a, &mut b);
        n = m;
    }
    a[..n].to_vec()
}

/// The (unsigned) area of the intersection of a simple polygon with the disc of radius `r` centred
/// at the origin, exact (sum over edges of the signed area of triangle (0, a, b) ∩ disc).
pub fn disc_polygon_area(polygon: &[Point2], r: f64) -> f64 {
    let n = polygon.len();
    if n < 3 || r <= 0.0 {
        return 0.0;
    }
    let mut s = 0.0;
    for i in 0..n {
        s += disc_triangle_signed(polygon[i], polygon[(i + 1) % n], r);
    }
    s.abs()
}

/// Signed area of triangle (origin, a, b) ∩ disc(0, r).
fn disc_triangle_signed(a: Point2, b: Point2, r: f64) -> f64 {
    let r2 = r * r;
    let da = a.x * a.x + a.y * a.y;
    let db = b.x * b.x + b.y * b.y;
    let cross = a.x * b.y - a.y * b.x;
    // Circular sector from direction a to direction b.
    let sector = |p: Point2, q: Point2| {
        let ang = (p.x * q.y - p.y * q.x).atan2(p.x * q.x + p.y * q.y);
        0.5 * r2 * ang
    };
    if da <= r2 && db <= r2 {
        return 0.5 * cross;
    }
    // Intersections of segment a + t (b - a), t in [0, 1], with the circle.
    let d = Point2::new(b.x - a.x, b.y - a.y);
    let qa = d.x * d.x + d.y * d.y;
    if qa == 0.0 {
        return 0.0;
    }
    let qb = a.x * d.x + a.y * d.y;
    let qc = da - r2;
    let disc = qb * qb - qa * qc;
    if disc <= 0.0 {
        return sector(a, b);
    }
    let sq = disc.sqrt();
    let t1 = (-qb - sq) / qa;
    let t2 = (-qb + sq) / qa;
    let at = |t: f64| Point2::new(a.x + t * d.x, a.y + t * d.y);
    let tri = |p: Point2, q: Point2| 0.5 * (p.x * q.y - p.y * q.x);
    if da <= r2 {
        // a inside, b outside: leaves at t2.
        let p = at(t2);
        return tri(a, p) + sector(p, b);
    }
    if db <= r2 {
        // a outside, b inside: enters at t1.
        let p = at(t1);
        return sector(a, p) + tri(p, b);
    }
    // Both outside: the segment may cross the disc.
    if t1 >= 1.0 || t2 <= 0.0 || t1 >= t2 {
        return sector(a, b);
    }
    let p = at(t1.max(0.0));
    let q = at(t2.min(1.0));
    sector(a, p) + tri(p, q) + sector(q, b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(c: [f64; 2], h: f64) -> Vec<Point2> {
        vec![
            Point2::new(c[0] - h, c[1] - h),
            Point2::new(c[0] + h, c[1] - h),
            Point2::new(c[0] + h, c[1] + h),
            Point2::new(c[0] - h, c[1] + h),
        ]
    }

    #[test]
    fn rect_clip_areas() {
        let sq = square([0.0, 0.0], 1.0);
        assert!((polygon_area(&sq) - 4.0).abs() < 1e-15);
        let c = clip_rect(&sq, 0.0, 5.0, -5.0, 0.5);
        assert!((polygon_area(&c) - 1.5).abs() < 1e-15);
        let none = clip_rect(&sq, 2.0, 3.0, 2.0, 3.0);
        assert!(polygon_area(&none) < 1e-15);
        // The same vertices as four half-plane clips.
        let tri = vec![
            Point2::new(-0.7, -0.2),
            Point2::new(1.3, 0.1),
            Point2::new(0.2, 1.4),
        ];
        for r in [
            (-0.5, 0.5, -0.5, 0.5),
            (-2.0, 2.0, -2.0, 2.0),
            (0.0, 0.3, 0.2, 0.9),
        ] {
            let p = clip_half_plane(&tri, [-1.0, 0.0], -r.0);
            let p = clip_half_plane(&p, [1.0, 0.0], r.1);
            let p = clip_half_plane(&p, [0.0, -1.0], -r.2);
            let p = clip_half_plane(&p, [0.0, 1.0], r.3);
            assert_eq!(clip_rect(&tri, r.0, r.1, r.2, r.3), p);
        }
    }

    #[test]
    fn disc_areas_match_closed_forms() {
        let pi = std::f64::consts::PI;
        // A square holding the whole disc: π r².
        let big = square([0.0, 0.0], 2.0);
        assert!((disc_polygon_area(&big, 1.0) - pi).abs() < 1e-12);
        // A square inside the disc: its own area.
        let small = square([0.1, -0.1], 0.3);
        assert!((disc_polygon_area(&small, 1.0) - 0.36).abs() < 1e-12);
        // Half plane x >= 0 clipped to a large square: half the disc; reversed orientation too.
        let mut half = vec![
            Point2::new(0.0, -3.0),
            Point2::new(3.0, -3.0),
            Point2::new(3.0, 3.0),
            Point2::new(0.0, 3.0),
        ];
        assert!((disc_polygon_area(&half, 1.0) - pi / 2.0).abs() < 1e-12);
        half.reverse();
        assert!((disc_polygon_area(&half, 1.0) - pi / 2.0).abs() < 1e-12);
        // Circular segment: x >= d has area r² acos(d/r) - d sqrt(r² - d²).
        let d = 0.37;
        let seg = vec![
            Point2::new(d, -3.0),
            Point2::new(3.0, -3.0),
            Point2::new(3.0, 3.0),
            Point2::new(d, 3.0),
        ];
        let expect = d.acos() - d * (1.0 - d * d).sqrt();
        assert!((disc_polygon_area(&seg, 1.0) - expect).abs() < 1e-12);
        // A square straddling the circle, against a fine numerical integral.
        let q = square([0.8, 0.5], 0.3);
        let n = 2000;
        let mut inside = 0usize;
        for i in 0..n {
            for j in 0..n {
                let x = 0.5 + 0.6 * (i as f64 + 0.5) / n as f64;
                let y = 0.2 + 0.6 * (j as f64 + 0.5) / n as f64;
                if x * x + y * y <= 1.0 {
                    inside += 1;
                }
            }
        }
        let numeric = 0.36 * inside as f64 / (n * n) as f64;
        assert!((disc_polygon_area(&q, 1.0) - numeric).abs() < 1e-4);
    }
}
