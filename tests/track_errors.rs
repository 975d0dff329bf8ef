//! `track` on bad input and bad luck, on copies of the Mitsuba frames: a frame where too few
//! stationary targets are visible has no pose (NaN, a warning naming the frame, never the previous
//! pose); a corrupt frame is an error naming it and leaves no output; a wrong ROI names the
//! target; a survey with three stationary targets is refused; the command line reports all of it.

use std::path::{Path, PathBuf};

use shaketrack::pipeline::{AnalysisOptions, ImageFolder, TrackOptions, track};
use shaketrack::reconstruct::PlaneMode;
use shaketrack::survey::Survey;
use shaketrack::track::Method;

fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/mitsuba-roof-7")
}

fn fixture() -> serde_json::Value {
    let p = fixture_dir().join("fixture.json");
    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap()
}

/// A survey of the 8 ground targets and the 20 cm black-white 4 x 4 boards (R04-R07), with the
/// exact projections as ROIs, except the ids in `roi_offset` moved by the given pixels.
fn survey(fx: &serde_json::Value, stationary: usize, roi_offset: &[(&str, f64)]) -> String {
    let k = &fx["K"];
    let mut s = format!(
        "format = \"shaketrack-survey-1\"\n[camera]\nfx = {}\nfy = {}\ncx = {}\ncy = {}\nwidth = 3840\nheight = 2160\n[video]\nframe_rate_hz = 59.94\n",
        k[0][0], k[1][1], k[0][2], k[1][2]
    );
    let frame0 = &fx["frames"][0]["targets"];
    let mut n_stationary = 0;
    for t in fx["targets"].as_array().unwrap() {
        let id = t["id"].as_str().unwrap();
        let kind = t["kind"].as_str().unwrap();
        let ground = t["on"] == "ground";
        if !(ground || kind == "cb4_bw_20") || (ground && n_stationary == stationary) {
            continue;
        }
        let c = &frame0[id]["centre_px"];
        let off = roi_offset
            .iter()
            .find(|(i, _)| *i == id)
            .map_or(0.0, |o| o.1);
        let size = t["size"].as_f64().unwrap();
        let pattern = format!(
            "{{ checkerboard = {{ rows = 4, cols = 4, tile_m = {} }} }}",
            size / 4.0
        );
        let roi = format!("[{}, {}]", c[0].as_f64().unwrap() + off, c[1]);
        let w = &t["centre"];
        if ground {
            n_stationary += 1;
            s += &format!(
                "[[stationary]]\nid = \"{id}\"\npattern = {pattern}\nworld_m = [{}, {}, {}]\nroi_px = {roi}\n",
                w[0], w[1], w[2]
            );
        } else {
            s += &format!(
                "[[moving]]\nid = \"{id}\"\npattern = {pattern}\nz0_m = {}\nroi_px = {roi}\n",
                w[2]
            );
        }
    }
    s
}

/// Copies the fixture's frames into `dir`, calling `edit(frame, image)` on each.
fn copy_frames(dir: &Path, edit: impl Fn(usize, &mut image::RgbImage)) {
    std::fs::create_dir_all(dir).unwrap();
    for k in 0..7 {
        let name = format!("frame_{k:02}.png");
        let src = fixture_dir().join(&name);
        let mut img = image::open(&src).unwrap().to_rgb8();
        edit(k, &mut img);
        img.save(dir.join(&name)).unwrap();
    }
}

/// Paints a square of roof-grey over a target's projection.
fn hide(img: &mut image::RgbImage, centre: &serde_json::Value, half: i64) {
    let (u, v) = (
        centre[0].as_f64().unwrap() as i64,
        centre[1].as_f64().unwrap() as i64,
    );
    for y in v - half..=v + half {
        for x in u - half..=u + half {
            img.put_pixel(x as u32, y as u32, image::Rgb([118, 118, 118]));
        }
    }
}

fn options(survey_path: &Path) -> TrackOptions {
    TrackOptions {
        analysis: AnalysisOptions::new(Method::Article, PlaneMode::Fixed),
        survey_path: survey_path.to_path_buf(),
        roi_size_px: 51,
    }
}

#[test]
fn hidden_stationary_targets_give_nopose_frames_never_a_reused_pose() {
    let fx = fixture();
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    // From frame 3 on, five of the eight ground targets are covered: 3 < 4 usable.
    copy_frames(&frames, |k, img| {
        if k >= 3 {
            for id in ["G00", "G01", "G02", "G03", "G04"] {
                hide(img, &fx["frames"][k]["targets"][id]["centre_px"], 40);
            }
        }
    });
    let sp = dir.path().join("survey.toml");
    std::fs::write(&sp, survey(&fx, 8, &[])).unwrap();
    let s = Survey::read(&sp).unwrap();
    let out = dir.path().join("out");
    let mut seen = Vec::new();
    let (written, summary) = track(
        ImageFolder::open(&frames, None).unwrap(),
        &s,
        &options(&sp),
        &out,
        |k, w| seen.push((k, w.to_vec())),
    )
    .unwrap();
    assert_eq!(summary.no_pose_frames, 4);
    assert_eq!(summary.lost.iter().filter(|l| l.frame == 3).count(), 5);
    assert!(
        seen[3]
            .1
            .iter()
            .any(|w| w.contains("frame 3: no camera pose")),
        "{:?}",
        seen[3]
    );
    assert!(seen[3].1.iter().any(|w| w.contains("target G02 lost")));
    let cam = std::fs::read_to_string(written.join("camera.csv")).unwrap();
    for (k, line) in cam.lines().skip(1).enumerate() {
        let c: Vec<&str> = line.split(',').collect();
        if k < 3 {
            assert_eq!(c[10], "ok", "{line}");
        } else {
            assert_eq!(c[10], "nopose", "{line}");
            assert_eq!(c[2], "NaN", "{line}");
        }
    }
    let disp = std::fs::read_to_string(written.join("displacements.csv")).unwrap();
    for line in disp.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let k: usize = c[0].parse().unwrap();
        if k >= 3 {
            assert_eq!((c[3], c[4], c[5]), ("NaN", "NaN", "nopose"), "{line}");
        } else {
            assert_eq!(c[5], "tracked", "{line}");
        }
    }
    let warnings = std::fs::read_to_string(written.join("warnings.txt")).unwrap();
    assert!(warnings.contains("frame 6: no camera pose"), "{warnings}");
}

#[test]
fn a_corrupt_frame_is_an_error_naming_it_and_leaves_no_output() {
    let fx = fixture();
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    copy_frames(&frames, |_, _| {});
    // Frame 4 cut short.
    let f4 = frames.join("frame_04.png");
    let bytes = std::fs::read(&f4).unwrap();
    std::fs::write(&f4, &bytes[..bytes.len() / 3]).unwrap();
    let sp = dir.path().join("survey.toml");
    std::fs::write(&sp, survey(&fx, 8, &[])).unwrap();
    let s = Survey::read(&sp).unwrap();
    let out = dir.path().join("out");
    let e = track(
        ImageFolder::open(&frames, None).unwrap(),
        &s,
        &options(&sp),
        &out,
        |_, _| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("frame 4") && e.contains("frame_04.png"), "{e}");
    assert!(!out.exists(), "partial output left behind");
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn a_wrong_roi_names_the_target_and_too_few_stationary_targets_are_refused() {
    let fx = fixture();
    let dir = tempfile::tempdir().unwrap();
    let sp = dir.path().join("survey.toml");
    // R05's ROI 60 px off: nothing of the board inside it.
    std::fs::write(&sp, survey(&fx, 8, &[("R05", 60.0)])).unwrap();
    let s = Survey::read(&sp).unwrap();
    let e = track(
        ImageFolder::open(&fixture_dir(), None).unwrap(),
        &s,
        &options(&sp),
        &dir.path().join("out"),
        |_, _| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("target R05") && e.contains("reference frame 0"),
        "{e}"
    );
    std::fs::write(&sp, survey(&fx, 3, &[])).unwrap();
    let s = Survey::read(&sp).unwrap();
    let e = track(
        ImageFolder::open(&fixture_dir(), None).unwrap(),
        &s,
        &options(&sp),
        &dir.path().join("out"),
        |_, _| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("3 stationary targets") && e.contains("at least 4"),
        "{e}"
    );
    assert!(!dir.path().join("out").exists());
}

/// The rows of `displacements.csv` (after the header) whose target is not `id`.
fn rows_without(disp: &str, id: &str) -> Vec<String> {
    disp.lines()
        .skip(1)
        .filter(|l| l.split(',').nth(2) != Some(id))
        .map(String::from)
        .collect()
}

#[test]
fn with_allow_missing_a_target_not_found_is_lost_from_the_reference_frame_and_the_rest_unchanged() {
    let fx = fixture();
    let dir = tempfile::tempdir().unwrap();
    let run = |survey_text: String, frames: &Path, allow_missing: bool, name: &str| {
        let sp = dir.path().join(format!("{name}.toml"));
        std::fs::write(&sp, survey_text).unwrap();
        let s = Survey::read(&sp).unwrap();
        let mut options = options(&sp);
        options.analysis.allow_missing = allow_missing;
        let mut seen = Vec::new();
        track(
            ImageFolder::open(frames, None).unwrap(),
            &s,
            &options,
            &dir.path().join(name),
            |k, w| seen.push((k, w.to_vec())),
        )
        .map(|(written, summary)| (written, summary, seen))
    };
    let (base, _, _) = run(survey(&fx, 8, &[]), &fixture_dir(), false, "base").unwrap();
    let base_disp = std::fs::read_to_string(base.join("displacements.csv")).unwrap();

    // A moving board whose ROI holds nothing of it: lost from frame 0, NaN in every frame,
    // and every other target's rows exactly as without it (fixed plane: targets independent).
    let (out, summary, seen) = run(
        survey(&fx, 8, &[("R05", 60.0)]),
        &fixture_dir(),
        true,
        "moving",
    )
    .unwrap();
    assert_eq!(summary.lost.len(), 1, "{:?}", summary.lost);
    assert_eq!(
        (summary.lost[0].id.as_str(), summary.lost[0].frame),
        ("R05", 0)
    );
    assert_eq!(summary.lost[0].reason, "not_detected");
    assert!(
        seen[0]
            .1
            .iter()
            .any(|w| w.contains("target R05 not found at its ROI") && w.contains("frame 0")),
        "{:?}",
        seen[0]
    );
    // Reported once, not again in every later frame.
    assert!(seen[1..].iter().all(|(_, w)| w.is_empty()), "{seen:?}");
    let disp = std::fs::read_to_string(out.join("displacements.csv")).unwrap();
    let r05: Vec<&str> = disp
        .lines()
        .filter(|l| l.split(',').nth(2) == Some("R05"))
        .collect();
    assert_eq!(r05.len(), 7);
    for l in &r05 {
        let c: Vec<&str> = l.split(',').collect();
        assert_eq!(
            (c[3], c[4], c[5]),
            ("NaN", "NaN", "lost:not_detected"),
            "{l}"
        );
    }
    assert_eq!(rows_without(&disp, "R05"), rows_without(&base_disp, "R05"));
    let overlay = out.join("overlay_reference.png");
    assert!(overlay.exists(), "{}", overlay.display());

    // A ground target covered in the reference frame: the pose comes from the other seven.
    let frames = dir.path().join("frames");
    copy_frames(&frames, |k, img| {
        if k == 0 {
            hide(img, &fx["frames"][0]["targets"]["G03"]["centre_px"], 40);
        }
    });
    let e = run(survey(&fx, 8, &[]), &frames, false, "strict")
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("target G03") && e.contains("reference frame 0"),
        "{e}"
    );
    let (out, summary, _) = run(survey(&fx, 8, &[]), &frames, true, "ground").unwrap();
    assert_eq!(summary.no_pose_frames, 0);
    assert_eq!(
        summary
            .lost
            .iter()
            .map(|l| l.id.as_str())
            .collect::<Vec<_>>(),
        ["G03"]
    );
    let cam = std::fs::read_to_string(out.join("camera.csv")).unwrap();
    for line in cam.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        // Seven stationary inliers in the reference frame, eight later.
        assert_eq!(c[10], "ok", "{line}");
    }
    assert_eq!(
        cam.lines().nth(1).unwrap().split(',').nth(9),
        Some("7"),
        "{cam}"
    );

    // Five of eight covered: too few for the reference pose, an error naming them.
    copy_frames(&frames, |k, img| {
        if k == 0 {
            for id in ["G00", "G01", "G02", "G03", "G04"] {
                hide(img, &fx["frames"][0]["targets"][id]["centre_px"], 40);
            }
        }
    });
    let e = run(survey(&fx, 8, &[]), &frames, true, "too-few")
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("reference frame 0")
            && e.contains("no camera pose")
            && e.contains("not found: G00, G01, G02, G03, G04"),
        "{e}"
    );
    assert!(!dir.path().join("too-few").exists());
}

#[test]
fn the_command_line_tracks_an_image_folder_and_explains_failures() {
    let fx = fixture();
    let dir = tempfile::tempdir().unwrap();
    let sp = dir.path().join("survey.toml");
    std::fs::write(&sp, survey(&fx, 8, &[])).unwrap();
    let out = dir.path().join("out");
    let bin = env!("CARGO_BIN_EXE_shaketrack");
    let r = std::process::Command::new(bin)
        .args(["track", "--frames"])
        .arg(fixture_dir())
        .arg("--survey")
        .arg(&sp)
        .arg("--out")
        .arg(&out)
        .args(["--method", "refined", "--plane", "rigid", "--range", "0:4"])
        .env("CI", "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(
        r.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(stdout.contains("4 frames (0..4)"), "{stdout}");
    let disp = std::fs::read_to_string(out.join("displacements.csv")).unwrap();
    assert_eq!(disp.lines().count(), 1 + 4 * 4);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["method"], "refined");
    assert_eq!(summary["plane"], "rigid");

    // A wrong ROI: an error naming the target, or with --allow-missing the target lost.
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, survey(&fx, 8, &[("R06", 60.0)])).unwrap();
    let track_bad = |extra: &[&str], out: &Path| {
        std::process::Command::new(bin)
            .args(["track", "--frames"])
            .arg(fixture_dir())
            .arg("--survey")
            .arg(&bad)
            .arg("--out")
            .arg(out)
            .args(["--range", "0:2"])
            .args(extra)
            .env("CI", "1")
            .output()
            .unwrap()
    };
    let r = track_bad(&[], &dir.path().join("strict"));
    assert!(!r.status.success());
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(e.contains("target R06: not found"), "{e}");
    let lenient = dir.path().join("lenient");
    let r = track_bad(&["--allow-missing"], &lenient);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(lenient.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["lost"][0]["id"], "R06");
    assert_eq!(summary["lost"][0]["reason"], "not_detected");

    // A range that does not start at the reference frame, a missing survey, no source.
    let run = |args: &[&str]| {
        let r = std::process::Command::new(bin)
            .args(args)
            .env("CI", "1")
            .output()
            .unwrap();
        assert!(!r.status.success());
        String::from_utf8_lossy(&r.stderr).to_string()
    };
    let fdir = fixture_dir().display().to_string();
    let sps = sp.display().to_string();
    let o = dir.path().join("o2").display().to_string();
    let e = run(&[
        "track", "--frames", &fdir, "--survey", &sps, "--out", &o, "--range", "2:5",
    ]);
    assert!(e.contains("reference frame 0"), "{e}");
    let e = run(&[
        "track",
        "--frames",
        &fdir,
        "--survey",
        "/no/survey.toml",
        "--out",
        &o,
    ]);
    assert!(e.contains("/no/survey.toml"), "{e}");
    // The cause is said once: an error that prints its cause does not also chain it.
    assert_eq!(e.matches("os error 2").count(), 1, "{e}");
    let e = run(&["track", "--survey", &sps, "--out", &o]);
    assert!(e.contains("--frames") || e.contains("--video"), "{e}");
    let e = run(&[
        "track",
        "--video",
        "/no/video.mp4",
        "--survey",
        &sps,
        "--out",
        &o,
    ]);
    assert!(e.contains("/no/video.mp4") || e.contains("ffmpeg"), "{e}");
    assert!(!Path::new(&o).exists());
}

/// `track --video`: the Mitsuba frames encoded losslessly into an MP4 by ffmpeg (a runtime tool;
/// the test says so and passes vacuously only where ffmpeg is not installed) give the same
/// displacements as the image folder.
#[test]
fn a_video_tracks_like_its_frames() {
    let have = |t: &str| {
        std::process::Command::new(t)
            .arg("-version")
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if !(have("ffmpeg") && have("ffprobe")) {
        eprintln!("ffmpeg/ffprobe not installed: video input not tested here");
        return;
    }
    let fx = fixture();
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("roof.mkv");
    let st = std::process::Command::new("ffmpeg")
        .args(["-v", "error", "-framerate", "59.94", "-i"])
        .arg(fixture_dir().join("frame_%02d.png"))
        .args(["-frames:v", "4", "-c:v", "ffv1", "-pix_fmt", "bgr0"])
        .arg(&video)
        .status()
        .unwrap();
    assert!(st.success());
    let sp = dir.path().join("survey.toml");
    std::fs::write(&sp, survey(&fx, 8, &[])).unwrap();
    let s = Survey::read(&sp).unwrap();
    let from_video = dir.path().join("v");
    let from_frames = dir.path().join("f");
    track(
        shaketrack::pipeline::Video::open(&video, None).unwrap(),
        &s,
        &options(&sp),
        &from_video,
        |_, _| {},
    )
    .unwrap();
    track(
        ImageFolder::open(&fixture_dir(), Some(0..4)).unwrap(),
        &s,
        &options(&sp),
        &from_frames,
        |_, _| {},
    )
    .unwrap();
    let a = std::fs::read_to_string(from_video.join("displacements.csv")).unwrap();
    let b = std::fs::read_to_string(from_frames.join("displacements.csv")).unwrap();
    assert_eq!(a.lines().count(), 1 + 4 * 4);
    assert_eq!(a, b, "the lossless video and the frames differ");
}

/// `(frame, target) -> (x, y, status)` of a `displacements.csv`, and `(frame, target) -> status`
/// of a `pixels.csv`.
type Rows = std::collections::BTreeMap<(usize, String), (f64, f64, String)>;

fn displacement_rows(dir: &Path) -> Rows {
    let text = std::fs::read_to_string(dir.join("displacements.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            (
                (c[0].parse().unwrap(), c[2].to_string()),
                (
                    c[3].parse().unwrap(),
                    c[4].parse().unwrap(),
                    c[5].to_string(),
                ),
            )
        })
        .collect()
}

fn pixel_statuses(dir: &Path) -> std::collections::BTreeMap<(usize, String), String> {
    let text = std::fs::read_to_string(dir.join("pixels.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            ((c[0].parse().unwrap(), c[1].to_string()), c[5].to_string())
        })
        .collect()
}

/// A black frame in the middle of the sequence: every target is lost in it, found again in the
/// next frame at the ROI its group's motion predicts (status `reacquired`), and measured from then
/// on as in the sequence without the black frame.
#[test]
fn after_a_black_frame_every_target_is_reacquired_and_measured_as_without_it() {
    let fx = fixture();
    let dir = tempfile::tempdir().unwrap();
    let sp = dir.path().join("survey.toml");
    std::fs::write(&sp, survey(&fx, 8, &[])).unwrap();
    let s = Survey::read(&sp).unwrap();
    let clean = dir.path().join("clean");
    let black = dir.path().join("black");
    copy_frames(&clean, |_, _| {});
    copy_frames(&black, |k, img| {
        if k == 3 {
            img.pixels_mut().for_each(|p| *p = image::Rgb([0, 0, 0]));
        }
    });
    for method in [Method::Article, Method::Refined] {
        let opts = TrackOptions {
            analysis: AnalysisOptions::new(method, PlaneMode::Fixed),
            ..options(&sp)
        };
        let run = |frames: &Path, name: &str| {
            let (written, _) = track(
                ImageFolder::open(frames, None).unwrap(),
                &s,
                &opts,
                &dir.path().join(format!("{name}-{method:?}")),
                |_, _| {},
            )
            .unwrap();
            written
        };
        let (a, b) = (run(&clean, "clean"), run(&black, "black"));
        let (ra, rb) = (displacement_rows(&a), displacement_rows(&b));
        let pixels = pixel_statuses(&b);
        assert_eq!(ra.len(), rb.len());
        let ids: Vec<String> = pixels
            .keys()
            .filter(|(k, _)| *k == 0)
            .map(|(_, id)| id.clone())
            .collect();
        assert_eq!(ids.len(), 12, "{method:?}: 8 ground and 4 roof targets");
        for id in &ids {
            let at = |k: usize| pixels[&(k, id.clone())].as_str();
            assert!(
                at(3).starts_with("lost:"),
                "{method:?} {id} frame 3: {}",
                at(3)
            );
            assert_eq!(at(4), "reacquired", "{method:?} {id} frame 4");
            assert_eq!((at(5), at(6)), ("tracked", "tracked"), "{method:?} {id}");
        }
        for ((k, id), (x, y, status)) in &rb {
            let (x0, y0, _) = &ra[&(*k, id.clone())];
            if *k == 3 {
                assert!(x.is_nan() && y.is_nan(), "{method:?} {id} frame 3: {x} {y}");
                continue;
            }
            assert_eq!(status, "tracked", "{method:?} {id} frame {k}");
            // The same pixels but for the KLT's start from the predicted position.
            let d = (x - x0).hypot(y - y0);
            assert!(
                d < 2e-4,
                "{method:?} {id} frame {k}: {d} m from the run without it"
            );
        }
    }
}
