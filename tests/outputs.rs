//! `--out` through the release binary: an output path is never one of the command's inputs nor
//! inside one; an existing path shaketrack did not write (a user's folder, a file, a FIFO, a
//! symbolic link) is refused and left as it was; an earlier shaketrack output is replaced only
//! with `--force`; SIGTERM and SIGINT leave neither staging nor output; a staging folder left by
//! a killed process is removed by the next run into that path.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const MARKER: &str = ".shaketrack-output.json";

/// A 192 x 128 window onto the default scene's roof (cheap to simulate and render).
fn window_scene(dir: &Path) -> PathBuf {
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
"#,
        base.display()
    );
    let path = dir.join("window.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn shaketrack(args: &[&Path]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shaketrack"))
        .args(args)
        .env("CI", "1")
        .output()
        .unwrap()
}

fn p(s: &str) -> &Path {
    Path::new(s)
}

/// `simulate SCENE --out OUT --truth-only --max-frames 2` and `extra`.
fn truth_only(scene: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        p("simulate"),
        scene,
        p("--out"),
        out,
        p("--truth-only"),
        p("--max-frames"),
        p("2"),
    ];
    args.extend(extra.iter().map(|s| p(s)));
    shaketrack(&args)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// Every path under `dir` (symbolic links not followed) with its bytes (folders: empty).
fn tree(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let path = e.unwrap().path();
            let meta = std::fs::symlink_metadata(&path).unwrap();
            let rel = path.strip_prefix(dir).unwrap().to_path_buf();
            if meta.is_dir() {
                stack.push(path);
                out.insert(rel, Vec::new());
            } else if meta.is_file() {
                out.insert(rel, std::fs::read(&path).unwrap());
            } else {
                out.insert(rel, b"(special)".to_vec());
            }
        }
    }
    out
}

/// The names in `dir` that look like staging or replaced folders.
fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.contains(".partial-") || n.contains(".replaced-"))
        .collect()
}

#[test]
fn an_output_inside_or_around_an_input_is_refused_and_the_input_is_intact() {
    let dir = tempfile::tempdir().unwrap();
    let scene = window_scene(dir.path());
    // A shaketrack folder (so that only the overlap can refuse it) holding a track's inputs.
    let x = dir.path().join("x");
    let o = truth_only(&scene, &x, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::create_dir(x.join("frames")).unwrap();
    std::fs::write(x.join("frames/frame_000000.png"), b"not really a png").unwrap();
    std::fs::write(x.join("survey.toml"), b"# a survey\n").unwrap();
    let before = tree(dir.path());
    let frames = x.join("frames");
    let survey = x.join("survey.toml");
    for (out, how) in [
        (x.clone(), "contains"),
        (frames.clone(), "is"),
        (frames.join("deeper/out"), "is inside"),
        (dir.path().join("x/./frames/../frames"), "is"),
    ] {
        let o = shaketrack(&[
            p("track"),
            p("--frames"),
            &frames,
            p("--survey"),
            &survey,
            p("--out"),
            &out,
            p("--force"),
        ]);
        assert_eq!(o.status.code(), Some(1), "{}", out.display());
        let e = stderr(&o);
        assert!(e.contains(how) && e.contains("the input"), "{e}");
        assert_eq!(tree(dir.path()), before, "--out {}", out.display());
    }
    // A scene inside the output folder of `simulate` and `run`.
    let sdir = dir.path().join("scenes");
    std::fs::create_dir(&sdir).unwrap();
    let inner = sdir.join("window.toml");
    std::fs::copy(&scene, &inner).unwrap();
    let before = tree(dir.path());
    let o = truth_only(&inner, &sdir, &["--force"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("contains the input"), "{}", stderr(&o));
    let o = shaketrack(&[
        p("run"),
        &inner,
        p("--out"),
        &sdir,
        p("--max-frames"),
        p("1"),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("contains the input"), "{}", stderr(&o));
    assert_eq!(tree(dir.path()), before);
}

#[test]
fn a_users_folder_a_file_a_fifo_and_a_link_are_refused_and_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let scene = window_scene(dir.path());
    let mine = dir.path().join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("thesis.tex"), b"years of work").unwrap();
    let file = dir.path().join("notes.txt");
    std::fs::write(&file, b"a plain file").unwrap();
    let fifo = dir.path().join("fifo");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    // A link to a shaketrack folder: the link is not replaced, nor what it points to.
    let real = dir.path().join("real");
    assert!(truth_only(&scene, &real, &[]).status.success());
    let link = dir.path().join("link");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let before = tree(dir.path());
    for (out, what) in [
        (&mine, "is not a folder shaketrack wrote"),
        (&file, "is a file"),
        (&fifo, "is a FIFO"),
        (&link, "is a symbolic link"),
    ] {
        for force in [&[][..], &["--force"][..]] {
            let o = truth_only(&scene, out, force);
            assert_eq!(o.status.code(), Some(1), "{}", out.display());
            let e = stderr(&o);
            assert!(
                e.contains(what) && e.contains(&out.display().to_string()),
                "{e}"
            );
            assert_eq!(
                tree(dir.path()),
                before,
                "--out {} {force:?}",
                out.display()
            );
        }
    }
    let meta = std::fs::symlink_metadata(&link).unwrap();
    assert!(meta.file_type().is_symlink());
}

#[test]
fn a_shaketrack_folder_is_replaced_only_with_force() {
    let dir = tempfile::tempdir().unwrap();
    let scene = window_scene(dir.path());
    let out = dir.path().join("out");
    let o = truth_only(&scene, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let marker: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join(MARKER)).unwrap()).unwrap();
    assert_eq!(marker["tool"], "shaketrack");
    assert_eq!(marker["kind"], "simulate");
    assert!(marker.get("staging").is_none(), "{marker}");
    std::fs::write(out.join("extra.txt"), b"added later").unwrap();
    let before = tree(&out);
    let o = truth_only(&scene, &out, &[]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("--force") && e.contains(&out.display().to_string()),
        "{e}"
    );
    assert_eq!(tree(&out), before);
    let o = truth_only(&scene, &out, &["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!out.join("extra.txt").exists());
    assert!(out.join("truth/targets.csv").is_file() && out.join(MARKER).is_file());
    assert!(
        leftovers(dir.path()).is_empty(),
        "{:?}",
        leftovers(dir.path())
    );
}

/// Starts `simulate` rendering frames into `out`, sends `signal` once its staging folder exists,
/// and returns its exit code.
fn interrupted(signal: &str) -> (Option<i32>, String, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
    let out = dir.path().join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_shaketrack"))
        .arg("simulate")
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .args(["--max-frames", "400"])
        .env("CI", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while leftovers(dir.path()).is_empty() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no staging folder appeared"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "ended before the signal"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // Let it write for a moment.
    std::thread::sleep(Duration::from_millis(500));
    let sent = Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(child.id().to_string())
        .status()
        .unwrap();
    assert!(sent.success());
    let o = child.wait_with_output().unwrap();
    assert!(!out.exists(), "no output after {signal}");
    assert!(
        leftovers(dir.path()).is_empty(),
        "{:?}",
        leftovers(dir.path())
    );
    (o.status.code(), stderr(&o), dir)
}

#[test]
fn sigterm_and_sigint_remove_the_staging_folder() {
    let (code, e, _dir) = interrupted("TERM");
    assert_eq!(code, Some(143), "{e}");
    assert!(e.contains("SIGTERM"), "{e}");
    let (code, e, _dir) = interrupted("INT");
    assert_eq!(code, Some(130), "{e}");
}

#[test]
fn a_staging_folder_left_by_a_killed_process_is_removed_by_the_next_run() {
    let dir = tempfile::tempdir().unwrap();
    let scene = window_scene(dir.path());
    let marker = |pid: u32, ticks: u64| {
        format!(
            r#"{{ "tool": "shaketrack", "format": 1, "version": "0", "kind": "simulate",
               "staging": {{ "pid": {pid}, "start_ticks": {ticks}, "boot_id": null }} }}"#
        )
    };
    // Killed: a PID above any pid_max, and a live PID (this test's) whose start time differs
    // (the PID was reused).
    let dead = dir.path().join(".out.partial-999999999");
    let reused = dir
        .path()
        .join(format!(".out.partial-{}", std::process::id()));
    let replaced = dir.path().join(".out.replaced-999999998");
    for (d, pid) in [
        (&dead, 999_999_999),
        (&reused, std::process::id()),
        (&replaced, 999_999_998),
    ] {
        std::fs::create_dir(d).unwrap();
        std::fs::write(d.join(MARKER), marker(pid, 1)).unwrap();
        std::fs::write(d.join("half.csv"), b"1,2").unwrap();
    }
    // Without the marker: named, and left.
    let foreign = dir.path().join(".out.partial-999999997");
    std::fs::create_dir(&foreign).unwrap();
    std::fs::write(foreign.join("keep.txt"), b"not ours").unwrap();
    let o = truth_only(&scene, &dir.path().join("out"), &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!dead.exists() && !reused.exists() && !replaced.exists());
    assert_eq!(
        std::fs::read(foreign.join("keep.txt")).unwrap(),
        b"not ours"
    );
    let e = stderr(&o);
    assert!(
        e.contains("warning:") && e.contains(&foreign.display().to_string()),
        "{e}"
    );
}
