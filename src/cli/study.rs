//! `shaketrack study STUDY.toml [--out DIR] [--shard I/N] [--jobs N] [--max-frames N]
//! [--aggregate-only] [--export-scores DIR] [--list | --unfinished]`: argument handling only;
//! the work is in `shaketrack::study`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use shaketrack::pipeline::output::user_facing;

use shaketrack::study::{
    Plan, RunState, RunStatus, Shard, StudyOptions, aggregate, export_scores, prepare_root,
    progress, run_study, slurm_array_list,
};

/// Options of `study`.
pub struct StudyArgs<'a> {
    /// The study file.
    pub file: &'a Path,
    /// The output folder (default `out/studies/<name>`).
    pub out: Option<&'a Path>,
    /// `I/N`.
    pub shard: Option<&'a str>,
    /// Runs at a time.
    pub jobs: usize,
    /// Frames per run.
    pub max_frames: Option<usize>,
    /// Only aggregate.
    pub aggregate_only: bool,
    /// Copy the finished runs' scores here.
    pub export_scores: Option<&'a Path>,
    /// Only list the runs and whether each has finished.
    pub list: bool,
    /// Only print the unfinished runs' indices as a Slurm `--array` list.
    pub unfinished: bool,
    /// Rerun finished runs too.
    pub force: bool,
}

/// Runs `study`.
pub fn study(a: &StudyArgs) -> anyhow::Result<()> {
    let mut plan = Plan::read(a.file)?;
    // `--max-frames` stands for the study file's `max_frames` everywhere (running, listing,
    // aggregating): a run is finished when it analysed the frames asked for.
    if a.max_frames.is_some() {
        plan.spec.max_frames = a.max_frames;
    }
    let out: PathBuf = a
        .out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("out/studies").join(&plan.spec.name));
    let shard = match a.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::ALL,
    };
    if a.list || a.unfinished {
        let runs = progress(&plan, &out, shard, None);
        let open: Vec<usize> = runs
            .iter()
            .filter(|(_, state)| *state != RunState::Done)
            .map(|(r, _)| r.index)
            .collect();
        if a.unfinished {
            // Nothing on standard output when every run has finished, so that a script can
            // test for an empty list before submitting `--array=$(...)`.
            if open.is_empty() {
                eprintln!("all {} runs finished in {}", runs.len(), out.display());
            } else {
                println!("{}", slurm_array_list(&open));
            }
            return Ok(());
        }
        for (r, state) in &runs {
            match state {
                RunState::Done => println!("{:>5}  finished  {}", r.index, r.id),
                RunState::Unfinished => println!("{:>5}  -         {}", r.index, r.id),
                RunState::Stale(why) => {
                    println!("{:>5}  stale     {}", r.index, r.id);
                    eprintln!(
                        "run {} is stale ({why}): the next study run redoes it",
                        r.id
                    );
                }
            }
        }
        println!(
            "{} of {} runs{} finished in {}; unfinished run indices: {}",
            runs.len() - open.len(),
            runs.len(),
            if shard == Shard::ALL {
                String::new()
            } else {
                format!(" of shard {}/{}", shard.index, shard.count)
            },
            out.display(),
            if open.is_empty() {
                "none".to_string()
            } else {
                slurm_array_list(&open)
            }
        );
        return Ok(());
    }
    let scenes = plan.scene_files();
    let mut inputs: Vec<&Path> = vec![a.file];
    inputs.extend(scenes.iter().map(PathBuf::as_path));
    let kinds: &[&str] = if a.aggregate_only {
        &["study", "scores"]
    } else {
        &["study"]
    };
    prepare_root(&out, kinds, &inputs)?;
    if let Some(dest) = a.export_scores {
        // Checked before any run, so that a bad destination does not wait for the study.
        inputs.push(&out);
        prepare_root(dest, &["scores"], &inputs)?;
    }
    let mut failed = Vec::new();
    if !a.aggregate_only {
        let mine = plan.shard(shard).count();
        println!(
            "study {}: {} runs in the plan, {mine} in shard {}/{}, output {}",
            plan.spec.name,
            plan.runs.len(),
            shard.index,
            shard.count,
            out.display()
        );
        let pb = super::progress_bar(mine, "study");
        let failures = AtomicUsize::new(0);
        let statuses = run_study(
            &plan,
            &StudyOptions {
                out: out.clone(),
                shard,
                jobs: a.jobs.max(1),
                max_frames: a.max_frames,
                rerun: a.force,
            },
            &|run, status| {
                match status {
                    RunStatus::Skipped => pb.suspend(|| println!("skipped {} (done)", run.id)),
                    RunStatus::Done(r) => pb.suspend(|| {
                        println!(
                            "done    {}: {} frames ({:.1} s of video) in {:.1} s",
                            run.id, r.frames, r.video_s, r.wall_s
                        )
                    }),
                    RunStatus::Failed(e) => {
                        failures.fetch_add(1, Ordering::Relaxed);
                        pb.suspend(|| eprintln!("FAILED  {}", user_facing(&e.to_string())))
                    }
                }
                pb.inc(1);
            },
        )?;
        pb.finish_and_clear();
        for (_, s) in statuses {
            if let RunStatus::Failed(e) = s {
                failed.push(e.to_string());
            }
        }
    }
    let summary = aggregate(&plan, &out)?;
    println!(
        "summary: {} of {} runs aggregated into {}",
        summary.runs_done,
        summary.runs_total,
        out.join("summary").display()
    );
    if !summary.runs_stale.is_empty() {
        eprintln!(
            "warning: {} finished run(s) not aggregated: stale (another scene, methods or \
             max_frames than the plan asks; rerun the study to redo them): {}",
            summary.runs_stale.len(),
            summary.runs_stale.join(", ")
        );
    }
    if let Some(s6) = &summary.section6 {
        for m in &s6.methods {
            let mm: Vec<String> = m
                .millimetre
                .iter()
                .map(|c| format!("{} % {}", c.mce_r_percent, c.verdict))
                .collect();
            println!(
                "the article's §6 findings ({}): 1 millimetre level: {}; 2 RMSE proportional to PIA: {}; 3 smaller tiles worse: {}; 4 rings noisier: {} (summary/section6.md)",
                m.method,
                mm.join(", "),
                m.proportional.verdict,
                m.tile_size.verdict,
                m.rings.verdict
            );
        }
    }
    if let Some(dest) = a.export_scores {
        let ids = export_scores(&plan, &out, dest)?;
        println!(
            "scores of {} finished run(s) copied into {} (aggregate with --out {} --aggregate-only)",
            ids.len(),
            dest.join("runs").display(),
            dest.display()
        );
    }
    if !failed.is_empty() {
        anyhow::bail!(
            "{} run(s) failed (left unfinished; rerun to retry):\n  {}",
            failed.len(),
            failed.join("\n  ")
        );
    }
    Ok(())
}
