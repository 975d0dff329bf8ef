//! Exact planar polygon operations: areas, Sutherland-Hodgman clipping and the area of a polygon
//! inside a disc: one implementation for the catalogue's target patterns (`scene::targets`, which
//! clips its tile cells in place with scratch buffers of its own), the renderer's footprints
//! (`render::raster`) and its cast shadows (`render::shadow`).

use super::Point2;

/// The absolute area of a simple polygon (shoelace formula).
#[inline]
pub fn polygon_area(polygon: &[Point2]) -> f64 {
    signed_area(polygon).abs()
}

/// The signed area of a polygon: positive when its vertices run counter-clockwise (x right, y up).
#[inline]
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

/// Signed area of `polygon ∩ disc(0, radius)` (positive for a counter-clockwise polygon): the sum
/// over edges of the signed area of the triangle (origin, a, b) intersected with the disc. Exact
/// for any simple polygon.
pub fn disc_signed_area(polygon: &[Point2], radius: f64) -> f64 {
    let n = polygon.len();
    if n < 3 {
        return 0.0;
    }
    (0..n)
        .map(|i| triangle_disc_area(polygon[i], polygon[(i + 1) % n], radius))
        .sum()
}

/// The (unsigned) area of the intersection of a simple polygon with the disc of radius `r` centred
/// at the origin, exact: `|disc_signed_area|`, 0 for `r <= 0`.
#[inline]
pub fn disc_polygon_area(polygon: &[Point2], r: f64) -> f64 {
    if r <= 0.0 {
        return 0.0;
    }
    disc_signed_area(polygon, r).abs()
}

/// Signed area of triangle (origin, a, b) ∩ disc(0, r).
fn triangle_disc_area(a: Point2, b: Point2, r: f64) -> f64 {
    let r2 = r * r;
    let d = b - a;
    // Points of the segment a + s d, s in [0, 1], where it crosses the circle: at s_c ± w
    // about the segment's closest approach s_c to the centre. The closest point is computed
    // as a point, so its distance h keeps full precision when the ends are far from the disc
    // (a shadow outline's vertices can lie 10⁷ radii away); the textbook discriminant
    // `b² − 4ac` of the same roots cancels there and finds crossings that do not exist.
    let qa = d.dot(&d);
    if qa == 0.0 {
        return 0.0;
    }
    let s_c = -(a.x * d.x + a.y * d.y) / qa;
    let c = a + d * s_c;
    let h2 = c.x * c.x + c.y * c.y;
    // Cut parameters and the squared distance of each cut point from the centre (crossings are
    // on the circle by construction: r², not the rounded value).
    let mut cuts = [(0.0f64, a.x * a.x + a.y * a.y); 4];
    let mut m = 1;
    if h2 < r2 {
        let w = ((r2 - h2) / qa).sqrt();
        for s in [s_c - w, s_c + w] {
            if s > 0.0 && s < 1.0 {
                cuts[m] = (s, r2);
                m += 1;
            }
        }
    }
    cuts[m] = (1.0, b.x * b.x + b.y * b.y);
    let mut total = 0.0;
    for k in 0..m {
        let ((s0, n0), (s1, n1)) = (cuts[k], cuts[k + 1]);
        if s1 <= s0 {
            continue;
        }
        let p = a + d * s0;
        let q = a + d * s1;
        let cross = p.x * q.y - p.y * q.x;
        // Without a crossing inside it, a piece is inside the disk exactly when its farthest
        // point, an end, is (a tangent segment with both ends outside is outside).
        if n0.max(n1) <= r2 {
            total += 0.5 * cross;
        } else {
            let dot = p.x * q.x + p.y * q.y;
            total += 0.5 * r2 * cross.atan2(dot);
        }
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random;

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

    #[test]
    fn disc_segments_match_analytic() {
        // A half-plane x >= d (a big rectangle) cuts the circle r in a segment of area
        // r² acos(d/r) - d sqrt(r² - d²).
        let r = 0.09;
        for k in 0..100u64 {
            let d = (random::uniform(random::key(1, "seg", &[k]), 0) * 2.0 - 1.0) * r;
            let poly = vec![
                Point2::new(d, -1.0),
                Point2::new(2.0, -1.0),
                Point2::new(2.0, 1.0),
                Point2::new(d, 1.0),
            ];
            let exact = r * r * (d / r).acos() - d * (r * r - d * d).sqrt();
            let got = disc_signed_area(&poly, r);
            assert!((got - exact).abs() < 1e-13 * r * r, "{d}: {got} vs {exact}");
        }
        // A square inscribed in the circle lies inside: its own area; a square circumscribing
        // it contains the disk: π r².
        let s = r / 2f64.sqrt();
        assert!((disc_signed_area(&square([0.0, 0.0], s), r) - 4.0 * s * s).abs() < 1e-13 * r * r);
        let all = disc_signed_area(&square([0.0, 0.0], r), r);
        let disk = std::f64::consts::PI * r * r;
        assert!((all - disk).abs() < 1e-13 * disk, "{all} vs {disk}");
    }

    #[test]
    fn disc_areas_hold_with_vertices_far_from_the_disc() {
        // The segment x' >= d of the unit disc, cut by a square of half-side L turned by θ (a
        // shadow outline's vertices can lie 10⁷ radii away). Its long edges pass the disc at
        // distance d, where the discriminant `b² − 4ac` of the crossing quadratic cancels: with
        // the roots taken from it this test failed at L = 10⁶ (2e-8 off) and at L = 10⁸ was off
        // by up to 1.56, half the disc.
        for (k, l) in [1e3, 1e6, 1e8, 1e10].into_iter().enumerate() {
            for j in 0..20u64 {
                let key = random::key(3, "far-disc", &[k as u64, j]);
                let d = random::uniform(key, 0) * 1.8 - 0.9;
                let th = random::uniform(key, 1) * std::f64::consts::TAU;
                let (c, sn) = (th.cos(), th.sin());
                let turn = |x: f64, y: f64| Point2::new(c * x - sn * y, sn * x + c * y);
                let poly = vec![turn(d, -l), turn(l, -l), turn(l, l), turn(d, l)];
                let want = d.acos() - d * (1.0 - d * d).sqrt();
                let got = disc_polygon_area(&poly, 1.0);
                // The turned vertices themselves are only good to about ε L.
                let tol = 1e-12 + 1e-15 * l;
                assert!(
                    (got - want).abs() < tol,
                    "L {l} d {d} θ {th}: {got} vs {want}"
                );
            }
        }
    }
}
