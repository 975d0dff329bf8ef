//! `validate` end to end on a synthetic track folder made from the exact truth of the default
//! scene plus known errors, whose effect on the RMSE is known in closed form:
//! - X: a constant bias b. Against the exact truth every sample is off by b: RMSE = b, and Eq.
//!   (10) is b / Δ_peak. Against the accelerometer truth the bias is invisible: the band-pass of
//!   §5.2 starts with the baseline correction, so RMSE = the accelerometer truth's own error
//!   (the "truth gap", the same comparison made with the exact truth), to rounding.
//! - Y: white Gaussian noise of σ = 3 mm. Against the exact truth the RMSE is the injected
//!   noise's RMS over the valid samples, exactly; against the accelerometer truth the noise adds
//!   in quadrature to the truth gap (independent), with the band-pass passing white noise at
//!   59.94 fps nearly whole (its band covers 0.1-29.97 Hz of the 0-29.97 Hz).
//! - One target lost for 51 frames: those samples are skipped and counted.
//! - The camera centre shifted by 1 cm: its RMSE is 1 cm.
//!
//! Plus the error cases: a missing file, a truncated CSV, an unknown target.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use shaketrack::motion::truth::{Truth, write_truth};
use shaketrack::scene::Scene;
use shaketrack::validate::{TrackOutput, TruthFolder, ValidateOptions, Validation, validate};

const BIAS: f64 = 0.002;
const SIGMA: f64 = 0.003;
const LOST: std::ops::Range<usize> = 100..151;
const LOST_TARGET: &str = "r1-t2";

struct Fixture {
    _dir: tempfile::TempDir,
    root: PathBuf,
    truth: PathBuf,
    track: PathBuf,
    /// Per target: the injected Y noise of every frame.
    noise: Vec<(String, Vec<f64>)>,
}

fn fixture() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().to_path_buf();
    let scene = Scene::load("scenes/default.toml").unwrap();
    let truth = Truth::from_scene(&scene).unwrap();
    let tdir = root.join("sim").join("truth");
    std::fs::create_dir_all(&tdir).unwrap();
    let frames = scene.frame_count();
    write_truth(&truth, &tdir, 0..frames, || {}).unwrap();

    // The track folder, from the written truth (as a user would have to).
    let track = root.join("track");
    std::fs::create_dir_all(&track).unwrap();
    let targets = std::fs::read_to_string(tdir.join("targets.csv")).unwrap();
    let mut rows: Vec<(usize, String, f64, f64)> = Vec::new();
    for l in targets.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        if f[3] != "roof" {
            continue;
        }
        rows.push((
            f[0].parse().unwrap(),
            f[2].to_string(),
            f[7].parse().unwrap(),
            f[8].parse().unwrap(),
        ));
    }
    let fps = scene.camera.frame_rate_hz;
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
    let normal = Normal::new(0.0, SIGMA).unwrap();
    let mut noise: Vec<(String, Vec<f64>)> = Vec::new();
    let mut reference: std::collections::HashMap<String, (f64, f64)> = Default::default();
    let mut out =
        std::io::BufWriter::new(std::fs::File::create(track.join("displacements.csv")).unwrap());
    writeln!(out, "frame,time_s,target,x_m,y_m,status").unwrap();
    for (k, id, dx, dy) in rows {
        if k == 0 {
            reference.insert(id.clone(), (dx, dy));
            noise.push((id.clone(), Vec::new()));
        }
        let (rx, ry) = reference[&id];
        let e = normal.sample(&mut rng);
        noise.iter_mut().find(|n| n.0 == id).unwrap().1.push(e);
        let t = k as f64 / fps;
        if id == LOST_TARGET && LOST.contains(&k) {
            writeln!(out, "{k},{t:.6},{id},NaN,NaN,lost:occluded").unwrap();
        } else {
            writeln!(
                out,
                "{k},{t:.6},{id},{:.12},{:.12},tracked",
                dx - rx + BIAS,
                dy - ry + e
            )
            .unwrap();
        }
    }
    drop(out);
    let cam = std::fs::read_to_string(tdir.join("camera.csv")).unwrap();
    let mut out = std::fs::File::create(track.join("camera.csv")).unwrap();
    writeln!(
        out,
        "frame,time_s,rx,ry,rz,tx_m,ty_m,tz_m,reprojection_rms_px,inliers,status"
    )
    .unwrap();
    for l in cam.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let k: usize = f[0].parse().unwrap();
        let tx: f64 = f[5].parse().unwrap();
        writeln!(
            out,
            "{k},{:.6},{},{},{},{:.6},{},{},0.1,40,ok",
            k as f64 / fps,
            f[2],
            f[3],
            f[4],
            tx + 0.01,
            f[6],
            f[7]
        )
        .unwrap();
    }
    std::fs::write(
        track.join("summary.json"),
        r#"{"tool":"shaketrack","version":"test","method":"synthetic errors","survey":"none","frames":[0,2397],"reference_frame":0}"#,
    )
    .unwrap();
    Fixture {
        _dir: dir,
        truth: root.join("sim"),
        root,
        track,
        noise,
    }
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0);
    for x in v {
        s += x * x;
        n += 1;
    }
    (s / n as f64).sqrt()
}

#[test]
fn known_errors_give_the_predicted_rmse() {
    let fx = fixture();
    let track = TrackOutput::read(&fx.track).unwrap();
    let truth = TruthFolder::read(&fx.truth).unwrap();
    let (v, series) = validate(&track, &truth, &ValidateOptions::default(), |_, _| {}).unwrap();
    // The test starts at rest: the accelerometer comparison is not flagged.
    assert!(v.warnings.is_empty(), "{:?}", v.warnings);
    assert_eq!(v.targets.len(), 2 * 28);
    assert_eq!(v.patterns.len(), 7);
    for s in &v.targets {
        let lost = s.target == LOST_TARGET;
        let missing = if lost { LOST.len() } else { 0 };
        assert_eq!((s.exact.valid, s.exact.missing), (2397 - missing, missing));
        if s.direction == "X" {
            // Every sample off by the bias.
            assert!(
                (s.exact.value - BIAS).abs() < 1e-9,
                "{}: {:?}",
                s.target,
                s.exact
            );
            let p = s.exact_peak.unwrap();
            assert!(
                (p.percent - 100.0 * BIAS / p.truth_peak).abs() < 1e-6,
                "{}: {p:?}",
                s.target
            );
            if !lost {
                // Removed by the baseline correction of the band-pass.
                assert!(
                    (s.accel.value - s.truth_gap.value).abs() < 1e-9,
                    "{}: accel {} gap {}",
                    s.target,
                    s.accel.value,
                    s.truth_gap.value
                );
            }
        } else {
            let e = &fx.noise.iter().find(|n| n.0 == s.target).unwrap().1;
            let injected = rms(e
                .iter()
                .enumerate()
                .filter(|(k, _)| !(lost && LOST.contains(k)))
                .map(|(_, e)| *e));
            assert!(
                (s.exact.value - injected).abs() < 1e-9,
                "{}: {} vs injected {injected}",
                s.target,
                s.exact.value
            );
            assert!((injected / SIGMA - 1.0).abs() < 0.1);
            let added = (s.accel.value.powi(2) - s.truth_gap.value.powi(2)).sqrt();
            assert!(
                (added / SIGMA - 1.0).abs() < 0.12,
                "{}: noise seen through the band-pass {added} of σ {SIGMA}",
                s.target
            );
        }
        // The accelerometer truth itself is within millimetres of the exact motion.
        assert!(
            s.truth_gap.value < 0.007,
            "{}: gap {:?}",
            s.target,
            s.truth_gap
        );
    }
    for r in &v.regions {
        if r.direction == "Y" {
            // The region's own Y sensor: the cross-correlation finds the rolling-shutter and
            // exposure delay of the time stamps that the truth folder predicts.
            assert!(
                (r.vision_lag_s - r.expected_lag_s).abs() < 1e-3,
                "region {}: {r:?}",
                r.region
            );
            assert!(r.expected_lag_s < -3e-3 && r.expected_lag_s > -8e-3);
            // The zero-phase truth has no phase of its own; the causal one is far off.
            assert!(
                (r.zero_phase_lag_s + r.expected_lag_s).abs() < 1e-3,
                "{r:?}"
            );
            assert!(r.causal_lag_s.abs() > 0.05, "{r:?}");
            assert!(
                r.causal_truth_rmse_m > 5.0 * r.zero_phase_truth_rmse_m,
                "{r:?}"
            );
        }
    }
    let cam = v.camera.as_ref().unwrap();
    assert_eq!(cam.frames, 2397);
    assert!((cam.centre_rmse_m[0] - 0.01).abs() < 1e-4, "{cam:?}");
    assert!(cam.centre_rmse_m[1] < 1e-4 && cam.centre_rmse_m[2] < 1e-4);
    // The test average is the mean of the pattern means.
    let avg = v.patterns.iter().map(|p| p.mean_exact_m[0]).sum::<f64>() / 7.0;
    assert!((v.summary.avg_rmse_exact_m[0] - avg).abs() < 1e-15);
    assert_eq!(
        v.summary.mce_r_percent, None,
        "the default scene names no level"
    );
    assert_eq!(v.summary.pia_g, [0.59, 0.63]);
    // Figure 16: black-and-white checkerboards only: types 1 (4 targets), 2 (5), 3 (7), 3_M (2)
    // and 3_S (2) of the layout (scenes/README.md), not 3_R or 4.
    assert_eq!(v.tile_points.len(), 2 * 20);
    assert_eq!(
        v.tile_bins.iter().map(|b| b.stats.n).sum::<usize>(),
        v.tile_points.len()
    );
    assert_eq!(series.targets.len(), 28);
}

fn shaketrack(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_shaketrack"))
        .args(args)
        .env("CI", "1")
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn command_writes_metrics_and_report_and_rejects_bad_input() {
    let fx = fixture();
    let out = fx.root.join("scored");
    let o = shaketrack(&[
        "validate",
        "--track",
        s(&fx.track),
        "--truth",
        s(&fx.truth),
        "--out",
        s(&out),
        "--mce-r-percent",
        "100",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "metrics.json",
        "metrics.csv",
        "series.csv",
        "regions.csv",
        "camera.csv",
        "report.html",
        "figures/region1_series.png",
        "figures/patterns_accel.svg",
        "figures/tile_size_bins.png",
        "figures/camera.png",
        "figures/filter_phase.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let v = Validation::read(&out).unwrap();
    assert_eq!((v.seed, v.version.as_str()), (0, shaketrack::VERSION));
    assert_eq!(v.summary.mce_r_percent, Some(100.0));
    let csv = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    assert!(csv.starts_with(&format!("# shaketrack {} seed 0", shaketrack::VERSION)));
    assert_eq!(csv.lines().count(), 2 + 56);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("data:image/png;base64,") && html.contains("Figure 15"));
    // `report` re-renders the same page from the folder alone.
    let o = shaketrack(&["report", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(out.join("report.html")).unwrap(),
        html
    );
    // Two folders: the cross-test report (the same test twice normalises to (1, 1)).
    let copy = fx.root.join("scored2");
    let o = shaketrack(&[
        "validate",
        "--track",
        s(&fx.track),
        "--truth",
        s(&fx.truth),
        "--out",
        s(&copy),
        "--mce-r-percent",
        "67",
        "--event",
        "default (MID 15-like)",
    ]);
    assert!(o.status.success());
    let cross = fx.root.join("cross");
    let o = shaketrack(&["report", s(&out), s(&copy), "--out", s(&cross)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(cross.join("report.html")).unwrap();
    assert!(html.contains("Figure 14") && cross.join("figures/figure14.png").exists());

    // Error cases: the message names the file (and line or target); nothing is written.
    let bad = fx.root.join("bad");
    let run = |track: &Path| {
        let o = shaketrack(&[
            "validate",
            "--track",
            s(track),
            "--truth",
            s(&fx.truth),
            "--out",
            s(&bad),
        ]);
        assert!(!o.status.success());
        assert!(!bad.exists(), "no partial output");
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let t2 = fx.root.join("track2");
    std::fs::create_dir_all(&t2).unwrap();
    for f in ["camera.csv", "summary.json"] {
        std::fs::copy(fx.track.join(f), t2.join(f)).unwrap();
    }
    let e = run(&t2);
    assert!(e.contains("displacements.csv"), "{e}");
    let text = std::fs::read_to_string(fx.track.join("displacements.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // Cut inside line 1001 (line 1 is the header).
    let mut cut = lines[..1000].join("\n");
    cut.push('\n');
    cut.push_str(&lines[1000][..10]);
    std::fs::write(t2.join("displacements.csv"), cut).unwrap();
    let e = run(&t2);
    assert!(
        e.contains("displacements.csv:1001") && e.contains("expected 6"),
        "{e}"
    );
    let renamed = text.replacen(",r3-t1,", ",r9-t9,", 1);
    std::fs::write(t2.join("displacements.csv"), renamed).unwrap();
    let e = run(&t2);
    assert!(e.contains("unknown target r9-t9"), "{e}");
    let stationary = text.replacen(",r3-t1,", ",A1,", 1);
    std::fs::write(t2.join("displacements.csv"), stationary).unwrap();
    let e = run(&t2);
    assert!(
        e.contains("target A1 is a ground target: only moving (roof) targets"),
        "{e}"
    );

    // A truth with a row missing: the line where the frames stop following each other.
    let truth2 = fx.root.join("truth2");
    std::fs::create_dir_all(&truth2).unwrap();
    let truth1 = fx.truth.join("truth");
    for f in std::fs::read_dir(&truth1).unwrap() {
        let f = f.unwrap().path();
        std::fs::copy(&f, truth2.join(f.file_name().unwrap())).unwrap();
    }
    let targets = std::fs::read_to_string(truth1.join("targets.csv")).unwrap();
    let lines: Vec<&str> = targets.lines().collect();
    // The second frame's row of the first roof target goes.
    let roof: Vec<usize> = (1..lines.len())
        .filter(|&i| lines[i].contains(",r1-t1,roof,"))
        .take(3)
        .collect();
    let kept: Vec<&str> = (0..lines.len())
        .filter(|&i| i != roof[1])
        .map(|i| lines[i])
        .collect();
    std::fs::write(truth2.join("targets.csv"), kept.join("\n") + "\n").unwrap();
    let o = shaketrack(&[
        "validate",
        "--track",
        s(&fx.track),
        "--truth",
        s(&truth2),
        "--out",
        s(&bad),
    ]);
    assert!(!o.status.success() && !bad.exists());
    let e = String::from_utf8_lossy(&o.stderr);
    // Line numbers from 1; the row after the cut one moved up a line.
    let line = roof[2];
    assert!(
        e.contains(&format!(
            "targets.csv:{line}: target r1-t1: frame 2 where frame 1"
        )),
        "{e}"
    );
}
