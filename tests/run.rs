//! The closed loop on a few frames of the default scene: every output is there, the error
//! budget's all-exact variant is exact, and the whole folder is byte-identical on one thread and
//! on two (rendering, tracking, pose, scoring and reports are pure functions of scene and seed).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use shaketrack::pipeline::{RunOptions, run_scene};
use shaketrack::scene::Scene;

fn scene() -> Scene {
    Scene::load(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/default.toml")).unwrap()
}

fn files(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(
                    p.strip_prefix(root).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    out
}

#[test]
fn closed_loop_outputs_are_complete_and_identical_on_any_thread_count() {
    let s = scene();
    let options = RunOptions {
        max_frames: Some(5),
        ..RunOptions::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let run = |threads: usize, name: &str| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let out = dir.path().join(name);
        let r = pool.install(|| run_scene(&s, &out, &options, |_, _| {}).unwrap());
        (r, out)
    };
    let (r1, out1) = run(1, "one");
    let (_, out2) = run(2, "two");
    assert_eq!(r1.frames, 5);
    for f in [
        "report.html",
        "budget.json",
        "budget-article.csv",
        "budget-refined.csv",
        "survey.toml",
        "truth/targets.csv",
        "truth/truth.json",
        "track-article/displacements.csv",
        "track-refined/displacements.csv",
        "track-article/overlay_reference.png",
        "validation-article/metrics.json",
        "validation-refined/report.html",
        "render.json",
    ] {
        assert!(out1.join(f).is_file(), "{f} missing");
    }
    // Lazy: the trackers pulled in a small share of each frame's tiles, each frame's once.
    let rs = &r1.render;
    assert_eq!(rs.frames, 5);
    assert!(rs.rendered.tiles > 0, "{rs:?}");
    assert!(rs.frame_share < 0.15, "{rs:?}");
    assert_eq!(rs.rendered.tiles as f64, rs.mean_tiles_per_frame * 5.0);
    assert!(rs.mean_instants_per_tile >= 1.0, "{rs:?}");
    for (_, rows) in &r1.budgets {
        let exact = rows.iter().find(|r| r.variant == "all_exact").unwrap();
        assert!(exact.rmse_x_m < 1e-9 && exact.rmse_y_m < 1e-9, "{exact:?}");
        let measured = rows.iter().find(|r| r.variant == "measured").unwrap();
        assert_eq!(measured.samples, 28 * 5);
        // Millimetre-level at rest (a few tenths of a pixel of 9.2 mm).
        assert!(
            measured.rmse_x_m < 0.005 && measured.rmse_y_m < 0.005,
            "{measured:?}"
        );
    }
    let (a, b) = (files(&out1), files(&out2));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (name, bytes) in &a {
        if bytes != &b[name] {
            let (x, y) = (
                String::from_utf8_lossy(bytes),
                String::from_utf8_lossy(&b[name]),
            );
            let first = x.lines().zip(y.lines()).find(|(p, q)| p != q);
            panic!(
                "{} differs between 1 and 2 threads: {first:?}",
                name.display()
            );
        }
    }
    // The survey handed to the analysis is the perturbed one, never the exact scene.
    let survey = std::fs::read_to_string(out1.join("survey.toml")).unwrap();
    assert!(
        !survey.contains(&format!("fx = {}\n", s.camera.camera.fx)),
        "survey has the exact focal length"
    );
}
