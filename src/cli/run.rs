//! `shaketrack run SCENE`: simulate, render lazily, track, reconstruct, score, gate.

use std::path::{Path, PathBuf};
use std::time::Instant;

use shaketrack::pipeline::closed_loop::method_name;
use shaketrack::pipeline::output::check_out;
use shaketrack::pipeline::{RunOptions, run_scene};
use shaketrack::reconstruct::PlaneMode;
use shaketrack::scene::Scene;
use shaketrack::track::Method;
use shaketrack::validate::{JUNIT_FILE, ThresholdSpec, Thresholds};

use super::progress_bar;

/// Options of `run`.
pub struct RunArgs<'a> {
    /// The scene file.
    pub scene: &'a Path,
    /// The output folder (default: the scene's `[output] directory`).
    pub out: Option<&'a Path>,
    /// The methods.
    pub methods: Vec<Method>,
    /// The roof model.
    pub plane: PlaneMode,
    /// Only the first N frames.
    pub max_frames: Option<usize>,
    /// Override the scene's seed.
    pub seed: Option<u64>,
    /// Go on without a target not found in the reference frame.
    pub allow_missing: bool,
    /// Replace an earlier shaketrack output at the output folder.
    pub force: bool,
    /// `--fail-above-mm`: the gate's thresholds.
    pub fail_above_mm: &'a [ThresholdSpec],
}

/// Runs `run`.
pub fn run(a: &RunArgs) -> anyhow::Result<()> {
    let gates = Thresholds::from_specs(a.fail_above_mm)?;
    let methods: Vec<&str> = a.methods.iter().map(|&m| method_name(m)).collect();
    gates
        .check_methods(&methods)
        .map_err(|e| anyhow::anyhow!("--fail-above-mm: {e}"))?;
    let mut scene = Scene::load(a.scene)?;
    if let Some(seed) = a.seed {
        scene.seed = seed;
    }
    let out: PathBuf = match a.out {
        Some(p) => p.to_path_buf(),
        None => scene.output.directory_for(&scene.name),
    };
    check_out(&out, &[a.scene], a.force)?;
    let frames = scene.frame_count().min(a.max_frames.unwrap_or(usize::MAX));
    let options = RunOptions {
        methods: a.methods.clone(),
        plane: a.plane,
        max_frames: a.max_frames,
        allow_missing: a.allow_missing,
        gates,
    };
    let pb = progress_bar(frames, "run");
    let start = Instant::now();
    let result = run_scene(&scene, &out, &options, |_, warnings| {
        for w in warnings {
            pb.println(format!("warning: {w}"));
        }
        pb.inc(1);
    })?;
    pb.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let test_s = frames as f64 / scene.camera.frame_rate_hz;
    println!(
        "{}: {frames} frames ({test_s:.1} s of video) in {wall:.1} s ({:.1} frames/s, {:.2}x real time), seed {}",
        scene.name,
        frames as f64 / wall,
        test_s / wall,
        scene.seed
    );
    let r = &result.render;
    println!(
        "lazy rendering: {:.0} of {} tiles of {} px per frame ({:.1} % of each frame), {:.2} instants per tile, {:.0} pixels read per frame ({:.1} % of the tiles' pixels) (render.json)",
        r.mean_tiles_per_frame,
        r.tiles_per_frame,
        r.tile_size,
        r.frame_share * 100.0,
        r.mean_instants_per_tile,
        r.mean_pixels_read_per_frame,
        r.read_share_of_tiles * 100.0
    );
    for (((t, (m, budget)), v), gate) in result
        .tracks
        .iter()
        .zip(&result.budgets)
        .zip(&result.validations)
        .zip(&result.gates)
    {
        println!(
            "{}: {} frames without pose, {} targets lost, median pose reprojection RMS {:.3} px",
            method_name(*m),
            t.summary.no_pose_frames,
            t.summary.lost.len(),
            t.summary.median_reprojection_rms_px
        );
        super::validate::print_scores(v, "  ");
        for w in &v.warnings {
            println!("  warning: {w}");
        }
        println!("  error budget (RMS displacement error over all roof targets and frames, mm):");
        for r in budget {
            println!(
                "    {:22} X {:7.3}  Y {:7.3}",
                r.variant,
                r.rmse_x_m * 1e3,
                r.rmse_y_m * 1e3
            );
        }
        let junit = result
            .dir
            .join(shaketrack::pipeline::closed_loop::validation_dir_name(*m))
            .join(JUNIT_FILE);
        super::validate::print_gate(gate, &junit, "  ");
    }
    println!(
        "written to {} (reports: validation-<method>/report.html)",
        result.dir.display()
    );
    super::gate_result(&result.gates)
}
