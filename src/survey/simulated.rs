//! The survey file the simulator hands the analysis: only what a real user would have, with the
//! errors a real user's calibration, point cloud and hand-drawn ROIs would carry (`[survey]`).
//!
//! Every random number is `random::normal(key, counter)` with `key = random::key(scene seed,
//! survey.seed_stream, [what, index])`: `what` 0 is the calibration (counters 0 fx/fy, 1 cx, 2 cy,
//! 3 k1), 1 the surveyed coordinates of target `index` in scene order (counters 0-2: X, Y, Z),
//! 2 its ROI centre (counters 0-1: x, y). Changing one target or parameter leaves the others'
//! errors as they were.

use crate::geometry::{Camera, Point2, Point3};
use crate::motion::truth::Truth;
use crate::random;
use crate::scene::Scene;

use super::{Simulation, Survey, SurveyTarget};

/// Stream index of the calibration errors.
const CALIBRATION: u64 = 0;
/// Stream index of the surveyed coordinates.
const COORDINATES: u64 = 1;
/// Stream index of the ROI centres.
const ROI: u64 = 2;

/// The survey of a simulated test.
///
/// - camera: the scene's calibrated camera with `fx, fy` scaled by one common `1 + ε`,
///   `ε ~ N(0, fx_rel_sigma)`, `cx, cy` shifted by `N(0, cx_sigma_px)`, `N(0, cy_sigma_px)`, and
///   `k1` shifted by `N(0, k1_sigma)`;
/// - stationary targets (ground, towers): type (preset or inline pattern) and the world
///   coordinates of the centre, each coordinate with `N(0, target_sigma_m)`;
/// - moving targets (roof): type, roof region and the plane height Z0 at rest;
/// - every target's initial ROI centre: its true image (distorted pixels, the exact camera and
///   poses) in the reference frame 0, plus `N(0, roi_sigma_px)` per axis, kept inside the frame;
/// - the video timing of the written frames: frame 0's exposure start and the frame rate
///   divided by `[output] frame_stride` (written frame `j` is scene frame `j · stride`).
///
/// With `survey.perturb = false` every value is exact.
pub fn survey_from_scene(scene: &Scene, truth: &Truth) -> Survey {
    let p = &scene.survey;
    let on = if p.perturb { 1.0 } else { 0.0 };
    let key = |what: u64, index: u64| random::key(scene.seed, &p.seed_stream, &[what, index]);
    let cal = key(CALIBRATION, 0);
    let exact = &scene.camera.camera;
    let scale = 1.0 + on * p.fx_rel_sigma * random::normal(cal, 0);
    let mut distortion = exact.distortion;
    distortion.k1 += on * p.k1_sigma * random::normal(cal, 3);
    let camera = Camera {
        fx: exact.fx * scale,
        fy: exact.fy * scale,
        cx: exact.cx + on * p.cx_sigma_px * random::normal(cal, 1),
        cy: exact.cy + on * p.cy_sigma_px * random::normal(cal, 2),
        distortion,
        ..*exact
    };
    let reference_frame = 0;
    let (w, h) = (f64::from(exact.width), f64::from(exact.height));
    let mut stationary = Vec::new();
    let mut moving = Vec::new();
    for (i, t) in scene.targets.iter().enumerate() {
        let i64 = i as u64;
        let truth_px = truth.target_in_frame(i, reference_frame).pixel;
        let k = key(ROI, i64);
        let roi_px = Point2::new(
            (truth_px.x + on * p.roi_sigma_px * random::normal(k, 0)).clamp(0.0, w - 1.0),
            (truth_px.y + on * p.roi_sigma_px * random::normal(k, 1)).clamp(0.0, h - 1.0),
        );
        let mut st = SurveyTarget {
            id: t.id.clone(),
            preset: t.preset,
            pattern: t.pattern.clone(),
            world_m: None,
            z0_m: None,
            roi_px,
            region: None,
            corners: None,
        };
        if t.mount.is_stationary() {
            let k = key(COORDINATES, i64);
            let c = t.centre_in_world;
            st.world_m = Some(Point3::new(
                c.x + on * p.target_sigma_m * random::normal(k, 0),
                c.y + on * p.target_sigma_m * random::normal(k, 1),
                c.z + on * p.target_sigma_m * random::normal(k, 2),
            ));
            stationary.push(st);
        } else {
            st.z0_m = Some(scene.building.roof_z());
            st.region = t.region;
            moving.push(st);
        }
    }
    Survey {
        camera,
        frame_rate_hz: scene.camera.frame_rate_hz / f64::from(scene.output.frame_stride.max(1)),
        start_time_s: scene.camera.start_time_s,
        reference_frame,
        stationary,
        moving,
        simulation: Some(Simulation {
            scene_digest: scene.digest.clone(),
            seed: scene.seed,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Scene {
        let mut s =
            Scene::load(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/default.toml")).unwrap();
        // Only frame 0 is needed: a short record keeps the truth quick.
        s.duration_s = 9.0;
        s
    }

    #[test]
    fn without_perturbation_the_survey_is_exact() {
        let mut s = scene();
        s.survey.perturb = false;
        let truth = Truth::from_scene(&s).unwrap();
        let sv = survey_from_scene(&s, &truth);
        assert_eq!(sv.camera, s.camera.camera);
        assert_eq!((sv.frame_rate_hz, sv.start_time_s), (59.94, 0.0));
        assert_eq!(sv.stationary.len() + sv.moving.len(), s.targets.len());
        assert_eq!((sv.stationary.len(), sv.moving.len()), (10, 28));
        let nominal = s.nominal_camera_from_world();
        for t in sv.stationary.iter().chain(&sv.moving) {
            let st = s.target(&t.id).unwrap();
            assert_eq!(t.preset, st.preset);
            assert_eq!(t.pattern, st.pattern);
            match st.mount.is_stationary() {
                true => assert_eq!(t.world_m, Some(st.centre_in_world)),
                false => {
                    assert_eq!(t.z0_m, Some(20.73));
                    assert_eq!(t.region, st.region);
                }
            }
            // The ROI is the projection in frame 0: within the UAV's drift of the nominal view
            // (a few pixels), computed here independently with the nominal pose.
            let p = s
                .camera
                .camera
                .project_world(&nominal, &st.centre_in_world)
                .unwrap();
            assert!((t.roi_px - p).norm() < 15.0, "{} {} {}", t.id, t.roi_px, p);
        }
    }

    #[test]
    fn perturbations_have_the_documented_scale_and_are_seeded() {
        let s = scene();
        let truth = Truth::from_scene(&s).unwrap();
        let sv = survey_from_scene(&s, &truth);
        let mut exact_scene = s.clone();
        exact_scene.survey.perturb = false;
        let exact = survey_from_scene(&exact_scene, &truth);
        let p = &s.survey;
        // Calibration: one draw each, so within 4 sigma and not exact.
        let c = &sv.camera;
        let e = &exact.camera;
        let rel = c.fx / e.fx - 1.0;
        assert!(rel != 0.0 && rel.abs() < 4.0 * p.fx_rel_sigma);
        assert!(
            (c.fy / e.fy - 1.0 - rel).abs() < 1e-12,
            "fx and fy together"
        );
        assert!(c.cx != e.cx && (c.cx - e.cx).abs() < 4.0 * p.cx_sigma_px);
        assert!(c.cy != e.cy && (c.cy - e.cy).abs() < 4.0 * p.cy_sigma_px);
        assert!(c.distortion.k1 != 0.0 && c.distortion.k1.abs() < 4.0 * p.k1_sigma);
        // Coordinates: 10 stationary targets x 3 axes; ROIs: 38 targets x 2 axes.
        let coord: Vec<f64> = sv
            .stationary
            .iter()
            .zip(&exact.stationary)
            .flat_map(|(a, b)| {
                let d = a.world_m.unwrap() - b.world_m.unwrap();
                [d.x, d.y, d.z]
            })
            .collect();
        let roi: Vec<f64> = sv
            .stationary
            .iter()
            .chain(&sv.moving)
            .zip(exact.stationary.iter().chain(&exact.moving))
            .flat_map(|(a, b)| {
                let d = a.roi_px - b.roi_px;
                [d.x, d.y]
            })
            .collect();
        let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        // The sample RMS of n normal draws is within ±40 % of sigma for n = 30 (p > 0.99) and
        // ±30 % for n = 76.
        let (rc, rr) = (rms(&coord), rms(&roi));
        assert!(
            (rc / p.target_sigma_m - 1.0).abs() < 0.4,
            "coordinates rms {rc}"
        );
        assert!((rr / p.roi_sigma_px - 1.0).abs() < 0.3, "roi rms {rr}");
        // Moving targets carry no coordinates, only the exact plane.
        assert!(
            sv.moving
                .iter()
                .all(|t| t.world_m.is_none() && t.z0_m == Some(20.73))
        );
        // Same seed, same survey; another seed, other errors.
        assert_eq!(survey_from_scene(&s, &truth), sv);
        let mut s2 = s.clone();
        s2.seed = 1;
        assert_ne!(survey_from_scene(&s2, &truth).camera, sv.camera);
    }

    #[test]
    fn the_written_file_reads_back_identically() {
        let s = scene();
        let truth = Truth::from_scene(&s).unwrap();
        let sv = survey_from_scene(&s, &truth);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("survey.toml");
        sv.write(&path).unwrap();
        assert_eq!(Survey::read(&path).unwrap(), sv);
    }
}
