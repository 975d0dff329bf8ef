//! `shaketrack simulate` end to end on a small window of the default scene: truth, survey and
//! frames; byte-identical files on one and two threads; MP4 through ffmpeg; a clear error and
//! no partial output when ffmpeg is missing.

use std::collections::BTreeMap;
use std::hash::{DefaultHasher, Hash, Hasher};
use std::path::{Path, PathBuf};
use std::process::Command;

use shaketrack::scene::Scene;
use shaketrack::survey::Survey;

/// A 192 x 128 window of the P1's view (the same 3743.7 px focal length) onto the roof centre with two roof targets 0.7 m apart,
/// every render effect at its default; `extra` goes at the end (e.g. an `[output]` table).
fn write_scene(dir: &Path, extra: &str) -> PathBuf {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
    let text = format!(
        r#"extends = "{}"
name = "window"
duration_s = 9.0

[camera]
physical = {{ focal_length_mm = 35.0, sensor_width_mm = 1.795, width = 192, height = 128 }}

[[targets]]
id = "W1"
type = "1"
mount = "roof"
position_m = [-0.35, 0.0]

[[targets]]
id = "W2"
type = "4"
mount = "roof"
position_m = [0.35, 0.0]
yaw_deg = 10.0
{extra}
"#,
        base.display()
    );
    let path = dir.join("window.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn simulate(scene: &Path, out: &Path, args: &[&str], env: &[(&str, &str)]) -> (bool, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_shaketrack"));
    cmd.arg("simulate")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args(args);
    cmd.env("CI", "1");
    for (k, v) in env {
        cmd.env(k, v);
    }
    let o = cmd.output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.success(), text)
}

/// Every file under `dir` (relative path) with the hash of its bytes.
fn hashes(dir: &Path) -> BTreeMap<PathBuf, u64> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, u64>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let mut h = DefaultHasher::new();
                std::fs::read(&p).unwrap().hash(&mut h);
                out.insert(p.strip_prefix(root).unwrap().to_path_buf(), h.finish());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

#[test]
fn png_frames_survey_and_truth_are_byte_identical_on_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "");
    let run = |threads: &str| {
        let out = dir.path().join(format!("out{threads}"));
        let (ok, text) = simulate(
            &scene,
            &out,
            &["--max-frames", "3"],
            &[("RAYON_NUM_THREADS", threads)],
        );
        assert!(ok, "{text}");
        assert!(text.contains("3 frames of 192x128 rendered"), "{text}");
        out
    };
    let one = run("1");
    let two = run("2");
    let h1 = hashes(&one);
    assert_eq!(h1, hashes(&two));
    let names: Vec<String> = h1.keys().map(|p| p.display().to_string()).collect();
    for f in [
        "frames/frame_000000.png",
        "frames/frame_000001.png",
        "frames/frame_000002.png",
        "survey.toml",
        "truth/targets.csv",
        "truth/camera.csv",
        "truth/truth.json",
    ] {
        assert!(names.iter().any(|n| n == f), "{f} missing from {names:?}");
    }
    assert_eq!(names.iter().filter(|n| n.starts_with("frames/")).count(), 3);
    // The frames are the scene's size, and differ from one another (the sensor noise is keyed
    // by frame).
    let a = image::open(one.join("frames/frame_000000.png"))
        .unwrap()
        .to_rgb8();
    let b = image::open(one.join("frames/frame_000001.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(a.dimensions(), (192, 128));
    assert_ne!(a, b);
    // The survey reads back and describes the written frames.
    let s = Survey::read(&one.join("survey.toml")).unwrap();
    let sc = Scene::load(&scene).unwrap();
    assert_eq!((s.camera.width, s.camera.height), (192, 128));
    assert_eq!(s.moving.len(), 2);
    assert!(s.stationary.is_empty());
    assert_eq!(s.frame_rate_hz, sc.camera.frame_rate_hz);
    // Frame 0 shows each target's dark centre (W1's centre tile, W2's inner disc) at the truth's
    // pixel, on the lighter roof, and the survey's ROI is within a few px of it.
    let csv = std::fs::read_to_string(one.join("truth/targets.csv")).unwrap();
    for (id, roi) in [("W1", s.moving[0].roi_px), ("W2", s.moving[1].roi_px)] {
        let row: Vec<&str> = csv
            .lines()
            .find(|l| l.starts_with("0,") && l.split(',').nth(2) == Some(id))
            .unwrap()
            .split(',')
            .collect();
        let (u, v): (f64, f64) = (row[10].parse().unwrap(), row[11].parse().unwrap());
        let centre = a.get_pixel(u.round() as u32, v.round() as u32)[1];
        let roof = a.get_pixel(u.round() as u32, 5)[1];
        assert!(
            centre < 110 && roof > 130,
            "{id}: centre {centre}, roof {roof}"
        );
        let d = ((roi.x - u).powi(2) + (roi.y - v).powi(2)).sqrt();
        assert!(
            d > 0.0 && d < 4.0 * 3.0 * 2f64.sqrt(),
            "{id}: ROI {roi} vs ({u}, {v})"
        );
    }
}

#[test]
fn frame_stride_and_max_frames_select_the_frames() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "[output]\nframe_stride = 2\n");
    let out = dir.path().join("out");
    let (ok, text) = simulate(&scene, &out, &["--max-frames", "5"], &[]);
    assert!(ok, "{text}");
    let mut frames: Vec<String> = std::fs::read_dir(out.join("frames"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    frames.sort();
    assert_eq!(
        frames,
        // Named by the written frame's number (scene frames 0, 2, 4), as readers order and
        // time them.
        ["frame_000000.png", "frame_000001.png", "frame_000002.png"]
    );
    // Truth for every scene frame; the survey's rate is the written video's.
    let csv = std::fs::read_to_string(out.join("truth/camera.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 5);
    let s = Survey::read(&out.join("survey.toml")).unwrap();
    assert!((s.frame_rate_hz - 59.94 / 2.0).abs() < 1e-12);
}

fn ffmpeg_available() -> bool {
    Command::new("ffmpeg").arg("-version").output().is_ok()
}

#[test]
fn mp4_video_through_ffmpeg() {
    if !ffmpeg_available() {
        eprintln!("ffmpeg not on the PATH: skipping the MP4 check");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "[output]\nframes = \"mp4\"\n");
    let out = dir.path().join("out");
    let (ok, text) = simulate(&scene, &out, &["--max-frames", "3"], &[]);
    assert!(ok, "{text}");
    assert!(!out.join("frames").exists());
    let video = out.join("video.mp4");
    let mut src = shaketrack::pipeline::Video::open(&video, None).unwrap();
    let mut n = 0;
    use shaketrack::pipeline::FrameSource;
    while let Some(f) = src.next_frame().unwrap() {
        assert_eq!((f.1.width(), f.1.height()), (192, 128));
        assert_eq!(f.0, n);
        n += 1;
    }
    assert_eq!(n, 3);
}

#[test]
fn missing_ffmpeg_is_a_clear_error_and_leaves_the_previous_output() {
    let dir = tempfile::tempdir().unwrap();
    let png = write_scene(dir.path(), "");
    let out = dir.path().join("out");
    let (ok, text) = simulate(&png, &out, &["--max-frames", "1"], &[]);
    assert!(ok, "{text}");
    let before = hashes(&out);
    let mp4 = dir.path().join("mp4.toml");
    std::fs::write(
        &mp4,
        std::fs::read_to_string(&png).unwrap() + "[output]\nframes = \"mp4\"\n",
    )
    .unwrap();
    let empty = dir.path().join("no-tools");
    std::fs::create_dir_all(&empty).unwrap();
    // `--force`: the earlier output may be replaced, but only by a complete new one.
    let (ok, text) = simulate(
        &mp4,
        &out,
        &["--max-frames", "1", "--force"],
        &[("PATH", empty.to_str().unwrap())],
    );
    assert!(!ok);
    assert!(text.contains("ffmpeg was not found"), "{text}");
    assert_eq!(hashes(&out), before, "the earlier result is untouched");
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(left.is_empty(), "staging left behind: {left:?}");
}
