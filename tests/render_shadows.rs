//! Cast shadows in rendered frames: where the building's shadow falls, how wide its penumbra is,
//! and that it changes nothing outside it. The expected positions come from the geometry core's
//! projection and the closed-form circular segment of the sun's disc, not from the renderer.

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
    let (camera, pose) = camera_over(centre[0], centre[1]);
    let e = ELEV_DEG.to_radians();
    let light = Light {
        to_sun: [0.0, -e.cos(), e.sin()],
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
