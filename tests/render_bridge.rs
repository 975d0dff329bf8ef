//! The renderer driven by a scene and its truth puts every target where the truth says it is:
//! the rendered intensity centroid of each target in a frame lands on the truth's pixel
//! (`targets.csv`'s `u_px, v_px`), with the rolling shutter on, in the still reference frames and
//! in the frames where the roof's image moves fastest.

use std::path::Path;
use std::sync::Arc;

use shaketrack::motion::truth::Truth;
use shaketrack::render::{render_options, scene_renderer};
use shaketrack::scene::{Codec, Scene, VignettingModel};

/// Centroid of `Σ (r + g + b) - b0` over a `w x h` window at `(x0, y0)`, `b0` the median of its
/// border (the flat background): linear in the image, so the PSF and the box filter keep it.
fn signed_centroid(v: &[[f32; 3]], w: usize, h: usize, x0: i64, y0: i64) -> (f64, f64, f64) {
    let lum: Vec<f64> = v.iter().map(|p| f64::from(p[0] + p[1] + p[2])).collect();
    let mut border: Vec<f64> = (0..w * h)
        .filter(|i| {
            let (x, y) = (i % w, i / w);
            x == 0 || y == 0 || x == w - 1 || y == h - 1
        })
        .map(|i| lum[i])
        .collect();
    border.sort_by(f64::total_cmp);
    let b = border[border.len() / 2];
    let (mut m, mut a, mut mx, mut my) = (0.0, 0.0, 0.0, 0.0);
    for (i, l) in lum.iter().enumerate() {
        let wt = l - b;
        m += wt;
        a += wt.abs();
        mx += wt * (x0 as f64 + (i % w) as f64);
        my += wt * (y0 as f64 + (i / w) as f64);
    }
    (mx / m, my / m, m / a)
}

#[test]
fn rendered_targets_land_on_the_truth_pixels() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
    let mut scene = Scene::load(&path).unwrap();
    scene.duration_s = 20.0;
    // Ideal-like camera (no noise, texture, vignetting, compression or motion blur; a flat sky),
    // keeping the PSF (which removes the box filter's phase bias of the centroid) and the rolling
    // shutter (whose row times must agree with the truth's).
    let r = &mut scene.render;
    r.motion_blur = false;
    r.background_textures = false;
    r.vignetting = VignettingModel::None;
    r.shot_noise = false;
    r.read_noise = false;
    r.codec = Codec::None;
    r.sky_gradient_per_m = [0.0, 0.0];
    assert!(r.rolling_shutter && r.psf);
    let truth = Arc::new(Truth::from_scene(&scene).unwrap());
    let still = scene_renderer(&scene, truth.clone(), render_options(&scene)).unwrap();
    // With motion blur the exposure's instants average to its middle, the truth's instant.
    scene.render.motion_blur = true;
    let blurred = scene_renderer(&scene, truth.clone(), render_options(&scene)).unwrap();

    // The reference frame, and the three frames where the first roof target's image moves
    // fastest during the shaking.
    let roof = scene
        .targets
        .iter()
        .position(|t| !t.mount.is_stationary())
        .unwrap();
    let first = (scene.pre_event_s * scene.camera.frame_rate_hz) as usize;
    let mut speed: Vec<(f64, usize)> = (first..scene.frame_count() - 1)
        .map(|k| {
            let a = truth.target_in_frame(roof, k - 1).pixel;
            let b = truth.target_in_frame(roof, k + 1).pixel;
            ((b - a).norm() / 2.0, k)
        })
        .collect();
    speed.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut frames = vec![(0.0, 0)];
    frames.extend(speed.iter().take(3));
    assert!(
        frames[1].0 > 1.5,
        "the roof's image should move over 1.5 px per frame, got {:.2}",
        frames[1].0
    );

    let n = 64usize;
    let mut worst: f64 = 0.0;
    let mut report = Vec::new();
    let mut blur_samples = 1;
    for (renderer, label) in [(&still, "still"), (&blurred, "motion blur")] {
        for &(px_per_frame, k) in &frames {
            let n_time = renderer.time_samples_for_frame(k as u64);
            if label == "motion blur" {
                blur_samples = blur_samples.max(n_time);
            }
            for (i, t) in scene.targets.iter().enumerate() {
                let truth_px = truth.target_in_frame(i, k).pixel;
                let x0 = truth_px.x.round() as i64 - n as i64 / 2;
                let y0 = truth_px.y.round() as i64 - n as i64 / 2;
                let img = renderer.sensor_irradiance(k as u64, n_time, x0, y0, n, n);
                let (cx, cy, contrast) = signed_centroid(&img, n, n, x0, y0);
                assert!(contrast.abs() > 0.1, "{}: too little net contrast", t.id);
                let e = ((cx - truth_px.x).powi(2) + (cy - truth_px.y).powi(2)).sqrt();
                worst = worst.max(e);
                if e > 0.05 {
                    report.push(format!(
                    "{label}: frame {k} ({px_per_frame:.1} px/frame) target {}: centroid ({cx:.3}, {cy:.3}), truth ({:.3}, {:.3}), error {e:.3} px",
                    t.id, truth_px.x, truth_px.y
                ));
                }
            }
        }
    }
    assert!(
        blur_samples > 1,
        "the fast frames should need several instants"
    );
    // The check can tell: a renderer whose rows all start with the frame (the truth's rows do
    // not) misses the roof target in the fastest frame by a large fraction of a pixel.
    let mut global = render_options(&scene);
    global.motion_blur = false;
    global.rolling_shutter = false;
    let wrong = scene_renderer(&scene, truth.clone(), global).unwrap();
    let k = frames[1].1;
    let p = truth.target_in_frame(roof, k).pixel;
    let (x0, y0) = (p.x.round() as i64 - 32, p.y.round() as i64 - 32);
    let img = wrong.sensor_irradiance(k as u64, 1, x0, y0, n, n);
    let (cx, cy, _) = signed_centroid(&img, n, n, x0, y0);
    let miss = ((cx - p.x).powi(2) + (cy - p.y).powi(2)).sqrt();
    println!("a global-shutter render misses by {miss:.3} px");
    assert!(miss > 0.2, "a global shutter should miss, by {miss:.3} px");
    println!(
        "worst centroid error {worst:.4} px over {} targets in frames {:?}, still and blurred (up to {blur_samples} instants)",
        scene.targets.len(),
        frames
    );
    assert!(report.is_empty(), "{}", report.join("\n"));
}
