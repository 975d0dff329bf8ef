//! The simulator's truth at scale: the nine CD Phase II scenes beside the article's Table 2, and
//! byte-identical truth files from the same scene and seed on any thread count. MID 13, 15 and 16
//! read records that may not be copied: they run with `SHAKETRACK_SHARED` set
//! (`tests/data_support`).

#[path = "data_support/mod.rs"]
mod data;

use std::path::{Path, PathBuf};

use shaketrack::motion::truth::{Truth, write_truth};
use shaketrack::scene::Scene;

fn scene(rel: &str) -> Scene {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    Scene::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Table 2 of the article: MID, peak roof acceleration X, Y (g), peak roof displacement X, Y (cm),
/// absolute (table included), from the MEMS accelerometers near the roof's centre of mass.
const TABLE_2: [(u32, f64, f64, f64, f64); 9] = [
    (7, 0.64, 0.89, 13.94, 22.36),
    (8, 0.89, 1.10, 19.72, 33.71),
    (12, 0.74, 0.83, 20.84, 15.99),
    (13, 0.58, 0.85, 9.26, 17.14),
    (14, 0.77, 1.07, 19.05, 15.99),
    (15, 0.91, 1.11, 29.16, 24.19),
    (16, 0.72, 1.16, 11.61, 22.64),
    (17, 1.01, 0.99, 28.16, 24.46),
    (18, 0.91, 1.32, 24.46, 36.28),
];

/// The linear building model driven by the scaled (and for four tests substitute) records gives
/// Table 2's peaks to the same order of magnitude: every ratio within a factor of 4, and the
/// accelerations, which follow the PIA scaling more closely, within 3. Where they differ and why
/// is in the README (nonlinear specimen, substitute records).
#[test]
fn nine_tests_beside_table_2() {
    let path = |mid: u32| {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/cd-phase2/mid{mid:02}.toml"))
    };
    let scenes = data::load_scenes(&TABLE_2.map(|row| path(row.0)));
    let mut rows = Vec::new();
    for (mid, ax, ay, dx, dy) in TABLE_2 {
        let Some((_, s)) = scenes.iter().find(|(p, _)| *p == path(mid)) else {
            continue;
        };
        let t = Truth::from_scene(s).unwrap();
        let a = t.peak_roof_acceleration_g();
        let d = t.peak_roof_displacement();
        let ratios = [a[0] / ax, a[1] / ay, d[0] * 100.0 / dx, d[1] * 100.0 / dy];
        rows.push(format!(
            "MID {mid:2}: acc {:.2} {:.2} g (article {ax} {ay}), disp {:.1} {:.1} cm (article {dx} {dy}), ratios {:.2} {:.2} {:.2} {:.2}",
            a[0], a[1], d[0] * 100.0, d[1] * 100.0, ratios[0], ratios[1], ratios[2], ratios[3]
        ));
        for (i, r) in ratios.iter().enumerate() {
            let limit = if i < 2 { 3.0 } else { 4.0 };
            assert!(
                *r > 1.0 / limit && *r < limit,
                "MID {mid}: ratio {i} = {r:.2}\n{}",
                rows.join("\n")
            );
        }
    }
    println!("{}", rows.join("\n"));
}

fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            let bytes = std::fs::read(&p).unwrap();
            (PathBuf::from(p.file_name().unwrap()), bytes)
        })
        .collect();
    v.sort();
    v
}

/// Same scene and seed: byte-identical truth files, computed on one thread and on four.
#[test]
fn truth_files_are_byte_identical_on_any_thread_count() {
    let s = scene("scenes/default.toml");
    let frames = 0..s.frame_count().min(900);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let dir = tempfile::tempdir().unwrap();
        pool.install(|| {
            let t = Truth::from_scene(&s).unwrap();
            write_truth(&t, dir.path(), frames.clone(), || {}).unwrap();
        });
        (files(dir.path()), dir)
    };
    let (a, _da) = run(1);
    let (b, _db) = run(4);
    assert_eq!(
        a.iter().map(|f| f.0.clone()).collect::<Vec<_>>(),
        [
            "accelerometers.csv",
            "camera.csv",
            "provenance.json",
            "table.csv",
            "targets.csv",
            "truth.json"
        ]
        .map(PathBuf::from)
    );
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{} differs between 1 and 4 threads", name.display());
        assert!(x.len() > 100, "{} is nearly empty", name.display());
    }
    // A different seed changes the truth (drift, sensor noise, synthetic motion).
    let mut s2 = s.clone();
    s2.seed += 1;
    let t2 = Truth::from_scene(&s2).unwrap();
    let d2 = tempfile::tempdir().unwrap();
    write_truth(&t2, d2.path(), frames.clone(), || {}).unwrap();
    let c = files(d2.path());
    assert!(c[4].1 != a[4].1, "targets.csv does not depend on the seed");
}

/// The accelerometer truth's own error, and its cause (README §6, "Where the truth gap comes
/// from"): the §5.1.1 displacement of channel C048 (region 1, X) against the band-passed exact X
/// displacement of board r1-t2, 0.55 m away, in MID 8 at seed 1. With the model's eccentricity
/// the roof twists, the channel's axis turns with it and picks up the Y acceleration, and the
/// gap is about 10 mm; with the centres of mass and stiffness made to coincide, the roof does not
/// twist and the truth is within 2 mm (the sensor's noise, bias, gain error and tilt remain).
#[test]
fn the_accelerometer_truth_is_off_by_the_roofs_torsion() {
    use shaketrack::signal::{GroundTruthOptions, acceleration_to_displacement};
    use shaketrack::validate::truths::band_pass_like_truth;

    let mut s = scene("scenes/cd-phase2/mid08.toml");
    s.seed = 1;
    let gap = |s: &Scene| -> f64 {
        let t = Truth::from_scene(s).unwrap();
        let rec = &t.accelerometers;
        let ch = rec.channels.iter().find(|c| c.channel == "C048").unwrap();
        let dt = 1.0 / rec.sample_rate;
        let options = GroundTruthOptions::default();
        let truth = acceleration_to_displacement(&ch.samples, dt, &options).unwrap();
        let rest = s
            .targets
            .iter()
            .find(|b| b.id == "r1-t2")
            .unwrap()
            .centre_in_world;
        let times: Vec<f64> = (0..ch.samples.len()).map(|k| rec.time(k)).collect();
        let exact: Vec<f64> = times
            .iter()
            .map(|&ts| {
                t.response
                    .roof_point(ts + t.time_offset_s, &rest)
                    .position
                    .x
                    - rest.x
            })
            .collect();
        let exact = band_pass_like_truth(&exact, &times, dt, &options, 3).unwrap();
        let n = truth.len().min(exact.len());
        let ss: f64 = (0..n).map(|i| (truth[i] - exact[i]).powi(2)).sum();
        (ss / n as f64).sqrt()
    };
    let twisting = gap(&s);
    s.building.eccentricity_m = [0.0, 0.0];
    let straight = gap(&s);
    println!("C048 against r1-t2: {twisting:.4} m with torsion, {straight:.4} m without");
    assert!(twisting > 0.006 && twisting < 0.02, "{twisting}");
    assert!(straight < 0.002, "{straight}");
}

/// A clip that starts late in the test (`camera.start_time_s`) still has the whole test's
/// accelerometer record up to its last frame: the channels equal, sample for sample, those of the
/// same test recorded from its start to the clip's end (what the §5.1.1 truth integrates).
#[test]
fn a_late_clip_keeps_the_whole_tests_accelerometers() {
    let mut late = scene("scenes/default.toml");
    late.camera.start_time_s = 20.0;
    late.duration_s = 2.0;
    let mut whole = scene("scenes/default.toml");
    whole.duration_s = 22.0;
    let (a, b) = (
        Truth::from_scene(&late).unwrap(),
        Truth::from_scene(&whole).unwrap(),
    );
    let (ra, rb) = (&a.accelerometers, &b.accelerometers);
    let last = ra.time(ra.channels[0].samples.len() - 1);
    assert!(last >= a.frame_start(late.frame_count() - 1), "{last}");
    assert_eq!(ra.channels.len(), rb.channels.len());
    for (ca, cb) in ra.channels.iter().zip(&rb.channels) {
        assert_eq!(ca.samples, cb.samples, "{}", ca.channel);
    }
    assert_eq!(a.peak_roof_displacement(), b.peak_roof_displacement());
}
