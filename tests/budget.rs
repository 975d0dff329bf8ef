//! The error budget's bookkeeping on the default scene's truth, with "tracked" pixels made in the
//! test from the exact ones plus known errors: every exact variant is exact, a rolling shutter
//! shows only where it is on, and tracker noise of known size appears where the pixels are used.

use shaketrack::geometry::Point2;
use shaketrack::motion::truth::Truth;
use shaketrack::pipeline::budget::{FramePixels, error_budget};
use shaketrack::pose::PoseOptions;
use shaketrack::scene::{Mount, Scene};
use shaketrack::survey::{Survey, SurveyTarget};

fn scene() -> Scene {
    Scene::load(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/default.toml")).unwrap()
}

/// The exact survey of a scene (no calibration or coordinate error).
fn exact_survey(scene: &Scene) -> Survey {
    let t = |x: &shaketrack::scene::Target, moving: bool| SurveyTarget {
        id: x.id.clone(),
        preset: x.preset,
        pattern: x.pattern.clone(),
        world_m: (!moving).then_some(x.centre_in_world),
        z0_m: moving.then_some(x.centre_in_world.z),
        roi_px: Point2::new(0.0, 0.0),
        region: x.region,
        corners: None,
    };
    Survey {
        camera: scene.camera.camera,
        frame_rate_hz: scene.camera.frame_rate_hz,
        start_time_s: 0.0,
        reference_frame: 0,
        stationary: scene
            .targets
            .iter()
            .filter(|x| x.mount != Mount::Roof)
            .map(|x| t(x, false))
            .collect(),
        moving: scene
            .targets
            .iter()
            .filter(|x| x.mount == Mount::Roof)
            .map(|x| t(x, true))
            .collect(),
        simulation: None,
    }
}

/// Exact pixels of every frame in `frames`, plus `noise(frame, target) -> offset` on the moving
/// targets.
fn pixels(
    truth: &Truth,
    survey: &Survey,
    frames: std::ops::Range<usize>,
    noise: impl Fn(usize, usize) -> (f64, f64),
) -> Vec<FramePixels> {
    let idx = |id: &str| truth.scene.targets.iter().position(|t| t.id == id).unwrap();
    frames
        .map(|k| FramePixels {
            frame: k,
            stationary: survey
                .stationary
                .iter()
                .map(|t| truth.target_in_frame(idx(&t.id), k).pixel)
                .collect(),
            moving: survey
                .moving
                .iter()
                .enumerate()
                .map(|(j, t)| {
                    let p = truth.target_in_frame(idx(&t.id), k).pixel;
                    let (dx, dy) = noise(k, j);
                    Point2::new(p.x + dx, p.y + dy)
                })
                .collect(),
        })
        .collect()
}

fn row<'a>(
    rows: &'a [shaketrack::pipeline::budget::BudgetRow],
    v: &str,
) -> &'a shaketrack::pipeline::budget::BudgetRow {
    rows.iter().find(|r| r.variant == v).unwrap()
}

#[test]
fn exact_inputs_give_zero_and_the_stages_separate() {
    let s = scene();
    let truth = Truth::from_scene(&s).unwrap();
    let survey = exact_survey(&s);
    // A strong part of the test: frames 600..900 (10-15 s, strong shaking).
    let frames: Vec<FramePixels> = {
        let mut v = pixels(&truth, &survey, 0..1, |_, _| (0.0, 0.0));
        v.extend(pixels(&truth, &survey, 600..900, |_, _| (0.0, 0.0)));
        v
    };
    let rows = error_budget(&truth, &survey, &frames, &PoseOptions::default()).unwrap();
    for r in &rows {
        println!(
            "{:22} X {:.4} mm  Y {:.4} mm ({} samples)",
            r.variant,
            r.rmse_x_m * 1e3,
            r.rmse_y_m * 1e3,
            r.samples
        );
    }
    assert_eq!(row(&rows, "all_exact").samples, 28 * 301);
    assert!(row(&rows, "all_exact").rmse_x_m < 1e-9 && row(&rows, "all_exact").rmse_y_m < 1e-9);
    // Exact pixels in the "measured" slot: measured = exact_pixels = exact_survey.
    let m = row(&rows, "measured");
    assert_eq!(m.rmse_x_m, row(&rows, "exact_pixels").rmse_x_m);
    assert_eq!(m.rmse_x_m, row(&rows, "exact_survey").rmse_x_m);
    // The roof moves vertically and the camera drifts during the 10 ms readout: both stages cost
    // something, and together they make the measured error.
    let plane = row(&rows, "only_plane");
    let rs = row(&rows, "only_rolling_shutter");
    assert!(plane.rmse_x_m > 1e-5, "{plane:?}");
    assert!(rs.rmse_x_m > 1e-7, "{rs:?}");
    // With the plane exact only the rolling shutter is left, with the pose exact only the plane.
    assert!((row(&rows, "exact_plane").rmse_x_m - rs.rmse_x_m).abs() < 1e-12);
    assert!((row(&rows, "exact_pose").rmse_x_m - plane.rmse_x_m).abs() < 1e-12);

    // Without a rolling shutter, exact pixels give the exact pose.
    let mut g = s.clone();
    g.camera.rolling_shutter_readout_s = 0.0;
    let truth_g = Truth::from_scene(&g).unwrap();
    let frames_g = pixels(&truth_g, &survey, 600..660, |_, _| (0.0, 0.0));
    let rows_g = error_budget(&truth_g, &survey, &frames_g, &PoseOptions::default()).unwrap();
    let rs_g = row(&rows_g, "only_rolling_shutter");
    assert!(rs_g.rmse_x_m < 1e-9 && rs_g.rmse_y_m < 1e-9, "{rs_g:?}");
}

#[test]
fn tracker_noise_of_known_size_appears_where_pixels_are_used() {
    let s = scene();
    let truth = Truth::from_scene(&s).unwrap();
    let survey = exact_survey(&s);
    // ±0.1 px on every moving target (deterministic signs): about 0.1 px x GSD 9.2 mm = 0.92 mm.
    let sign = |k: usize, j: usize| if (k * 7 + j * 3) % 2 == 0 { 0.1 } else { -0.1 };
    let frames = pixels(&truth, &survey, 0..200, |k, j| {
        (sign(k, j), -sign(k + 1, j))
    });
    let rows = error_budget(&truth, &survey, &frames, &PoseOptions::default()).unwrap();
    let gsd = s
        .camera
        .camera
        .gsd_at_depth(s.uav.hover_point.z - s.building.roof_z());
    let m = row(&rows, "measured");
    let e = row(&rows, "exact_pixels");
    println!(
        "measured X {:.3} mm, exact pixels {:.3} mm, GSD {:.2} mm",
        m.rmse_x_m * 1e3,
        e.rmse_x_m * 1e3,
        gsd * 1e3
    );
    // The reference frame's own offset doubles the variance of a difference: sqrt(2) x 0.1 px.
    let expected = 0.1 * gsd * 2f64.sqrt();
    assert!(
        (m.rmse_x_m - expected).abs() < 0.2 * expected,
        "{} vs {expected}",
        m.rmse_x_m
    );
    assert!(e.rmse_x_m < 0.2 * expected);
}

#[test]
fn a_target_never_measured_has_no_rmse_and_every_variant_scores_the_measured_samples() {
    let s = scene();
    let truth = Truth::from_scene(&s).unwrap();
    let survey = exact_survey(&s);
    let mut frames = pixels(&truth, &survey, 0..40, |_, _| (0.0, 0.0));
    // Moving target 3 not found in the reference frame: NaN in every frame.
    for f in &mut frames {
        f.moving[3] = Point2::new(f64::NAN, f64::NAN);
    }
    let rows = error_budget(&truth, &survey, &frames, &PoseOptions::default()).unwrap();
    let m = row(&rows, "measured");
    let id = &survey.moving[3].id;
    let (_, x, y) = m.per_target.iter().find(|(t, _, _)| t == id).unwrap();
    assert!(x.is_nan() && y.is_nan(), "{id}: {x} {y}");
    assert!(m.rmse_x_m.is_finite());
    // Every variant is scored on the measured chain's samples: the target counts in none,
    // though exact pixels would have it.
    for r in &rows {
        assert_eq!(r.samples, 27 * 40, "{}", r.variant);
        let (_, x, y) = r.per_target.iter().find(|(t, _, _)| t == id).unwrap();
        assert!(x.is_nan() && y.is_nan(), "{}: {x} {y}", r.variant);
    }
    // Frames 10-19 of target 5 lost as well: 10 samples fewer in every row.
    for f in &mut frames[10..20] {
        f.moving[5] = Point2::new(f64::NAN, f64::NAN);
    }
    let rows = error_budget(&truth, &survey, &frames, &PoseOptions::default()).unwrap();
    assert!(rows.iter().all(|r| r.samples == 27 * 40 - 10));
    assert!(row(&rows, "all_exact").rmse_x_m < 1e-9);
}

#[test]
fn a_budget_of_no_frames_has_no_samples() {
    let scene = scene();
    let truth = Truth::from_scene(&scene).unwrap();
    let survey = exact_survey(&scene);
    let rows = error_budget(&truth, &survey, &[], &PoseOptions::default()).unwrap();
    assert_eq!(rows.len(), 8);
    for r in &rows {
        assert_eq!(r.samples, 0, "{}", r.variant);
        assert!(r.rmse_x_m.is_nan() && r.rmse_y_m.is_nan());
        assert_eq!(r.per_target.len(), survey.moving.len());
    }
}
