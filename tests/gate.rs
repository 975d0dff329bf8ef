//! The CI gate through the binary: `validate --fail-above-mm` on a track made from the exact
//! truth of `scenes/ci.toml` plus a known error (X: a constant 0.8 mm bias, so every target's
//! RMSE against the exact truth in X is 0.8 mm; Y: exact), the exit codes (3 when the gate
//! fails, 0 when it passes, 2 for a threshold that does not parse), `junit.xml` in both cases,
//! lost and unscored targets, and `run --fail-above-mm` on a few frames of the CI scene.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use shaketrack::motion::truth::{Truth, write_truth};
use shaketrack::scene::Scene;

const CI_SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/ci.toml");
const BIAS_M: f64 = 0.0008;
/// Roof targets of the CD Phase II layout.
const ROOF_TARGETS: usize = 28;

fn shaketrack(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shaketrack"))
        .args(args)
        .env("CI", "1")
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

struct Fixture {
    _dir: tempfile::TempDir,
    root: PathBuf,
    truth: PathBuf,
}

/// What to do to the track of one target.
#[derive(Clone, Copy, PartialEq)]
enum Edit {
    /// Written as measured.
    Keep,
    /// Every row `lost:occluded`, NaN.
    Lost,
    /// No row at all.
    Drop,
}

fn fixture() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().to_path_buf();
    let scene = Scene::load(CI_SCENE).unwrap();
    let truth = Truth::from_scene(&scene).unwrap();
    let tdir = root.join("sim").join("truth");
    std::fs::create_dir_all(&tdir).unwrap();
    write_truth(&truth, &tdir, 0..scene.frame_count(), || {}).unwrap();
    Fixture {
        _dir: dir,
        truth: root.join("sim"),
        root,
    }
}

/// A track folder `name` from the written truth (as a user's tracker would write one): X off by
/// [`BIAS_M`], Y exact; `edit(target)` loses or drops a target; the rows of `r1-t2` after the
/// first 10 frames say `inferred` (the rigid roof's status), `r1-t3` has no value in frames
/// 0-4 (`no_intersection`) and `r1-t4` none in frame 3 (`missing`), as `track` writes them.
fn track(fx: &Fixture, name: &str, edit: impl Fn(&str) -> Edit) -> PathBuf {
    let tdir = fx.truth.join("truth");
    let track = fx.root.join(name);
    std::fs::create_dir_all(&track).unwrap();
    let targets = std::fs::read_to_string(tdir.join("targets.csv")).unwrap();
    let mut reference: std::collections::HashMap<String, (f64, f64)> = Default::default();
    let mut out =
        std::io::BufWriter::new(std::fs::File::create(track.join("displacements.csv")).unwrap());
    writeln!(out, "frame,time_s,target,x_m,y_m,status").unwrap();
    for l in targets.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        if f[3] != "roof" {
            continue;
        }
        let (k, t, id): (usize, f64, &str) = (f[0].parse().unwrap(), f[1].parse().unwrap(), f[2]);
        let (dx, dy): (f64, f64) = (f[7].parse().unwrap(), f[8].parse().unwrap());
        let (rx, ry) = *reference.entry(id.to_string()).or_insert((dx, dy));
        match edit(id) {
            Edit::Drop => {}
            Edit::Lost => writeln!(out, "{k},{t:.6},{id},NaN,NaN,lost:occluded").unwrap(),
            Edit::Keep => {
                let status = match (id, k) {
                    ("r1-t2", 10..) => "inferred",
                    // Not measured: skipped and counted.
                    ("r1-t3", 0..5) => "no_intersection",
                    ("r1-t4", 3) => "missing",
                    _ => "tracked",
                };
                if status == "no_intersection" || status == "missing" {
                    writeln!(out, "{k},{t:.6},{id},NaN,NaN,{status}").unwrap();
                    continue;
                }
                writeln!(
                    out,
                    "{k},{t:.6},{id},{:.12},{:.12},{status}",
                    dx - rx + BIAS_M,
                    dy - ry
                )
                .unwrap();
            }
        }
    }
    drop(out);
    // The true camera (the gate does not look at it).
    let cam = std::fs::read_to_string(tdir.join("camera.csv")).unwrap();
    let mut out = std::fs::File::create(track.join("camera.csv")).unwrap();
    writeln!(
        out,
        "frame,time_s,rx,ry,rz,tx_m,ty_m,tz_m,reprojection_rms_px,inliers,status"
    )
    .unwrap();
    for l in cam.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        writeln!(
            out,
            "{},{},{},{},{},{},{},{},0.1,40,ok",
            f[0], f[1], f[2], f[3], f[4], f[5], f[6], f[7]
        )
        .unwrap();
    }
    std::fs::write(
        track.join("summary.json"),
        r#"{"tool":"shaketrack","version":"test","method":"refined","reference_frame":0}"#,
    )
    .unwrap();
    track
}

fn validate(fx: &Fixture, track: &Path, out: &str, gate: &[&str]) -> (Output, PathBuf) {
    let out = fx.root.join(out);
    let mut args = vec![
        "validate",
        "--track",
        s(track),
        "--truth",
        s(&fx.truth),
        "--out",
        s(&out),
    ];
    args.extend_from_slice(gate);
    (shaketrack(&args), out)
}

/// A `<testcase>` of a junit.xml: name, classname, RMSE property, failure message.
type Case = (String, String, f64, Option<String>);

/// The failures and the `<testcase>`s of a junit.xml.
fn junit(path: &Path) -> (usize, Vec<Case>) {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "testsuites");
    let failures: usize = root.attribute("failures").unwrap().parse().unwrap();
    let cases = root
        .descendants()
        .filter(|n| n.has_tag_name("testcase"))
        .map(|c| {
            let rmse = c
                .descendants()
                .find(|p| {
                    p.has_tag_name("property") && p.attribute("name") == Some("rmse_exact_mm")
                })
                .and_then(|p| p.attribute("value"))
                .unwrap()
                .parse()
                .unwrap_or(f64::NAN);
            let failure = c
                .children()
                .find(|n| n.has_tag_name("failure"))
                .map(|n| n.attribute("message").unwrap().to_string());
            (
                c.attribute("name").unwrap().to_string(),
                c.attribute("classname").unwrap().to_string(),
                rmse,
                failure,
            )
        })
        .collect();
    (failures, cases)
}

#[test]
fn validate_gate_exit_codes_and_junit() {
    let fx = fixture();
    let t = track(&fx, "track", |_| Edit::Keep);

    // Above the measured 0.8 mm: passes (0), junit.xml with every case passed.
    let (o, out) = validate(&fx, &t, "pass", &["--fail-above-mm", "0.85"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let (failures, cases) = junit(&out.join("junit.xml"));
    assert_eq!(failures, 0);
    // 28 targets x 2 directions, and the mean in X and Y.
    assert_eq!(cases.len(), 2 * ROOF_TARGETS + 2);
    let x = cases.iter().find(|c| c.0 == "r1-t1 X").unwrap();
    assert_eq!(x.1, "shaketrack.refined.Type 1");
    assert!((x.2 - 0.8).abs() < 1e-5, "{}", x.2);
    let y = cases.iter().find(|c| c.0 == "r3-t4 Y").unwrap();
    assert_eq!(y.1, "shaketrack.refined.Type 4");
    assert!(y.2 < 1e-5, "{}", y.2);
    // The inferred rows are scored: r1-t2 has every frame; the rows without a value are not.
    let v = shaketrack::validate::Validation::read(&out).unwrap();
    let counts = |id: &str| {
        let t = v.targets.iter().find(|s| s.target == id).unwrap();
        (t.exact.valid, t.exact.missing)
    };
    assert_eq!(counts("r1-t2"), (119, 0));
    assert_eq!(counts("r1-t3"), (114, 5));
    assert_eq!(counts("r1-t4"), (118, 1));

    // Just below: every X case and the mean of X fail (3); the outputs are complete.
    let (o, out) = validate(&fx, &t, "fail", &["--fail-above-mm", "0.75"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    for f in ["metrics.json", "metrics.csv", "report.html", "junit.xml"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let e = stderr(&o);
    assert!(
        e.contains("refined: 29 of 58 cases failed the gate (0.75 mm against the exact truth)"),
        "{e}"
    );
    assert!(
        e.contains("r1-t1 X (shaketrack.refined.Type 1): RMSE 0.800 mm against the exact truth exceeds 0.75 mm"),
        "{e}"
    );
    assert!(!e.contains("r1-t1 Y"), "{e}");
    let (failures, cases) = junit(&out.join("junit.xml"));
    assert_eq!(failures, ROOF_TARGETS + 1);
    let failed: Vec<&str> = cases
        .iter()
        .filter(|c| c.3.is_some())
        .map(|c| c.0.as_str())
        .collect();
    assert!(failed.iter().all(|n| n.ends_with(" X")), "{failed:?}");
    assert!(failed.contains(&"mean of the pattern groups X"));

    // Per method over the value for all: refined=0.75 wins over 2; article's is not used.
    let (o, _) = validate(
        &fx,
        &t,
        "per-method",
        &[
            "--fail-above-mm",
            "2",
            "--fail-above-mm",
            "refined=0.75",
            "--fail-above-mm",
            "article=0.1",
        ],
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("warning: --fail-above-mm article=...: not used"),
        "{}",
        stderr(&o)
    );

    // Without a threshold: junit.xml all the same, nothing fails.
    let (o, out) = validate(&fx, &t, "none", &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let (failures, cases) = junit(&out.join("junit.xml"));
    assert_eq!((failures, cases.len()), (0, 2 * ROOF_TARGETS + 2));
}

#[test]
fn bad_thresholds_are_refused_before_any_output() {
    let fx = fixture();
    let t = track(&fx, "track", |_| Edit::Keep);
    for (value, why) in [
        ("-1", "not a valid threshold"),
        ("nan", "not a valid threshold"),
        ("0", "not a valid threshold"),
        ("refined=", "no value"),
        ("bogus=1", "unknown method \"bogus\""),
        ("1mm", "is not a number"),
    ] {
        let (o, out) = validate(&fx, &t, "bad", &["--fail-above-mm", value]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{value}: {e}");
        assert!(
            e.contains("--fail-above-mm") && e.contains(why),
            "{value}: {e}"
        );
        assert!(!out.exists(), "{value}: no output");
    }
    // Twice for every method, and a method this track is not of: errors (1), no output.
    for (args, why) in [
        (
            &["--fail-above-mm", "1", "--fail-above-mm", "2"][..],
            "a second threshold",
        ),
        (
            &["--fail-above-mm", "article=1"][..],
            "no threshold applies to the track's method \"refined\"",
        ),
    ] {
        let (o, out) = validate(&fx, &t, "bad", args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(e.contains(why), "{args:?}: {e}");
        assert!(!out.exists(), "{args:?}: no output");
    }
}

#[test]
fn lost_and_unscored_targets_fail_the_gate() {
    let fx = fixture();
    let t = track(&fx, "track", |id| match id {
        "r2-t3" => Edit::Lost,
        "r5-t3r" => Edit::Drop,
        _ => Edit::Keep,
    });
    // A bound no measured target comes near: only the lost and the missing target fail.
    let (o, out) = validate(&fx, &t, "gated", &["--fail-above-mm", "50"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("r2-t3 X (shaketrack.refined.Type 3): lost: no valid sample in 119 frames"),
        "{e}"
    );
    assert!(
        e.contains("r5-t3r Y (shaketrack.refined.Type 3_R): not scored: the track has no row"),
        "{e}"
    );
    let (failures, cases) = junit(&out.join("junit.xml"));
    assert_eq!(failures, 4);
    assert_eq!(cases.len(), 2 * ROOF_TARGETS + 2);
    let v = shaketrack::validate::Validation::read(&out).unwrap();
    assert_eq!(v.unscored.len(), 1);
    assert_eq!(v.unscored[0].target, "r5-t3r");
    // Without a threshold they are skipped, and the exit code is 0.
    let (o, out) = validate(&fx, &t, "report-only", &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(out.join("junit.xml")).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    assert_eq!(doc.root_element().attribute("skipped"), Some("4"));
}

#[test]
fn the_ci_scene_checks_and_run_gates_a_few_frames() {
    let o = shaketrack(&["scene", "check", CI_SCENE]);
    assert!(o.status.success(), "{}", stderr(&o));
    let scene = Scene::load(CI_SCENE).unwrap();
    assert_eq!(scene.frame_count(), 119);

    let dir = tempfile::tempdir().unwrap();
    // A per-method threshold for a method not run: refused before anything is written.
    let out = dir.path().join("refused");
    let o = shaketrack(&[
        "run",
        CI_SCENE,
        "--method",
        "refined",
        "--max-frames",
        "5",
        "--out",
        s(&out),
        "--fail-above-mm",
        "article=1",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("method article is not scored here"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
    // A bound of 0.1 µm fails (3) with the whole run written, junit.xml included.
    let out = dir.path().join("run");
    let o = shaketrack(&[
        "run",
        CI_SCENE,
        "--method",
        "refined",
        "--max-frames",
        "5",
        "--out",
        s(&out),
        "--fail-above-mm",
        "refined=0.0001",
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("refined: "), "{}", stderr(&o));
    for f in [
        "report.html",
        "validation-refined/metrics.json",
        "validation-refined/junit.xml",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let (failures, cases) = junit(&out.join("validation-refined/junit.xml"));
    assert!(failures > 0 && cases.len() == 2 * ROOF_TARGETS + 2);
    // The clip starts in the strongest shaking: the accelerometer comparison is flagged.
    let metrics = std::fs::read_to_string(out.join("validation-refined/metrics.json")).unwrap();
    let v: shaketrack::validate::Validation = serde_json::from_str(&metrics).unwrap();
    assert!(
        v.warnings.len() == 1 && v.warnings[0].contains("assumes the clip begins at rest"),
        "{:?}",
        v.warnings
    );
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("from rest"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
}

/// The whole CI scene with the refined trackers (about 20 CPU-s) passes a 1 mm gate: every
/// target's RMSE against the exact truth is under 1 mm (0.2-0.45 mm when measured).
#[test]
fn the_ci_scene_passes_a_1_mm_gate_with_the_refined_trackers() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ci");
    let o = shaketrack(&[
        "run",
        CI_SCENE,
        "--method",
        "refined",
        "--out",
        s(&out),
        "--fail-above-mm",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let (failures, cases) = junit(&out.join("validation-refined/junit.xml"));
    assert_eq!((failures, cases.len()), (0, 2 * ROOF_TARGETS + 2));
    let worst = cases.iter().map(|c| c.2).fold(0.0, f64::max);
    assert!(worst > 0.05 && worst < 1.0, "{worst}");
}
