//! Silent wrong results, refused or stated, through the release binary: `validate` against a
//! truth of another seed, scene or frame rate (and `--allow-mismatch`, stated in the output);
//! duplicate and non-finite `tracked` rows; frame folders ordered and timed by the numbers in
//! their names, with gaps, duplicates and broken links refused; ids that would break a CSV
//! refused where they are parsed, and every CSV the tool writes read back; `scene check`
//! refusing what `run` cannot analyse. Small: 3 frames of the default scene.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use shaketrack::validate::{CsvReader, Validation};

const DEFAULT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/default.toml");

/// The binary under test: this build's, or `$SHAKETRACK_BIN` (another build, e.g. of the code
/// before these checks, to see each test fail on it).
fn shaketrack(args: &[&str]) -> Output {
    let bin = std::env::var_os("SHAKETRACK_BIN").map_or_else(
        || PathBuf::from(env!("CARGO_BIN_EXE_shaketrack")),
        PathBuf::from,
    );
    Command::new(bin)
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

/// A fresh folder under the build's temporary folder.
fn scratch(name: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("consistency")
        .join(name);
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(&p).unwrap();
    p
}

/// `run` of the default scene, 3 frames, the article's method (made once).
fn run3() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = scratch("run3").join("run");
        let o = shaketrack(&[
            "run",
            DEFAULT,
            "--max-frames",
            "3",
            "--method",
            "article",
            "--out",
            s(&out),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        out
    })
}

/// A scene file extending the default scene with `extra`.
fn scene_with(dir: &Path, name: &str, extra: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, format!("extends = {DEFAULT:?}\n{extra}\n")).unwrap();
    p
}

fn truth_only(scene: &str, out: &Path, frames: &str, extra: &[&str]) {
    let mut args = vec![
        "simulate",
        scene,
        "--truth-only",
        "--max-frames",
        frames,
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    let o = shaketrack(&args);
    assert!(o.status.success(), "{}", stderr(&o));
}

fn validate(track: &Path, truth: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "validate",
        "--track",
        s(track),
        "--truth",
        s(truth),
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    shaketrack(&args)
}

#[test]
fn validate_refuses_another_seeds_scenes_or_frame_rates_truth_unless_allowed() {
    let run = run3();
    let track = run.join("track-article");
    let dir = scratch("provenance");
    assert!(track.join("provenance.json").exists());
    assert!(run.join("truth/provenance.json").exists());

    // Its own truth: checked, nothing to say.
    let o = validate(&track, &run.join("truth"), &dir.join("own"), &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = Validation::read(&dir.join("own")).unwrap();
    assert!(v.provenance.checked && v.provenance.mismatches.is_empty());
    assert!(v.provenance.warnings.is_empty(), "{:?}", v.provenance);

    // Another seed's, another scene's, another frame rate's truth.
    let seed1 = dir.join("seed1");
    truth_only(DEFAULT, &seed1, "3", &["--seed", "1"]);
    let other = scene_with(&dir, "other.toml", "pre_event_s = 7.0");
    let scene2 = dir.join("scene2");
    truth_only(s(&other), &scene2, "3", &[]);
    let rate = scene_with(&dir, "rate.toml", "[camera]\nframe_rate_hz = 29.97");
    let rate2 = dir.join("rate2");
    truth_only(s(&rate), &rate2, "3", &[]);
    for (truth, field) in [
        (&seed1, "seed: track 0, truth 1"),
        (&scene2, "scene digest: track sha256:"),
        (&rate2, "frame rate: track 59.94 Hz, truth 29.97 Hz"),
    ] {
        let out = dir.join("refused");
        let o = validate(&track, truth, &out, &[]);
        let e = stderr(&o);
        assert!(!o.status.success() && !out.exists(), "{e}");
        assert!(
            e.contains("do not belong to the same test")
                && e.contains(s(&track))
                && e.contains(s(truth))
                && e.contains(field)
                && e.contains("--allow-mismatch"),
            "{e}"
        );
        // Allowed: scored, and the output says so (stdout, metrics.json, the report).
        let out = dir.join(format!("allowed-{}", truth.file_name().unwrap().display()));
        let o = validate(&track, truth, &out, &["--allow-mismatch"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            text.contains("scored with --allow-mismatch") && text.contains(field),
            "{text}"
        );
        let v = Validation::read(&out).unwrap();
        assert!(
            v.provenance.allow_mismatch
                && v.provenance.mismatches.iter().any(|m| m.contains(field))
        );
        let html = std::fs::read_to_string(out.join("report.html")).unwrap();
        assert!(html.contains("scored with --allow-mismatch"), "report");
    }

    // A truth of fewer frames than the track: meaningless, refused even with the override.
    let short = dir.join("short");
    truth_only(DEFAULT, &short, "2", &[]);
    let o = validate(&track, &short, &dir.join("x"), &["--allow-mismatch"]);
    let e = stderr(&o);
    assert!(
        !o.status.success() && e.contains("frames 0..3, the truth only 0..2"),
        "{e}"
    );
    assert!(e.contains("meaningless"), "{e}");

    // A track without provenance (written by hand, or by an older shaketrack): a warning.
    let bare = dir.join("bare");
    copy_dir(&track, &bare);
    std::fs::remove_file(bare.join("provenance.json")).unwrap();
    let o = validate(&bare, &seed1, &dir.join("bare-scored"), &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("has no provenance.json"),
        "{}",
        stderr(&o)
    );
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, to.join(p.file_name().unwrap())).unwrap();
        }
    }
}

#[test]
fn duplicate_and_non_finite_tracked_rows_are_errors_naming_the_lines() {
    let run = run3();
    let dir = scratch("rows");
    let track = dir.join("track");
    copy_dir(&run.join("track-article"), &track);
    let text = std::fs::read_to_string(track.join("displacements.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(
        lines[1].starts_with("0,") && lines[1].contains(",r1-t1,"),
        "{}",
        lines[1]
    );
    let check = |body: String, expect: &[&str]| {
        std::fs::write(track.join("displacements.csv"), body).unwrap();
        let out = dir.join("out");
        let o = validate(&track, &run.join("truth"), &out, &[]);
        let e = stderr(&o);
        assert!(!o.status.success() && !out.exists(), "{e}");
        for x in expect {
            assert!(e.contains(x), "{x:?} not in {e}");
        }
    };
    let n = lines.len();
    // An exact duplicate, at the end of the file.
    check(
        format!("{text}{}\n", lines[1]),
        &[&format!(
            "displacements.csv:{}: target r1-t1, frame 0 again (first at line 2)",
            n + 1
        )],
    );
    // A conflicting one: another value for the same target and frame.
    let conflicting = lines[1].replacen(",0.000000000,", ",0.005000000,", 1);
    check(
        format!("{text}{conflicting}\n"),
        &[&format!(
            "displacements.csv:{}: target r1-t1, frame 0 again (first at line 2)",
            n + 1
        )],
    );
    // A `tracked` row with NaN, or inf.
    let row = lines
        .iter()
        .position(|l| l.starts_with("2,") && l.ends_with(",tracked"))
        .unwrap();
    for bad in ["NaN", "inf"] {
        let mut f: Vec<String> = lines[row].split(',').map(String::from).collect();
        f[3] = bad.into();
        let mut edited: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        edited[row] = f.join(",");
        check(
            edited.join("\n") + "\n",
            &[
                &format!("displacements.csv:{}:", row + 1),
                &format!("a `tracked` row with x_m = {bad}"),
            ],
        );
    }
}

/// Three rendered frames of a cheaply rendered default scene and its survey (made once).
fn frames3() -> &'static Path {
    static SIM: OnceLock<PathBuf> = OnceLock::new();
    SIM.get_or_init(|| {
        let dir = scratch("frames3");
        let scene = scene_with(
            &dir,
            "fast.toml",
            "[render]\nmotion_blur = false\npsf = false\nbackground_textures = false\n\
             silhouette_subsamples = 1",
        );
        let out = dir.join("sim");
        let o = shaketrack(&["simulate", s(&scene), "--max-frames", "3", "--out", s(&out)]);
        assert!(o.status.success(), "{}", stderr(&o));
        out
    })
}

#[test]
fn frames_are_ordered_and_timed_by_the_numbers_in_their_names() {
    let sim = frames3();
    let dir = scratch("folders");
    // frame_9, frame_10, frame_11: as strings frame_10 sorts first.
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    for k in 0..3 {
        std::fs::copy(
            sim.join(format!("frames/frame_{k:06}.png")),
            frames.join(format!("frame_{}.png", k + 9)),
        )
        .unwrap();
    }
    let survey = std::fs::read_to_string(sim.join("survey.toml")).unwrap();
    assert!(survey.contains("reference_frame = 0\n"));
    let survey_at = |reference: usize| {
        let p = dir.join(format!("survey{reference}.toml"));
        let text = survey.replace(
            "reference_frame = 0\n",
            &format!("reference_frame = {reference}\n"),
        );
        std::fs::write(&p, text).unwrap();
        p
    };
    let survey9 = survey_at(9);
    let track = |frames: &Path, survey: &Path, out: &Path, extra: &[&str]| {
        let mut args = vec![
            "track",
            "--frames",
            s(frames),
            "--survey",
            s(survey),
            "--out",
            s(out),
        ];
        args.extend_from_slice(extra);
        shaketrack(&args)
    };
    let out = dir.join("t1");
    let o = track(&frames, &survey9, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("displacements.csv")).unwrap();
    let period = 1.0 / 59.94;
    for (k, line) in [(9, 1), (10, 29), (11, 57)] {
        let row: Vec<&str> = csv.lines().nth(line).unwrap().split(',').collect();
        assert_eq!(row[0], k.to_string(), "{csv}");
        let t: f64 = row[1].parse().unwrap();
        assert!((t - k as f64 * period).abs() < 1e-6, "frame {k} at {t} s");
        assert_eq!(row[5], "tracked", "frame {k}: {row:?}");
    }

    // A gap: refused naming the files around it; with --allow-gaps each frame keeps its time.
    std::fs::remove_file(frames.join("frame_10.png")).unwrap();
    let o = track(&frames, &survey9, &dir.join("t2"), &[]);
    let e = stderr(&o);
    assert!(!o.status.success() && !dir.join("t2").exists(), "{e}");
    assert!(
        e.contains("1 frame(s) missing: 10")
            && e.contains("frame_9.png")
            && e.contains("frame_11.png"),
        "{e}"
    );
    let out = dir.join("t3");
    let o = track(&frames, &survey9, &out, &["--allow-gaps"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning:") && stderr(&o).contains("missing (10)"));
    let csv = std::fs::read_to_string(out.join("displacements.csv")).unwrap();
    let row: Vec<&str> = csv.lines().nth(29).unwrap().split(',').collect();
    assert_eq!(row[0], "11");
    let t: f64 = row[1].parse().unwrap();
    assert!((t - 11.0 * period).abs() < 1e-6, "frame 11 at {t} s");

    // The same number twice, a broken symbolic link: errors naming the files.
    std::fs::copy(frames.join("frame_9.png"), frames.join("frame_011.png")).unwrap();
    let o = track(&frames, &survey9, &dir.join("t4"), &["--allow-gaps"]);
    let e = stderr(&o);
    assert!(
        !o.status.success() && e.contains("frame 11 is given twice"),
        "{e}"
    );
    assert!(
        e.contains("frame_011.png") && e.contains("frame_11.png"),
        "{e}"
    );
    std::fs::remove_file(frames.join("frame_011.png")).unwrap();
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(dir.join("nowhere.png"), frames.join("frame_12.png")).unwrap();
        let o = track(&frames, &survey9, &dir.join("t5"), &["--allow-gaps"]);
        let e = stderr(&o);
        assert!(!o.status.success() && e.contains("frame_12.png"), "{e}");
        assert!(e.contains("symbolic link"), "{e}");
    }
}

#[test]
fn ids_that_would_break_a_csv_are_refused_where_they_are_parsed() {
    let dir = scratch("ids");
    for (id, shown) in [
        (r#""a,b""#, r#""a,b""#),
        (r#"'say"x'"#, r#"'"'"#),
        (r#""two\nlines""#, r#"'\n'"#),
        (r#""""#, "empty"),
    ] {
        let scene = scene_with(
            &dir,
            "bad.toml",
            &format!(
                "[[targets]]\nid = {id}\ntype = \"1\"\nmount = \"roof\"\nposition_m = [0.0, 0.0]\n\
                 region = 1"
            ),
        );
        for cmd in [
            vec!["scene", "check", s(&scene)],
            vec!["run", s(&scene), "--out", s(&dir.join("r"))],
        ] {
            let o = shaketrack(&cmd);
            let e = stderr(&o);
            assert!(
                !o.status.success() && !dir.join("r").exists(),
                "{cmd:?}: {e}"
            );
            assert!(
                e.contains("bad.toml:") && e.contains("targets.id") && e.contains(shown),
                "{cmd:?}: {e}"
            );
            assert!(e.contains("A-Z, a-z, 0-9"), "{e}");
        }
    }
    // In a survey: the file, the line, the table and the id.
    let run = run3();
    let survey = std::fs::read_to_string(run.join("survey.toml")).unwrap();
    let bad = survey.replacen("id = \"r1-t1\"", "id = \"r1,t1\"", 1);
    assert_ne!(bad, survey);
    let line = bad.lines().position(|l| l.contains("r1,t1")).unwrap() + 1;
    let p = dir.join("survey.toml");
    std::fs::write(&p, bad).unwrap();
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let o = shaketrack(&[
        "track",
        "--frames",
        s(&frames),
        "--survey",
        s(&p),
        "--out",
        s(&dir.join("t")),
    ]);
    let e = stderr(&o);
    assert!(!o.status.success(), "{e}");
    assert!(
        e.contains(&format!(
            "survey.toml:{line}: [[moving]] `id`: id \"r1,t1\" holds ','"
        )),
        "{e}"
    );
}

#[test]
fn every_csv_the_tool_writes_reads_back_and_quoted_fields_are_read() {
    let run = run3();
    // Every CSV of a run (truth, track, budget, validation) through the reader validate uses.
    let mut files = Vec::new();
    let mut stack = vec![run.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "csv") {
                files.push(p);
            }
        }
    }
    assert!(files.len() >= 12, "{files:?}");
    for f in &files {
        let mut r = CsvReader::open(f).unwrap();
        let mut rows = 0;
        while r.next_row().unwrap_or_else(|e| panic!("{e}")).is_some() {
            rows += 1;
        }
        assert!(rows > 0, "{}", f.display());
    }
    // A measurement whose every field is quoted (as another tool may write it) scores the same.
    let dir = scratch("quoted");
    let track = dir.join("track");
    copy_dir(&run.join("track-article"), &track);
    for name in ["displacements.csv", "camera.csv"] {
        let text = std::fs::read_to_string(track.join(name)).unwrap();
        let quoted: Vec<String> = text
            .lines()
            .map(|l| {
                l.split(',')
                    .map(|f| format!("\"{f}\""))
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect();
        std::fs::write(track.join(name), quoted.join("\r\n") + "\r\n").unwrap();
    }
    let o = validate(&track, &run.join("truth"), &dir.join("scored"), &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let a = Validation::read(&dir.join("scored")).unwrap();
    let b = Validation::read(&run.join("validation-article")).unwrap();
    assert_eq!(
        serde_json::to_string(&a.targets).unwrap(),
        serde_json::to_string(&b.targets).unwrap()
    );
}

#[test]
fn scene_check_refuses_what_run_cannot_analyse() {
    let dir = scratch("analysable");
    let layout = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cd-phase2/layout.toml");
    let text = std::fs::read_to_string(layout).unwrap();
    // Three of the layout's ground targets and one roof target, as the layout places them.
    let pick = |id: &str| {
        let start = text.find(&format!("id = \"{id}\"")).unwrap();
        let end = text[start..].find("\n\n").map_or(text.len(), |e| start + e);
        format!("[[targets]]\n{}\n", &text[start..end])
    };
    let three: String = ["A1", "A2", "A3", "r1-t1"]
        .iter()
        .map(|id| pick(id))
        .collect();
    let none: String = ["A1", "A2", "A3", "B1"].iter().map(|id| pick(id)).collect();
    for (name, targets, expect) in [
        (
            "three.toml",
            three,
            "it has 3 stationary targets (ground and towers); a camera pose needs at least 4",
        ),
        ("none.toml", none, "it has no moving (roof) targets"),
    ] {
        let scene = scene_with(&dir, name, &targets);
        let o = shaketrack(&["scene", "check", s(&scene)]);
        let e = stderr(&o);
        assert!(!o.status.success(), "{e}");
        assert!(
            e.contains(name) && e.contains("cannot be analysed") && e.contains(expect),
            "{e}"
        );
        let out = dir.join("r");
        let o = shaketrack(&["run", s(&scene), "--max-frames", "2", "--out", s(&out)]);
        let e2 = stderr(&o);
        assert!(!o.status.success() && !out.exists(), "{e2}");
        assert!(e2.contains(expect), "run says the same: {e2}");
    }
}
