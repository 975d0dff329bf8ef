//! Our renderer against the independent Mitsuba 3 set in `../shared/fixtures/mitsuba-roof-7/`
//! (7 4K frames, 64 spp stratified, box filter, sun only): the crops around all 38 targets.
//! Checks RMS per pixel (fraction of full scale) and each target's intensity centroid.

#[path = "render_support/mod.rs"]
mod common;

use std::sync::Arc;

use common::{BLACK, Checker, RED, Rings, WHITE, contrast_centroid};
use serde_json::Value;
use shaketrack::geometry::{Camera, Matrix3, Pose, Vector3};
use shaketrack::render::{
    Frame, Ground, Light, Mount, PlacedTarget, RenderOptions, RenderScene, Renderer, Roof,
    StaticMotion, SurfaceTexture, TargetPattern, rgb2gray,
};

const DIR: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/fixtures/mitsuba-roof-7"
);

fn arr(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The fixture's PNG tile (i, j) from the PNG's top-left is dark when i + j is even; the
/// texture's rows run with local y, so tile (0, 0) is at the (-x, -y) corner of the target.
const DARK_PARITY: usize = 0;

fn pattern(t: &Value) -> Arc<dyn TargetPattern> {
    let size = t["size"].as_f64().unwrap();
    let light = if t["colour"] == "rw" { RED } else { BLACK };
    match t["pattern"].as_str().unwrap() {
        "checker" => Arc::new(Checker {
            n: t["tiles"].as_u64().unwrap() as usize,
            side: size,
            dark: light,
            light: WHITE,
            dark_parity: DARK_PARITY,
        }),
        _ => Arc::new(Rings {
            side: size,
            square: WHITE,
            discs: vec![
                (size / 2.0, BLACK),
                (size / 3.0, WHITE),
                (size / 6.0, BLACK),
            ],
        }),
    }
}

#[test]
fn matches_the_independent_mitsuba_frames() {
    let fx: Value =
        serde_json::from_str(&std::fs::read_to_string(format!("{DIR}/fixture.json")).unwrap())
            .unwrap();
    let k: Vec<Vec<f64>> = fx["K"].as_array().unwrap().iter().map(arr).collect();
    let size = arr(&fx["image_size"]);
    let camera = Camera::pinhole(
        k[0][0],
        k[1][1],
        k[0][2],
        k[1][2],
        size[0] as u32,
        size[1] as u32,
    );
    let half = arr(&fx["planes"]["building_half_extent_xy"]);
    let to_sun = arr(&fx["lighting"]["to_sun"]);
    let targets: Vec<PlacedTarget> = fx["targets"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            let c = arr(&t["centre"]);
            PlacedTarget {
                id: t["id"].as_str().unwrap().into(),
                pattern: pattern(t),
                mount: if t["on"] == "roof" {
                    Mount::Roof
                } else {
                    Mount::Ground
                },
                centre: [c[0], c[1]],
                yaw: t["rot_deg"].as_f64().unwrap().to_radians(),
            }
        })
        .collect();
    let scene = RenderScene {
        camera,
        ground: Ground {
            z_m: 0.0,
            texture: SurfaceTexture::flat([0.18; 3]),
        },
        roof: Some(Roof {
            z_m: fx["planes"]["roof_targets_Z"].as_f64().unwrap(),
            centre: [0.0, 0.0],
            size_m: [2.0 * half[0], 2.0 * half[1]],
            yaw: 0.0,
            texture: SurfaceTexture::flat([0.35; 3]),
        }),
        towers: vec![],
        targets,
        meshes: vec![],
        light: Light::sun_only([to_sun[0], to_sun[1], to_sun[2]]),
    };
    let frames: Vec<usize> = match std::env::var("ROOF7_FRAMES") {
        Ok(s) => s.split(',').map(|v| v.parse().unwrap()).collect(),
        Err(_) => (0..7).collect(),
    };
    let mut worst_rms: f64 = 0.0;
    let mut worst_c: f64 = 0.0;
    let (mut sum_sq, mut n_px) = (0.0, 0usize);
    let mut lines = Vec::new();
    let (mut bias_x, mut bias_y, mut n_t) = (0.0, 0.0, 0usize);
    for fi in frames {
        let f = &fx["frames"][fi];
        let r: Vec<Vec<f64>> = f["R"].as_array().unwrap().iter().map(arr).collect();
        let t = arr(&f["t"]);
        let rm = Matrix3::new(
            r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
        );
        let d = arr(&f["roof_displacement_m"]);
        let motion = Arc::new(StaticMotion {
            camera_from_world: Pose::from_matrix(&rm, Vector3::new(t[0], t[1], t[2])),
            world_from_roof: Pose::new(
                nalgebra::Rotation3::identity(),
                Vector3::new(d[0], d[1], d[2]),
            ),
        });
        let renderer =
            Arc::new(Renderer::new(scene.clone(), motion, RenderOptions::ideal()).unwrap());
        let frame = Frame::new(renderer, fi as u64);
        let png = image::open(format!("{DIR}/{}", f["file"].as_str().unwrap()))
            .unwrap()
            .to_rgb8();
        for (id, tv) in f["targets"].as_object().unwrap() {
            let corners: Vec<Vec<f64>> = tv["outer_corners_px"]
                .as_array()
                .unwrap()
                .iter()
                .map(arr)
                .collect();
            let xmin = corners
                .iter()
                .map(|c| c[0])
                .fold(f64::MAX, f64::min)
                .floor() as isize
                - 5;
            let xmax = corners.iter().map(|c| c[0]).fold(f64::MIN, f64::max).ceil() as isize + 5;
            let ymin = corners
                .iter()
                .map(|c| c[1])
                .fold(f64::MAX, f64::min)
                .floor() as isize
                - 5;
            let ymax = corners.iter().map(|c| c[1]).fold(f64::MIN, f64::max).ceil() as isize + 5;
            let (w, h) = ((xmax - xmin) as usize, (ymax - ymin) as usize);
            let ours = frame.crop_rgb(xmin, ymin, w, h);
            let mut se = 0.0;
            let (mut go, mut gm) = (Vec::new(), Vec::new());
            for y in 0..h {
                for x in 0..w {
                    let a = ours[y * w + x];
                    let b = png
                        .get_pixel((xmin + x as isize) as u32, (ymin + y as isize) as u32)
                        .0;
                    for c in 0..3 {
                        se += ((f64::from(a[c]) - f64::from(b[c])) / 255.0).powi(2);
                    }
                    go.push(f64::from(rgb2gray(a)));
                    gm.push(f64::from(rgb2gray(b)));
                }
            }
            sum_sq += se;
            n_px += 3 * w * h;
            let rms = (se / (3 * w * h) as f64).sqrt();
            let co = contrast_centroid(&go, w, h, xmin as f64, ymin as f64);
            let cm = contrast_centroid(&gm, w, h, xmin as f64, ymin as f64);
            let dc = ((co.0 - cm.0).powi(2) + (co.1 - cm.1).powi(2)).sqrt();
            bias_x += co.0 - cm.0;
            bias_y += co.1 - cm.1;
            n_t += 1;
            worst_rms = worst_rms.max(rms);
            worst_c = worst_c.max(dc);
            lines.push(format!(
                "frame {fi} {id}: rms {:.3} %, centroid diff {:.4} px ({:+.4}, {:+.4})",
                100.0 * rms,
                dc,
                co.0 - cm.0,
                co.1 - cm.1
            ));
        }
    }
    let total = (sum_sq / n_px as f64).sqrt();
    let (bx, by) = (bias_x / n_t as f64, bias_y / n_t as f64);
    println!(
        "{}\noverall rms {:.3} %, worst target rms {:.3} %, worst centroid {:.4} px, mean centroid difference ({bx:+.5}, {by:+.5}) px over {n_t} crops",
        lines.join("\n"),
        100.0 * total,
        100.0 * worst_rms,
        worst_c
    );
    assert!(worst_rms < 0.01, "worst rms {worst_rms}");
    // The reference is 64-spp stratified and 8-bit: its edge pixels carry Monte-Carlo and
    // quantisation error (flat areas are exact), which moves a single crop's centroid by about
    // 0.01 px. Systematic agreement (conventions, geometry) is the mean over all crops; the
    // per-crop bound is the reference's own noise level. The 0.005 px per-target check runs
    // against the 1024-spp 16-bit fixtures in `render_fixtures.rs`.
    assert!(
        bx.abs() < 0.003 && by.abs() < 0.003,
        "systematic centroid offset ({bx}, {by}) px"
    );
    assert!(worst_c < 0.05, "worst centroid difference {worst_c} px");
}
