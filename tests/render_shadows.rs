//! Cast shadows in rendered frames: where the building's shadow falls, how wide its penumbra is,
//! and that it changes nothing outside it. The expected values come from the geometry core's
//! projection, the closed-form circular segment of the sun's disc and ray casting through the
//! building's box, not from the renderer.

use std::f64::consts::PI;
use std::sync::Arc;

use shaketrack::geometry::{Camera, Point3, Pose, Vector3};
use shaketrack::render::{
    Ground, Light, RenderOptions, RenderScene, Renderer, Roof, SUN_ANGULAR_RADIUS_DEG,
    StaticMotion, SurfaceTexture,
};

const FX: f64 = 3743.7326;
const ROOF_Z: f64 = 20.73;
const HALF: [f64; 2] = [5.26, 5.23];
const ELEV_DEG: f64 = 50.0;
const GROUND_ALBEDO: f64 = 0.5;
const SUN_SHARE: f64 = 0.85;

/// The sun due south at 50°: the roof's north edge y = 5.23 m throws the shadow's north edge
/// `ROOF_Z cot 50°` further north.
fn edge_y() -> f64 {
    HALF[1] + ROOF_Z / ELEV_DEG.to_radians().tan()
}

/// A nadir camera 60 m above the ground point (x, y), image up = world north.
fn camera_over(x: f64, y: f64) -> (Camera, Pose) {
    let size = 256u32;
    let c = (f64::from(size) - 1.0) / 2.0;
    let cam = Camera::pinhole(FX, FX, c, c, size, size);
    let pose = Pose::look_at(
        &Point3::new(x, y, 60.0),
        &Point3::new(x, y, 0.0),
        &Vector3::new(0.0, 1.0, 0.0),
    );
    (cam, pose)
}

fn renderer(centre: [f64; 2], cast_shadows: bool, radius_deg: f64) -> (Renderer, Camera, Pose) {
    renderer_with_sun(centre, cast_shadows, radius_deg, 180.0)
}

/// The direction to the sun at `ELEV_DEG` and azimuth `az_deg` (clockwise from north).
fn to_sun(az_deg: f64) -> [f64; 3] {
    let (e, a) = (ELEV_DEG.to_radians(), az_deg.to_radians());
    [e.cos() * a.sin(), e.cos() * a.cos(), e.sin()]
}

fn renderer_with_sun(
    centre: [f64; 2],
    cast_shadows: bool,
    radius_deg: f64,
    az_deg: f64,
) -> (Renderer, Camera, Pose) {
    let (camera, pose) = camera_over(centre[0], centre[1]);
    let light = Light {
        to_sun: to_sun(az_deg),
        sun_share: SUN_SHARE,
        sky_gradient_per_m: [0.0, 0.0],
        reference_xy: [0.0, 0.0],
        cloud: None,
        cast_shadows,
        sun_angular_radius_rad: radius_deg.to_radians(),
    };
    let scene = RenderScene {
        camera,
        ground: Ground {
            z_m: 0.0,
            texture: SurfaceTexture::flat([GROUND_ALBEDO; 3]),
        },
        roof: Some(Roof {
            z_m: ROOF_Z,
            centre: [0.0, 0.0],
            size_m: [2.0 * HALF[0], 2.0 * HALF[1]],
            yaw: 0.0,
            texture: SurfaceTexture::flat([0.4, 0.3, 0.2]),
        }),
        towers: vec![],
        targets: vec![],
        meshes: vec![],
        light,
    };
    let motion = Arc::new(StaticMotion {
        camera_from_world: pose,
        world_from_roof: Pose::identity(),
    });
    let r = Renderer::new(scene, motion, RenderOptions::ideal()).unwrap();
    (r, camera, pose)
}

/// The share of a uniform disc beyond a chord at signed offset `u` (radii) from its centre.
fn segment_share(u: f64) -> f64 {
    let u = u.clamp(-1.0, 1.0);
    (u.acos() - u * (1.0 - u * u).sqrt()) / PI
}

#[test]
fn the_building_shadow_edge_lies_where_the_sun_projects_the_roof_edge() {
    let ey = edge_y();
    let (r, cam, pose) = renderer([0.0, ey], true, SUN_ANGULAR_RADIUS_DEG);
    // The geometry core's projection of the edge: the row where the shadow's edge crosses.
    let px = cam
        .project_world(&pose, &Point3::new(0.0, ey, 0.0))
        .unwrap();
    assert!(
        (px.x - 127.5).abs() < 1e-9 && (px.y - 127.5).abs() < 1e-9,
        "{px:?}"
    );
    let img = r.sensor_irradiance(0, 1, 120, 0, 16, 256);
    let lit = GROUND_ALBEDO;
    let umbra = GROUND_ALBEDO * (1.0 - SUN_SHARE);
    // Penumbra half-width across an edge perpendicular to the sun's azimuth: h α / sin² e.
    let e = ELEV_DEG.to_radians();
    let w = ROOF_Z * SUN_ANGULAR_RADIUS_DEG.to_radians() / (e.sin() * e.sin());
    let gsd = 60.0 / FX;
    assert!(w / gsd > 8.0, "the penumbra spans {} px", 2.0 * w / gsd);
    let (mut in_penumbra, mut max_err) = (0, 0.0f64);
    for v in 0..256 {
        // The ground point under the pixel centre (north is up: y falls as v grows).
        let y = ey - (v as f64 - 127.5) * gsd;
        // The ray to the part of the disc south of offset u meets the roof.
        let u = (y - ey) / w;
        let hidden = segment_share(u);
        let want = umbra + (lit - umbra) * (1.0 - hidden);
        for x in 0..16 {
            let got = f64::from(img[v * 16 + x][0]);
            if hidden == 0.0 || hidden == 1.0 {
                assert!((got - want).abs() < 1e-6, "row {v}: {got} vs {want}");
            } else {
                max_err = max_err.max((got - want).abs());
            }
        }
        if hidden > 0.0 && hidden < 1.0 {
            in_penumbra += 1;
        }
    }
    assert!(in_penumbra > 16, "{in_penumbra} rows in the penumbra");
    // The pixel's box average against the point value at its centre: the profile's curvature.
    assert!(max_err < 2e-3 * (lit - umbra), "max error {max_err}");
}

#[test]
fn a_point_sun_puts_a_hard_edge_between_two_pixels() {
    // The edge projects to the boundary between pixel rows 127 (north of it: lit) and 128.
    let (r, _, _) = renderer([0.0, edge_y()], true, 0.0);
    let img = r.sensor_irradiance(0, 1, 120, 100, 8, 56);
    let (lit, umbra) = (GROUND_ALBEDO, GROUND_ALBEDO * (1.0 - SUN_SHARE));
    for v in 0..56 {
        let want = if 100 + v <= 127 { lit } else { umbra };
        for x in 0..8 {
            let got = f64::from(img[v * 8 + x][0]);
            assert!(
                (got - want).abs() < 1e-6,
                "row {}: {got} vs {want}",
                100 + v
            );
        }
    }
}

#[test]
fn a_point_sun_edge_inside_a_pixel_is_its_area_share() {
    // The camera 0.3 px north of the edge: the edge projects to v = 127.8, so row 128 (covering
    // 127.5-128.5) is lit over 0.3 of its height, its centre in the shade. 0.3 px south: the
    // edge at v = 127.2, row 127 lit over 0.7, its centre in the sun, beyond the outline (the
    // shadow's north edge is also its box's).
    let gsd = 60.0 / FX;
    let (lit, umbra) = (GROUND_ALBEDO, GROUND_ALBEDO * (1.0 - SUN_SHARE));
    for (shift, rows) in [
        (0.3, [(126, 1.0), (127, 1.0), (128, 0.3), (129, 0.0)]),
        (-0.3, [(126, 1.0), (127, 0.7), (128, 0.0), (129, 0.0)]),
    ] {
        let (r, _, _) = renderer([0.0, edge_y() + shift * gsd], true, 0.0);
        let img = r.sensor_irradiance(0, 1, 120, 126, 8, 4);
        for (v, share_lit) in rows {
            let want = umbra + share_lit * (lit - umbra);
            for x in 0..8 {
                let got = f64::from(img[(v - 126) * 8 + x][0]);
                assert!(
                    (got - want).abs() < 1e-6,
                    "shift {shift}, row {v}: {got} vs {want}"
                );
            }
        }
    }
}

#[test]
fn outside_the_shadow_cast_shadows_change_no_bit() {
    // Pixels south of the building (in sun) and on the roof: the same bits with shadows off.
    for (centre, expect_same) in [
        ([0.0, -12.0], true),
        ([0.0, 0.0], true),
        ([0.0, 15.0], false),
    ] {
        let (a, _, _) = renderer(centre, true, SUN_ANGULAR_RADIUS_DEG);
        let (b, _, _) = renderer(centre, false, SUN_ANGULAR_RADIUS_DEG);
        let ia = a.sensor_irradiance(0, 1, 0, 0, 256, 256);
        let ib = b.sensor_irradiance(0, 1, 0, 0, 256, 256);
        let same = ia
            .iter()
            .zip(&ib)
            .all(|(p, q)| p.map(f32::to_bits) == q.map(f32::to_bits));
        assert_eq!(same, expect_same, "centre {centre:?}");
    }
}

/// The share of the sun's disc (angular radius `alpha` about `to_sun`) whose rays from `p` meet
/// the box `[lo, hi]`: a 400 x 400 grid of directions over the disc, each tested against the
/// box's slabs. Independent of the renderer's slope-space outlines.
fn hidden_by_ray_casting(
    p: [f64; 3],
    to_sun: [f64; 3],
    alpha: f64,
    lo: [f64; 3],
    hi: [f64; 3],
) -> f64 {
    let s = Vector3::from(to_sun).normalize();
    let e1 = s.cross(&Vector3::z()).normalize();
    let e2 = s.cross(&e1);
    let n = 400;
    let (mut hit, mut total) = (0u64, 0u64);
    for j in 0..n {
        for i in 0..n {
            let a = 2.0 * (f64::from(i) + 0.5) / f64::from(n) - 1.0;
            let b = 2.0 * (f64::from(j) + 0.5) / f64::from(n) - 1.0;
            if a * a + b * b > 1.0 {
                continue;
            }
            total += 1;
            let d = (s + (e1 * a + e2 * b) * alpha.tan()).normalize();
            let (mut t0, mut t1) = (1e-9f64, f64::INFINITY);
            for k in 0..3 {
                if d[k].abs() < 1e-15 {
                    if p[k] < lo[k] || p[k] > hi[k] {
                        t1 = -1.0;
                    }
                    continue;
                }
                let (mut ta, mut tb) = ((lo[k] - p[k]) / d[k], (hi[k] - p[k]) / d[k]);
                if ta > tb {
                    std::mem::swap(&mut ta, &mut tb);
                }
                t0 = t0.max(ta);
                t1 = t1.min(tb);
            }
            if t0 <= t1 {
                hit += 1;
            }
        }
    }
    hit as f64 / total as f64
}

#[test]
fn a_wall_shadow_edge_has_the_ray_cast_penumbra() {
    // The sun in the south-west (azimuth 225°, the default scene's): the building's south-east
    // vertical edge throws the south-east side of its shadow diagonally to the north-east. A row
    // of pixels across that side, halfway along it, against ray casting through the box at
    // each pixel centre. In the sun's unit-disc coordinates the wall's outline runs off to the
    // horizon (vertices some 10⁸ radii away), where the renderer's disc area once took its
    // crossings from a cancelling discriminant: a ragged penumbra, 37 DN off in the default
    // scene's frames.
    let e = ELEV_DEG.to_radians();
    let along = 0.5 * ROOF_Z / e.tan() / 2f64.sqrt();
    let centre = [HALF[0] + along, -HALF[1] + along];
    let (r, cam, pose) = renderer_with_sun(centre, true, SUN_ANGULAR_RADIUS_DEG, 225.0);
    let px = cam
        .project_world(&pose, &Point3::new(centre[0], centre[1], 0.0))
        .unwrap();
    assert!((px.x - 127.5).abs() < 1e-9 && (px.y - 127.5).abs() < 1e-9);
    let v = 127;
    let img = r.sensor_irradiance(0, 1, 0, v, 256, 1);
    let (lit, umbra) = (GROUND_ALBEDO, GROUND_ALBEDO * (1.0 - SUN_SHARE));
    let gsd = 60.0 / FX;
    let alpha = SUN_ANGULAR_RADIUS_DEG.to_radians();
    let (lo, hi) = ([-HALF[0], -HALF[1], 0.0], [HALF[0], HALF[1], ROOF_Z]);
    let (mut in_penumbra, mut max_err) = (0, 0.0f64);
    for (u, pixel) in img.iter().enumerate() {
        // Image x runs east, y south.
        let p = [
            centre[0] + (u as f64 - 127.5) * gsd,
            centre[1] - (v as f64 - 127.5) * gsd,
            0.0,
        ];
        let hidden = hidden_by_ray_casting(p, to_sun(225.0), alpha, lo, hi);
        let want = umbra + (lit - umbra) * (1.0 - hidden);
        let got = f64::from(pixel[0]);
        if hidden == 0.0 || hidden == 1.0 {
            assert!((got - want).abs() < 1e-6, "column {u}: {got} vs {want}");
        } else {
            in_penumbra += 1;
            max_err = max_err.max((got - want).abs());
        }
    }
    assert!(in_penumbra >= 8, "{in_penumbra} columns in the penumbra");
    eprintln!("penumbra {in_penumbra} px, max error {max_err}");
    assert!(max_err < 2e-3 * (lit - umbra), "max error {max_err}");
}
