//! Cast shadows of the sun: the building, the tower decks and the target pads shade what lies
//! below them, with the penumbra of the sun's disc.
//!
//! A ray from a receiver point `p` towards the direction `d` rises by `Δz` while it moves
//! `Δz · g` horizontally, with `g = d_xy / d_z` its *slope vector*. An occluder is a horizontal
//! convex top face at height `z_top`, either a plate (a tower deck) or the top of a solid with
//! vertical walls down to `z_base` (the building, a target's pad). With `h = z_top − p_z` and
//! `S = (top − p_xy) / h` (the top face scaled into slope space), the ray meets a plate iff
//! `g ∈ S`, and a solid iff `g ∈ μ S` for some `μ ∈ [1, h / (max(z_base, p_z) − p_z)]`: the
//! convex hull of `S` and `μ_max S`.
//!
//! The sun is a uniform disc of angular radius `α` around the direction `s` (elevation `e`). For
//! small `α` its directions fill an ellipse in slope space around `g0 = s_xy / s_z`, of
//! semi-axes `α / sin² e` along the sun's azimuth and `α / sin e` across it (the derivative of
//! `cot e` in elevation, and of the azimuth's arc). The share of the sun an occluder hides is
//! the area of that ellipse inside the occluder's slope-space polygon over the ellipse's area:
//! after the affine map that makes the ellipse a unit disc, an exact disc-polygon intersection
//! (`geometry::disc_polygon_area`). A point sun (`α = 0`) gives hard shadows (a
//! point-in-polygon test).
//!
//! Approximations, stated: the small-angle ellipse (its error is of order `α²`, 2e-5 for the
//! real sun); a uniform disc (no limb darkening); several occluders hide the sum of their
//! shares, capped at the whole sun (exact unless two penumbrae overlap); the building's walls
//! are vertical under the roof's current outline (the lean of the top storeys, a few
//! centimetres over 20 m, moves the shadow of the lower walls by at most that); the moving
//! roof's top is taken level at its corners' mean height. Meshes receive these shadows (at the
//! centre of each sub-footprint, `Renderer::shade_mixed`) but cast none.

use glam::{DVec2, DVec3};

use crate::geometry::Point2;
use crate::geometry::{clip_half_plane, disc_polygon_area, polygon_area};

/// The sun's disc in slope space ([module docs](self)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SunDisc {
    /// The slope of the sun's centre, `s_xy / s_z`.
    g0: DVec2,
    /// Unit horizontal vector along the sun's azimuth, and across it.
    along: DVec2,
    across: DVec2,
    /// Semi-axes of the disc's ellipse along and across the azimuth (0 for a point sun).
    a_along: f64,
    a_across: f64,
}

impl SunDisc {
    /// The disc of a sun in direction `to_sun` (unit, above the horizon) of angular radius
    /// `radius_rad` (0: a point). `None` when the sun is not above the horizon.
    pub(crate) fn new(to_sun: DVec3, radius_rad: f64) -> Option<SunDisc> {
        let s = to_sun.normalize();
        if s.z.is_nan() || s.z <= 1e-6 {
            return None;
        }
        let h = DVec2::new(s.x, s.y);
        let along = if h.length() > 1e-12 {
            h.normalize()
        } else {
            DVec2::X
        };
        Some(SunDisc {
            g0: h / s.z,
            along,
            across: along.perp(),
            a_along: radius_rad.max(0.0) / (s.z * s.z),
            a_across: radius_rad.max(0.0) / s.z,
        })
    }

    /// Whether the sun is a point (hard shadows).
    fn is_point(&self) -> bool {
        self.a_along == 0.0
    }

    /// The largest horizontal distance over which a shadow edge `h` metres below its occluding
    /// edge fades, metres (the ellipse's semi-major axis times `h`).
    pub(crate) fn penumbra_m(&self, h: f64) -> f64 {
        self.a_along.max(self.a_across) * h
    }

    /// Slope-space point `g` in the frame where the disc is the unit disc at the origin.
    #[inline]
    fn unit_coords(self, g: DVec2) -> DVec2 {
        let r = g - self.g0;
        DVec2::new(
            r.dot(self.along) / self.a_along,
            r.dot(self.across) / self.a_across,
        )
    }
}

/// The largest pixel footprint, metres, that [`Occluder::shadow_box`] allows for: 1.5 cm at the
/// article's 55 m, so this holds for any camera within about 900 m.
pub(crate) const FOOTPRINT_M: f64 = 0.25;

/// A horizontal convex top face casting a shadow: a plate, or the top of a solid with vertical
/// walls down to `z_base`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Occluder {
    /// World X, Y of the face's corners, in order around it (either sense).
    pub(crate) top: [DVec2; 4],
    /// Height of the face, metres.
    pub(crate) z_top: f64,
    /// Where its walls end below (`z_top` for a plate), metres.
    pub(crate) z_base: f64,
}

impl Occluder {
    /// The axis-aligned box of world X, Y outside which this occluder leaves a receiver at
    /// height `z` in full sun, and a pixel footprint centred there (at most [`FOOTPRINT_M`]
    /// across) outside a point sun's hard shadow; `None` when it cannot shade that height.
    pub(crate) fn shadow_box(&self, sun: &SunDisc, z: f64) -> Option<(DVec2, DVec2)> {
        let h = self.z_top - z;
        if h.is_nan() || h <= 1e-9 {
            return None;
        }
        let low = self.z_base.max(z) - z;
        let pad = DVec2::splat(1.01 * sun.penumbra_m(h) + FOOTPRINT_M);
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for c in self.top {
            for d in [h, low] {
                let v = c - d * sun.g0;
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        Some((lo - pad, hi + pad))
    }

    /// The share of the sun (0-1) this occluder hides from world point `p`.
    pub(crate) fn hidden_share(&self, sun: &SunDisc, p: DVec3) -> f64 {
        let h = self.z_top - p.z;
        if h.is_nan() || h <= 1e-9 {
            return 0.0;
        }
        let pxy = DVec2::new(p.x, p.y);
        let s: [DVec2; 4] = self.top.map(|c| (c - pxy) / h);
        let low = self.z_base.max(p.z) - p.z;
        // μ_max: a solid down to the receiver's height reaches every slope behind its top; 1e6
        // puts the hull's far side beyond any slope the sun's disc covers (and moves the
        // shadow's outline at the walls' foot by h |g0| / 1e6, 0.02 mm, from the one of
        // `ShadowOutline`, which takes μ_max infinite).
        let mu = if low >= h * (1.0 - 1e-12) {
            1.0
        } else if low <= h * 1e-6 {
            1e6
        } else {
            h / low
        };
        let mut pts = [DVec2::ZERO; 8];
        for i in 0..4 {
            pts[i] = s[i];
            pts[4 + i] = s[i] * mu;
        }
        let n = if mu == 1.0 { 4 } else { 8 };
        let mut hull = [DVec2::ZERO; 16];
        let m = convex_hull(&mut pts[..n], &mut hull);
        let poly = &hull[..m];
        if sun.is_point() {
            return if inside_convex(poly, sun.g0) {
                1.0
            } else {
                0.0
            };
        }
        // Quick answers: the hull's box misses the ellipse's box, or holds it deep inside.
        let r = sun.a_along.max(sun.a_across);
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for v in poly {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        if sun.g0.x + r < lo.x || sun.g0.x - r > hi.x || sun.g0.y + r < lo.y || sun.g0.y - r > hi.y
        {
            return 0.0;
        }
        let mut unit = [DVec2::ZERO; 16];
        for (u, v) in unit.iter_mut().zip(poly) {
            *u = sun.unit_coords(*v);
        }
        (unit_disc_area(&unit[..m]) / std::f64::consts::PI).clamp(0.0, 1.0)
    }
}

/// An occluder's shadow on the receivers at one height, cast along the sun's centre: a convex
/// polygon of world X, Y (the projection of the occluder's solid, or of its plate), with the
/// band around its outline in which the sun's disc is partly hidden. Computed once per instant
/// and receiver plane, it answers most points without [`Occluder::hidden_share`]: those deeper
/// inside than the band (all of the sun hidden) or farther outside (none).
#[derive(Debug, Clone)]
pub(crate) struct ShadowOutline {
    /// The occluder.
    pub(crate) occluder: Occluder,
    /// Outward unit normals and offsets of the outline's edges: inside iff `n · p <= c` for
    /// every edge (the hull of at most 8 points has at most 8).
    edges: [(DVec2, f64); 8],
    n_edges: usize,
    /// Half-width of the penumbra band, metres (0 for a point sun).
    eps: f64,
}

impl ShadowOutline {
    /// The outline of `occluder`'s shadow at receiver height `z`, or `None` when it cannot shade
    /// that height.
    pub(crate) fn new(occluder: &Occluder, sun: &SunDisc, z: f64) -> Option<ShadowOutline> {
        let h = occluder.z_top - z;
        if h.is_nan() || h <= 1e-9 {
            return None;
        }
        let low = occluder.z_base.max(z) - z;
        let mut pts = [DVec2::ZERO; 8];
        for i in 0..4 {
            pts[i] = occluder.top[i] - h * sun.g0;
            pts[4 + i] = occluder.top[i] - low * sun.g0;
        }
        let n = if low >= h * (1.0 - 1e-12) { 4 } else { 8 };
        let mut hull = [DVec2::ZERO; 16];
        let m = convex_hull(&mut pts[..n], &mut hull);
        let mut edges = [(DVec2::ZERO, 0.0); 8];
        for i in 0..m {
            let (a, b) = (hull[i], hull[(i + 1) % m]);
            let d = b - a;
            let nrm = DVec2::new(d.y, -d.x) / d.length();
            edges[i] = (nrm, nrm.dot(a));
        }
        Some(ShadowOutline {
            occluder: *occluder,
            edges,
            n_edges: m,
            eps: if sun.is_point() {
                0.0
            } else {
                1.01 * sun.penumbra_m(h) + 1e-9
            },
        })
    }

    /// `max` over the edges of `n · p − c`: positive outside (a lower bound of the distance to
    /// the outline), else minus the distance to it.
    #[inline]
    fn depth(&self, p: DVec2) -> f64 {
        self.edges[..self.n_edges]
            .iter()
            .map(|(n, c)| n.dot(p) - c)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The share of the sun hidden at world point `p` whose pixel footprint is the quad `q`
    /// (world X, Y on the receiver's plane). The sun's disc is evaluated at `p`, as the rest of
    /// the light; a point sun's hard outline is integrated over the footprint exactly (the
    /// share of the quad inside it), so that its edge is anti-aliased as an area integral.
    pub(crate) fn hidden(&self, sun: &SunDisc, p: DVec3, q: &[DVec2; 4]) -> f64 {
        let c = DVec2::new(p.x, p.y);
        let d = self.depth(c);
        if sun.is_point() {
            let r = q.iter().map(|v| (*v - c).length()).fold(0.0, f64::max);
            if d > r {
                0.0
            } else if d < -r {
                1.0
            } else {
                let quad: Vec<Point2> = q.iter().map(|v| Point2::new(v.x, v.y)).collect();
                let total = polygon_area(&quad);
                if total.is_nan() || total <= 0.0 {
                    return if d <= 0.0 { 1.0 } else { 0.0 };
                }
                let mut piece = quad;
                for (n, off) in &self.edges[..self.n_edges] {
                    piece = clip_half_plane(&piece, [n.x, n.y], *off);
                    if piece.is_empty() {
                        return 0.0;
                    }
                }
                (polygon_area(&piece) / total).clamp(0.0, 1.0)
            }
        } else if d > self.eps {
            0.0
        } else if d < -self.eps {
            1.0
        } else {
            self.occluder.hidden_share(sun, p)
        }
    }
}

/// The convex hull of `pts` (counter-clockwise, no repeated point) written to `out`; returns
/// its vertex count. Andrew's monotone chain.
fn convex_hull(pts: &mut [DVec2], out: &mut [DVec2; 16]) -> usize {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut k = 0;
    for &p in pts.iter() {
        while k >= 2 && cross(out[k - 2], out[k - 1], p) <= 0.0 {
            k -= 1;
        }
        out[k] = p;
        k += 1;
    }
    let lower = k + 1;
    for &p in pts.iter().rev().skip(1) {
        while k >= lower && cross(out[k - 2], out[k - 1], p) <= 0.0 {
            k -= 1;
        }
        out[k] = p;
        k += 1;
    }
    k - 1
}

/// Whether `q` lies inside (or on) the counter-clockwise convex polygon `poly`.
fn inside_convex(poly: &[DVec2], q: DVec2) -> bool {
    if poly.len() < 3 {
        return false;
    }
    (0..poly.len()).all(|i| {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        (b - a).perp_dot(q - a) >= 0.0
    })
}

/// The area of the unit disc at the origin inside the polygon `poly` (the renderer's exact
/// disc-polygon intersection, [`crate::geometry::disc_polygon_area`]).
fn unit_disc_area(poly: &[DVec2]) -> f64 {
    let mut pts = [Point2::origin(); 16];
    for (p, v) in pts.iter_mut().zip(poly) {
        *p = Point2::new(v.x, v.y);
    }
    disc_polygon_area(&pts[..poly.len()], 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::f64::consts::PI;

    /// The share of a uniform disc of directions (angular radius `alpha` around `s`) whose rays
    /// from `p` meet the box `[lo, hi]` (slab test), by stratified sampling of the disc: an
    /// independent path from the slope-space construction.
    fn hidden_by_ray_casting(p: DVec3, s: DVec3, alpha: f64, lo: DVec3, hi: DVec3) -> f64 {
        let s = s.normalize();
        let e1 = s.cross(DVec3::Z).normalize();
        let e2 = s.cross(e1);
        let n = 400;
        let (mut hit, mut total) = (0u64, 0u64);
        for j in 0..n {
            for i in 0..n {
                let u = 2.0 * (i as f64 + 0.5) / n as f64 - 1.0;
                let v = 2.0 * (j as f64 + 0.5) / n as f64 - 1.0;
                if u * u + v * v > 1.0 {
                    continue;
                }
                total += 1;
                // A uniform disc of directions: rotate s by the angle (u, v) α.
                let (a, b) = (u * alpha, v * alpha);
                let d = (s * (1.0 - 0.5 * (a * a + b * b)) + e1 * a + e2 * b).normalize();
                let (mut t0, mut t1) = (1e-9f64, f64::INFINITY);
                let mut ok = true;
                for k in 0..3 {
                    let (o, dk) = (p[k], d[k]);
                    if dk.abs() < 1e-15 {
                        if o < lo[k] || o > hi[k] {
                            ok = false;
                        }
                        continue;
                    }
                    let (mut ta, mut tb) = ((lo[k] - o) / dk, (hi[k] - o) / dk);
                    if ta > tb {
                        std::mem::swap(&mut ta, &mut tb);
                    }
                    t0 = t0.max(ta);
                    t1 = t1.min(tb);
                }
                if ok && t0 <= t1 {
                    hit += 1;
                }
            }
        }
        hit as f64 / total as f64
    }

    fn rect(lo: DVec2, hi: DVec2) -> [DVec2; 4] {
        [lo, DVec2::new(hi.x, lo.y), hi, DVec2::new(lo.x, hi.y)]
    }

    #[test]
    fn unit_disc_area_of_hulls_matches_sampling() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for _ in 0..40 {
            let mut pts: Vec<DVec2> = (0..6)
                .map(|_| DVec2::new(rng.random_range(-1.6..1.6), rng.random_range(-1.6..1.6)))
                .collect();
            let mut hull = [DVec2::ZERO; 16];
            let m = convex_hull(&mut pts, &mut hull);
            let poly = &hull[..m];
            let n = 1000;
            let mut inside = 0u64;
            for j in 0..n {
                for i in 0..n {
                    let q = DVec2::new(
                        2.0 * (i as f64 + 0.5) / n as f64 - 1.0,
                        2.0 * (j as f64 + 0.5) / n as f64 - 1.0,
                    );
                    if q.length_squared() <= 1.0 && inside_convex(poly, q) {
                        inside += 1;
                    }
                }
            }
            let sampled = inside as f64 * 4.0 / (n * n) as f64;
            let exact = unit_disc_area(poly);
            assert!(
                (exact - sampled).abs() < 4e-3,
                "{exact} vs {sampled} for {poly:?}"
            );
        }
    }

    #[test]
    fn convex_hull_of_a_square_and_its_scaled_copy() {
        let mut pts = [
            DVec2::new(1.0, 1.0),
            DVec2::new(2.0, 1.0),
            DVec2::new(2.0, 2.0),
            DVec2::new(1.0, 2.0),
            DVec2::new(3.0, 3.0),
            DVec2::new(6.0, 3.0),
            DVec2::new(6.0, 6.0),
            DVec2::new(3.0, 6.0),
        ];
        let mut hull = [DVec2::ZERO; 16];
        let m = convex_hull(&mut pts, &mut hull);
        // The hull is (1,1) (2,1) (6,3) (6,6) (3,6) (1,2): (2,2) and (3,3) are inside it. Its
        // area: the 5 x 5 box less two corner triangles of 4 m² each.
        assert_eq!(m, 6, "{:?}", &hull[..m]);
        let area: f64 = (0..m)
            .map(|i| hull[i].perp_dot(hull[(i + 1) % m]))
            .sum::<f64>()
            * 0.5;
        assert!((area - 17.0).abs() < 1e-12, "{area}");
    }

    /// `occ.hidden_share` and ray casting through the box `[lo, hi]` at `p`, when `p` is in the
    /// penumbra (ray casting finds the disc neither wholly hidden nor wholly visible).
    fn in_penumbra(
        occ: &Occluder,
        sun: &SunDisc,
        (s, alpha): (DVec3, f64),
        (lo, hi): (DVec3, DVec3),
        p: DVec3,
    ) -> Option<(f64, f64)> {
        let want = hidden_by_ray_casting(p, s, alpha, lo, hi);
        (want != 0.0 && want != 1.0).then(|| (occ.hidden_share(sun, p), want))
    }

    /// The building (a solid box) and a plate, each against ray casting over the sun's disc, at
    /// points spread over their penumbrae, for a low, a middle and a high sun.
    #[test]
    fn hidden_share_matches_ray_casting_through_the_penumbra() {
        let alpha = 0.2665f64.to_radians() * 4.0; // a wide sun so the penumbra is well sampled
        let building = Occluder {
            top: rect(DVec2::new(-5.26, -5.23), DVec2::new(5.26, 5.23)),
            z_top: 20.73,
            z_base: 0.0,
        };
        let building_box = (DVec3::new(-5.26, -5.23, 0.0), DVec3::new(5.26, 5.23, 20.73));
        let deck = Occluder {
            top: rect(DVec2::new(15.3, 6.3), DVec2::new(17.7, 8.7)),
            z_top: 16.5,
            z_base: 16.5,
        };
        let deck_box = (
            DVec3::new(15.3, 6.3, 16.5 - 1e-9),
            DVec3::new(17.7, 8.7, 16.5),
        );
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        // A point at `u` of the way from the foot of a vertical edge above `c` to its top's
        // shadow on the plane `z` (u = 1: a top corner's shadow), moved across the outline by up
        // to 1.5 penumbra widths.
        let mut near_edge = |sun: &SunDisc, c: DVec2, z_top: f64, u: f64| {
            let z = if rng.random_bool(0.5) { 0.0 } else { 3.0 };
            let h = u * (z_top - z);
            let jitter = DVec2::new(rng.random_range(-1.5..1.5), rng.random_range(-1.5..1.5));
            let p = c - h * sun.g0 + jitter * sun.penumbra_m(h);
            DVec3::new(p.x, p.y, z)
        };
        for (el, az) in [(30.0f64, 200.0f64), (50.0, 225.0), (75.0, 100.0)] {
            let (e, a) = (el.to_radians(), az.to_radians());
            let s = DVec3::new(e.cos() * a.sin(), e.cos() * a.cos(), e.sin());
            let sun = SunDisc::new(s, alpha).unwrap();
            // Points along the shadow's outline: a top corner's shadow, moved across the edge.
            for (occ, bx) in [(building, building_box), (deck, deck_box)] {
                let mut checked = 0;
                for k in 0..400 {
                    let p = near_edge(&sun, occ.top[k % 4], occ.z_top, 1.0);
                    if let Some((got, want)) = in_penumbra(&occ, &sun, (s, alpha), bx, p) {
                        checked += 1;
                        assert!(
                            (got - want).abs() < 0.012,
                            "el {el} az {az}: {got} vs {want} at {p} ({occ:?})"
                        );
                    }
                }
                assert!(checked > 50, "only {checked} points in the penumbra");
            }
            // Points along the shadows of the building's vertical edges, moved across them, for
            // the wide sun and the real one: the outline there has vertices far from the sun's
            // disc in its unit coordinates (the wall's shadow runs off to the horizon: 10⁸ radii
            // for the real sun). A disc-polygon area that took its crossings from the
            // discriminant of a quadratic passed the corners above but gave areas over π here,
            // and up to 37 DN of error along a 650 px penumbra of the default scene's 4K frame.
            for alpha in [alpha, 0.2665f64.to_radians()] {
                let sun = SunDisc::new(s, alpha).unwrap();
                let mut checked = 0;
                for k in 0..300 {
                    let u = 0.05 + 0.9 * (k as f64 + 0.5) / 300.0;
                    let p = near_edge(&sun, building.top[k % 4], building.z_top, u);
                    if let Some((got, want)) =
                        in_penumbra(&building, &sun, (s, alpha), building_box, p)
                    {
                        checked += 1;
                        assert!(
                            (got - want).abs() < 0.012,
                            "el {el} az {az} α {alpha}, along a wall's shadow: {got} vs {want} at {p}"
                        );
                    }
                }
                assert!(
                    checked > 40,
                    "only {checked} points in the walls' penumbrae"
                );
            }
        }
    }

    #[test]
    fn a_point_sun_gives_the_projected_outline() {
        let building = Occluder {
            top: rect(DVec2::new(-5.0, -5.0), DVec2::new(5.0, 5.0)),
            z_top: 20.0,
            z_base: 0.0,
        };
        // Sun due south at 45°: the roof's shadow is displaced 20 m north; the walls fill the
        // band between the footprint and it.
        let s = DVec3::new(0.0, -1.0, 1.0).normalize();
        let sun = SunDisc::new(s, 0.0).unwrap();
        let at = |x: f64, y: f64| building.hidden_share(&sun, DVec3::new(x, y, 0.0));
        assert_eq!(at(0.0, 24.9), 1.0);
        assert_eq!(at(0.0, 25.1), 0.0);
        assert_eq!(at(4.9, 10.0), 1.0);
        assert_eq!(at(5.1, 10.0), 0.0);
        assert_eq!(at(0.0, -5.1), 0.0);
        // On the tower-top plane 5 m up, only 15 m of wall is left above: 15 m north.
        let hi = |x: f64, y: f64| building.hidden_share(&sun, DVec3::new(x, y, 5.0));
        assert_eq!(hi(0.0, 19.9), 1.0);
        assert_eq!(hi(0.0, 20.1), 0.0);
        // A plate at 20 m only: its shadow is the square moved 20 m north, the band is lit.
        let plate = Occluder {
            z_base: 20.0,
            ..building
        };
        let pl = |x: f64, y: f64| plate.hidden_share(&sun, DVec3::new(x, y, 0.0));
        assert_eq!(pl(0.0, 15.1), 1.0);
        assert_eq!(pl(0.0, 14.9), 0.0);
        assert_eq!(pl(0.0, 10.0), 0.0);
        // Nothing shades a point above the occluder.
        assert_eq!(building.hidden_share(&sun, DVec3::new(0.0, 0.0, 21.0)), 0.0);
    }

    #[test]
    fn a_straight_edge_hides_the_circular_segment() {
        // Sun due south at elevation e, a long north edge of a plate at height h: at a distance
        // x north of the edge's shadow the hidden share is the disc's segment beyond offset
        // x / (h α / sin² e).
        let (e, h, alpha) = (50f64.to_radians(), 20.0, 0.2665f64.to_radians());
        let s = DVec3::new(0.0, -e.cos(), e.sin());
        let sun = SunDisc::new(s, alpha).unwrap();
        let plate = Occluder {
            top: rect(DVec2::new(-500.0, -500.0), DVec2::new(500.0, 0.0)),
            z_top: h,
            z_base: h,
        };
        let edge_y = h * e.cos() / e.sin();
        let w = h * alpha / (e.sin() * e.sin());
        for u in [-0.95, -0.5, 0.0, 0.3, 0.8] {
            let p = DVec3::new(0.0, edge_y + u * w, 0.0);
            // The ray to the part of the disc beyond offset u (along the azimuth, towards the
            // plate) meets the plate: the hidden share is the segment beyond u.
            let hidden_want = (u.acos() - u * (1.0 - u * u).sqrt()) / PI;
            let got = plate.hidden_share(&sun, p);
            assert!(
                (got - hidden_want).abs() < 1e-6,
                "u {u}: {got} vs {hidden_want}"
            );
        }
    }
}
