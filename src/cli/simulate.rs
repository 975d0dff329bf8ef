//! `shaketrack simulate SCENE --out DIR --truth-only`.

use std::path::Path;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use shaketrack::motion::truth::{TRUTH_DIR, Truth, write_truth};
use shaketrack::pipeline::StagedDir;
use shaketrack::scene::Scene;

/// Options of `simulate`.
pub struct SimulateOptions<'a> {
    /// The scene file.
    pub scene: &'a Path,
    /// The output folder.
    pub out: &'a Path,
    /// Write only the truth (no frames).
    pub truth_only: bool,
    /// Only the first N frames.
    pub max_frames: Option<usize>,
    /// Override the scene's seed.
    pub seed: Option<u64>,
}

fn bar(len: usize, what: &str) -> ProgressBar {
    let pb = if std::env::var_os("CI").is_some() {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(len as u64)
    };
    pb.set_style(
        ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} ({per_sec}, eta {eta})")
            .expect("template")
            .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// Runs `simulate`.
pub fn simulate(o: &SimulateOptions) -> anyhow::Result<()> {
    let mut scene = Scene::load(o.scene)?;
    if let Some(seed) = o.seed {
        scene.seed = seed;
    }
    if !o.truth_only {
        anyhow::bail!(
            "rendering frames is not wired into `simulate` in this version: run with --truth-only"
        );
    }
    let truth = Truth::from_scene(&scene)?;
    let frames = scene.frame_count().min(o.max_frames.unwrap_or(usize::MAX));
    let staged = StagedDir::new(o.out)
        .with_context(|| format!("cannot create the output folder {}", o.out.display()))?;
    let dir = staged.path().join(TRUTH_DIR);
    std::fs::create_dir_all(&dir)?;
    let pb = bar(frames, "truth");
    write_truth(&truth, &dir, 0..frames, || pb.inc(1))
        .with_context(|| format!("writing the truth into {}", o.out.display()))?;
    pb.finish_and_clear();
    let out = staged.commit()?;
    let stroke = truth.table.peak_stroke_m;
    let peak = truth.peak_roof_displacement();
    let acc = truth.peak_roof_acceleration_g();
    println!(
        "{}: {} frames at {:.2} fps, {} targets, {} accelerometer channels at {} Hz",
        scene.name,
        frames,
        scene.camera.frame_rate_hz,
        scene.targets.len(),
        truth.accelerometers.channels.len(),
        truth.accelerometers.sample_rate
    );
    println!(
        "peak table stroke X {:.3} Y {:.3} Z {:.3} m; peak roof displacement X {:.3} Y {:.3} m; \
         peak roof acceleration X {:.2} Y {:.2} g",
        stroke[0], stroke[1], stroke[2], peak[0], peak[1], acc[0], acc[1]
    );
    println!("truth written to {}", out.join(TRUTH_DIR).display());
    Ok(())
}
