//! `track` end to end on the independent Mitsuba 3 frames (`tests/fixtures/mitsuba-roof-7/`):
//! a survey file is written the way a user would (the exact calibration, the ground targets'
//! world coordinates, hand-placed ROIs a few pixels off), the seven 4K frames are read from the
//! folder, and the outputs are compared with the fixture's exact cameras and roof displacements.

use std::path::{Path, PathBuf};

use shaketrack::geometry::Point3;
use shaketrack::pipeline::{AnalysisOptions, ImageFolder, TrackOptions, track};
use shaketrack::reconstruct::PlaneMode;
use shaketrack::survey::Survey;
use shaketrack::track::Method;

fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/mitsuba-roof-7")
}

fn fixture() -> serde_json::Value {
    let p = fixture_dir().join("fixture.json");
    serde_json::from_str(&std::fs::read_to_string(&p).expect("fixture")).expect("json")
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap()
}

/// The survey a user would write for these frames: patterns described parametrically (they are
/// not the article's presets), ROIs 2-3 px off the true centres.
fn survey_text(fx: &serde_json::Value) -> String {
    let k = &fx["K"];
    let mut s = format!(
        "format = \"shaketrack-survey-1\"\n\n[camera]\nfx = {}\nfy = {}\ncx = {}\ncy = {}\nwidth = 3840\nheight = 2160\n\n[video]\nframe_rate_hz = 59.94\n",
        f(&k[0][0]),
        f(&k[1][1]),
        f(&k[0][2]),
        f(&k[1][2])
    );
    let frame0 = &fx["frames"][0]["targets"];
    for (i, t) in fx["targets"].as_array().unwrap().iter().enumerate() {
        let id = t["id"].as_str().unwrap();
        let c = &frame0[id]["centre_px"];
        // A hand click: off by up to 3 px.
        let (du, dv) = ((i % 7) as f64 - 3.0, ((i * 3) % 5) as f64 - 2.0);
        let pattern = if t["pattern"] == "rings" {
            "{ rings = { square_m = 0.2, edges = [{ radius_m = 0.1, inside = \"black\" }, { radius_m = 0.0666666666666667, inside = \"white\" }, { radius_m = 0.0333333333333333, inside = \"black\" }] } }".to_string()
        } else {
            let n = t["tiles"].as_u64().unwrap();
            let dark = if t["colour"] == "rw" { "red" } else { "black" };
            format!(
                "{{ checkerboard = {{ rows = {n}, cols = {n}, tile_m = {}, dark = \"{dark}\", light = \"white\" }} }}",
                f(&t["size"]) / n as f64
            )
        };
        let roi = format!("[{:.1}, {:.1}]", f(&c[0]) + du, f(&c[1]) + dv);
        let w = &t["centre"];
        if t["on"] == "ground" {
            s += &format!(
                "\n[[stationary]]\nid = \"{id}\"\npattern = {pattern}\nworld_m = [{}, {}, {}]\nroi_px = {roi}\n",
                f(&w[0]),
                f(&w[1]),
                f(&w[2])
            );
        } else {
            s += &format!(
                "\n[[moving]]\nid = \"{id}\"\npattern = {pattern}\nz0_m = {}\nroi_px = {roi}\n",
                f(&w[2])
            );
            // 5 cm tiles (as Type 3_S): the outline corners against the roof are too faint,
            // so the article's detector keeps 7, as for 3_S.
            if t["kind"] == "cb2_bw_10" {
                s += "corners = 7\n";
            }
        }
    }
    s
}

struct Row {
    frame: usize,
    target: String,
    x: f64,
    y: f64,
    status: String,
}

fn read_displacements(path: &Path) -> Vec<Row> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("frame,time_s,target,x_m,y_m,status"));
    lines
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            Row {
                frame: c[0].parse().unwrap(),
                target: c[2].to_string(),
                x: c[3].parse().unwrap(),
                y: c[4].parse().unwrap(),
                status: c[5].to_string(),
            }
        })
        .collect()
}

/// Runs `track` and returns, per target kind, the RMS displacement error (m) over frames 1-6,
/// and the worst camera-centre error (m).
fn run(method: Method, plane: PlaneMode) -> (Vec<(String, f64, usize)>, f64) {
    let fx = fixture();
    let dir = tempfile::tempdir().unwrap();
    let survey_path = dir.path().join("survey.toml");
    std::fs::write(&survey_path, survey_text(&fx)).unwrap();
    let survey = Survey::read(&survey_path).unwrap();
    let source = ImageFolder::open(&fixture_dir(), None).unwrap();
    let out = dir.path().join("out");
    let options = TrackOptions {
        analysis: AnalysisOptions::new(method, plane),
        survey_path: survey_path.clone(),
        roi_size_px: 51,
    };
    let (written, summary) = track(source, &survey, &options, &out, |_, _| {}).unwrap();
    assert_eq!(summary.frames, [0, 7]);
    assert_eq!(summary.no_pose_frames, 0);
    for f in [
        "displacements.csv",
        "displacements_all.csv",
        "camera.csv",
        "pixels.csv",
        "overlay_reference.png",
        "summary.json",
        "warnings.txt",
    ] {
        assert!(written.join(f).is_file(), "{f} missing");
    }
    // TRACK_MITSUBA_OUT=DIR keeps the output folders (and the survey) for a look.
    if let Some(keep) = std::env::var_os("TRACK_MITSUBA_OUT") {
        let dst = Path::new(&keep).join(format!("{method:?}-{plane:?}").to_lowercase());
        std::fs::create_dir_all(&dst).unwrap();
        for e in std::fs::read_dir(&written).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, dst.join(p.file_name().unwrap())).unwrap();
        }
        std::fs::copy(&survey_path, dst.join("survey.toml")).unwrap();
    }
    let rows = read_displacements(&written.join("displacements.csv"));
    assert_eq!(rows.len(), 7 * 30);
    let kind = |id: &str| {
        fx["targets"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["id"] == id)
            .unwrap()["kind"]
            .as_str()
            .unwrap()
            .to_string()
    };
    let mut per_kind: std::collections::BTreeMap<String, (f64, usize)> = Default::default();
    let mut per_frame = [(0.0f64, 0.0f64); 7];
    for r in &rows {
        let truth = &fx["frames"][r.frame]["roof_displacement_m"];
        let (ex, ey) = (r.x - f(&truth[0]), r.y - f(&truth[1]));
        if r.frame == 0 {
            assert_eq!((r.x, r.y), (0.0, 0.0), "{}", r.target);
            continue;
        }
        assert_eq!(r.status, "tracked", "frame {} target {}", r.frame, r.target);
        per_frame[r.frame].0 += ex / 30.0;
        per_frame[r.frame].1 += ey / 30.0;
        let e = per_kind.entry(kind(&r.target)).or_default();
        e.0 += ex * ex + ey * ey;
        e.1 += 1;
    }
    println!(
        "mean error per frame (mm): {}",
        per_frame
            .iter()
            .map(|(x, y)| format!("({:+.2}, {:+.2})", x * 1e3, y * 1e3))
            .collect::<Vec<_>>()
            .join(" ")
    );
    // Camera centres from camera.csv against the fixture's C.
    let cam = std::fs::read_to_string(written.join("camera.csv")).unwrap();
    let mut worst_c = 0.0f64;
    for (k, l) in cam.lines().skip(1).enumerate() {
        let c: Vec<f64> = l.split(',').take(8).map(|v| v.parse().unwrap()).collect();
        let pose = shaketrack::geometry::Pose::from_axis_angle(
            nalgebra::Vector3::new(c[2], c[3], c[4]),
            nalgebra::Vector3::new(c[5], c[6], c[7]),
        );
        let truth = &fx["frames"][k]["C"];
        let e = (pose.centre() - Point3::new(f(&truth[0]), f(&truth[1]), f(&truth[2]))).norm();
        worst_c = worst_c.max(e);
    }
    let table = per_kind
        .into_iter()
        .map(|(k, (s, n))| (k, (s / n as f64).sqrt(), n))
        .collect();
    (table, worst_c)
}

fn report(name: &str, table: &[(String, f64, usize)], worst_c: f64) {
    println!("{name}: worst camera centre error {:.1} mm", worst_c * 1e3);
    for (k, rms, n) in table {
        println!(
            "  {k:12} RMS displacement error {:.2} mm over {n}",
            rms * 1e3
        );
    }
}

/// The article's method: millimetre-level displacement, under half a pixel of the roof's
/// 9.2 mm/px for every pattern (the article's finding); the camera centre within a few
/// centimetres (eight ground targets 55 m away, each good to a few tenths of a pixel).
#[test]
fn article_method_end_to_end() {
    let (table, worst_c) = run(Method::Article, PlaneMode::Fixed);
    report("article, fixed plane", &table, worst_c);
    assert!(worst_c < 0.10, "camera centre off by {worst_c} m");
    for (k, rms, _) in &table {
        assert!(*rms < 0.0046, "{k}: RMS {rms} m");
    }
}

/// The refined trackers with the article's fixed plane: about a millimetre everywhere. Frame 6
/// also moves the roof 5 mm down, which the fixed plane turns into horizontal error of
/// 5 mm x (offset from the nadir / height above the roof), up to about 1.3 mm here: that is the
/// floor of this mode, not of the trackers.
#[test]
fn refined_method_end_to_end() {
    let (table, worst_c) = run(Method::Refined, PlaneMode::Fixed);
    report("refined, fixed plane", &table, worst_c);
    assert!(worst_c < 0.01, "camera centre off by {worst_c} m");
    for (k, rms, _) in &table {
        assert!(*rms < 0.0012, "{k}: RMS {rms} m");
    }
}

/// The rigid roof removes the fixed plane's error (frame 6's 5 mm drop): what is left is common
/// to all targets of a frame (0.3-0.65 mm, the camera pose from eight ground targets), the
/// trackers' own error is a fraction of it.
#[test]
fn refined_method_rigid_roof_end_to_end() {
    let (fixed, _) = run(Method::Refined, PlaneMode::Fixed);
    let (table, worst_c) = run(Method::Refined, PlaneMode::Rigid);
    report("refined, rigid roof", &table, worst_c);
    let total = |t: &[(String, f64, usize)]| {
        let (s, n) = t
            .iter()
            .fold((0.0, 0), |(s, n), (_, r, m)| (s + r * r * *m as f64, n + m));
        (s / n as f64).sqrt()
    };
    let (tf, tr) = (total(&fixed), total(&table));
    println!(
        "all targets: fixed {:.3} mm, rigid {:.3} mm",
        tf * 1e3,
        tr * 1e3
    );
    assert!(tr < 0.85 * tf, "rigid {tr} vs fixed {tf}");
    for (k, rms, _) in &table {
        assert!(*rms < 0.0007, "{k}: RMS {rms} m");
    }
}
