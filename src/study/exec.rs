//! Running a study: each run of a shard is resolved into its own scene and put through the
//! closed loop ([`run_scene`], which also scores it against both truths) into
//! `<out>/runs/<run id>/`, which appears whole (a staged folder renamed into place) with its
//! completion marker [`DONE_MARKER`] inside, so a run folder either is finished or is redone.
//!
//! A run folder holds what `shaketrack run` writes (`truth/`, `survey.toml`, `track-<method>/`,
//! `budget-*.csv`, `budget.json`, one `validation-<method>/` folder per method: what
//! `shaketrack validate` writes, `metrics.json`, series, `report.html`), the resolved
//! `scene.toml` the run analysed (its base files merged, the patches applied), and the marker,
//! a [`RunRecord`].
//!
//! The study's folder and a scores folder (`--export-scores`) carry shaketrack's output marker
//! (`crate::pipeline::output::MARKER`, kinds `study` and `scores`); [`prepare_root`] creates
//! them and refuses an existing folder that is not one.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{DONE_MARKER, Plan, Run, Shard, StudyError, is_done, resolve_scene, scene_digest};
use crate::pipeline::closed_loop::validation_dir_name;
use crate::pipeline::output::{Marker, OutputError, check_out, mark};
use crate::pipeline::{RunOptions, StagedDir, run_scene};
use crate::reconstruct::PlaneMode;
use crate::scene::Scene;
use crate::track::Method;
use crate::validate::METRICS_FILE;

/// The folder of the runs inside a study's output folder.
pub const RUNS_DIR: &str = "runs";

/// The resolved scene a run analysed, inside its folder.
pub const SCENE_FILE: &str = "scene.toml";

/// Options of [`run_study`].
#[derive(Debug, Clone, PartialEq)]
pub struct StudyOptions {
    /// The study's output folder.
    pub out: PathBuf,
    /// The slice of the plan to run.
    pub shard: Shard,
    /// Runs at a time: 1 runs them one after the other, each using every core (the closed loop
    /// is parallel inside); N > 1 runs N at once on a pool of N threads.
    pub jobs: usize,
    /// Analyse only the first N frames of each run (overrides the study file's `max_frames`).
    pub max_frames: Option<usize>,
    /// Rerun the finished runs too (each folder is replaced when its new run is complete).
    pub rerun: bool,
}

/// The folder of `run` in the study output folder `out`.
pub fn run_dir(out: &Path, run: &Run) -> PathBuf {
    out.join(RUNS_DIR).join(&run.id)
}

/// Where a run of a plan stands in a study folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RunState {
    /// Not finished (no folder, or no completion marker).
    Unfinished,
    /// Finished, but not what the plan asks now: the reason. Redone by the next study.
    Stale(String),
    /// Finished as the plan asks.
    Done,
}

/// Whether `run` has finished in the study folder `out` as the plan asks: its marker must record
/// the digest of the scene the plan resolves for it now ([`scene_digest`]), the plan's methods
/// and `max_frames` (the study file's, or `max_frames` when given).
pub fn run_state(plan: &Plan, run: &Run, out: &Path, max_frames: Option<usize>) -> RunState {
    let dir = run_dir(out, run);
    if !is_done(&dir) {
        return RunState::Unfinished;
    }
    let record = match RunRecord::read(&dir) {
        Ok(r) => r,
        Err(e) => return RunState::Stale(format!("unreadable marker: {e}")),
    };
    let max_frames = max_frames.or(plan.spec.max_frames);
    if record.id != run.id {
        return RunState::Stale(format!("the marker is of run {}", record.id));
    }
    if record.methods != plan.spec.methods {
        return RunState::Stale(format!(
            "run with methods {:?}, the plan asks {:?}",
            record.methods, plan.spec.methods
        ));
    }
    if record.max_frames != max_frames {
        let show = |m: Option<usize>| m.map_or("all".to_string(), |n| n.to_string());
        return RunState::Stale(format!(
            "run with max_frames {}, the plan asks {}",
            show(record.max_frames),
            show(max_frames)
        ));
    }
    match resolve_scene(&plan.scene_path(run), &run.patches, run.seed) {
        Ok(doc) if scene_digest(&doc) == record.scene_sha256 => RunState::Done,
        Ok(_) => RunState::Stale("the scene it resolves to has changed since it ran".into()),
        Err(e) => RunState::Stale(format!("its scene does not resolve: {e}")),
    }
}

/// The runs of `shard`, each with where it stands in the study folder `out` ([`run_state`]), in
/// plan order: what `study --list` prints.
pub fn progress<'p>(
    plan: &'p Plan,
    out: &Path,
    shard: Shard,
    max_frames: Option<usize>,
) -> Vec<(&'p Run, RunState)> {
    plan.shard(shard)
        .map(|r| (r, run_state(plan, r, out, max_frames)))
        .collect()
}

/// Makes `root` ready to hold a study's runs (kind `study`) or exported scores (`scores`): a
/// missing folder is created with shaketrack's marker of the first of `kinds`; an existing one
/// must carry the marker of one of `kinds`. `inputs` (the study file, its scenes) may not lie in
/// it nor contain it.
pub fn prepare_root(root: &Path, kinds: &[&str], inputs: &[&Path]) -> Result<(), StudyError> {
    let fail = |message: String| StudyError::Folder {
        path: root.display().to_string(),
        message,
    };
    match check_out(root, inputs, true) {
        Ok(()) => {}
        Err(e @ OutputError::NotOurs { .. }) if root.is_dir() && is_legacy_study(root) => {
            return Err(fail(format!(
                "{e} (if it is a study folder written before shaketrack marked its folders, \
                 mark it: write {{\"tool\": \"shaketrack\", \"format\": 1, \"version\": \"\", \
                 \"kind\": \"study\"}} into {}/{})",
                root.display(),
                crate::pipeline::output::MARKER
            )));
        }
        Err(e) => return Err(fail(e.to_string())),
    }
    match Marker::read(root) {
        Some(m) if kinds.contains(&m.kind.as_str()) => Ok(()),
        Some(m) => Err(fail(format!(
            "{}: it is a shaketrack {} folder, not a {} folder",
            root.display(),
            m.kind,
            kinds.join(" or ")
        ))),
        None => std::fs::create_dir_all(root)
            .and_then(|()| mark(root, kinds.first().copied().unwrap_or("study")))
            .map_err(|e| fail(format!("{}: {e}", root.display()))),
    }
}

/// A folder that looks like a study's (a `runs/` folder) but has no marker.
fn is_legacy_study(root: &Path) -> bool {
    root.join(RUNS_DIR).is_dir()
}

/// Run indices as a Slurm `--array` list: consecutive indices as `a-b`, the rest joined by
/// commas (`0-3,6,9-10`); empty for none. The indices are sorted and deduplicated first.
pub fn slurm_array_list(indices: &[usize]) -> String {
    let mut v = indices.to_vec();
    v.sort_unstable();
    v.dedup();
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j + 1 < v.len() && v[j + 1] == v[j] + 1 {
            j += 1;
        }
        parts.push(if j == i {
            v[i].to_string()
        } else {
            format!("{}-{}", v[i], v[j])
        });
        i = j + 1;
    }
    parts.join(",")
}

/// A finished run: the completion marker's content.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// `shaketrack`.
    pub tool: String,
    /// The version that ran it.
    pub version: String,
    /// The study's name.
    pub study: String,
    /// The run id.
    pub id: String,
    /// Its index in the plan.
    pub index: usize,
    /// The base scene file, as given to the study (relative to the study file).
    pub scene: PathBuf,
    /// The patches applied.
    pub patches: BTreeMap<String, toml::Value>,
    /// The seed.
    pub seed: u64,
    /// The methods scored (one `validation-<method>/` folder each).
    pub methods: Vec<Method>,
    /// The digest of the resolved scene it analysed ([`scene_digest`]).
    #[serde(default)]
    pub scene_sha256: String,
    /// The frame limit it was asked for (`None`: the whole test).
    #[serde(default)]
    pub max_frames: Option<usize>,
    /// Frames analysed.
    pub frames: usize,
    /// Video length analysed, s.
    pub video_s: f64,
    /// Wall time of the run (closed loop and scoring), s.
    pub wall_s: f64,
}

impl RunRecord {
    /// Reads the marker of the run folder `dir`.
    pub fn read(dir: &Path) -> Result<RunRecord, StudyError> {
        let path = dir.join(DONE_MARKER);
        let text = std::fs::read_to_string(&path).map_err(|source| StudyError::Io {
            path: path.display().to_string(),
            error: source,
        })?;
        serde_json::from_str(&text).map_err(|e| StudyError::Parse {
            path: path.display().to_string(),
            line: e.line(),
            message: e.to_string(),
        })
    }
}

/// What became of one run.
#[derive(Debug)]
pub enum RunStatus {
    /// Already finished (its marker is there): not run again.
    Skipped,
    /// Run now.
    Done(RunRecord),
    /// Failed; the error names the run. Its folder is not written, so a resumed study retries it.
    Failed(StudyError),
}

/// Runs one run of `plan` into its folder under `out` (replacing an unfinished one) and returns
/// its record. Every error names the run.
pub fn execute_run(
    plan: &Plan,
    run: &Run,
    out: &Path,
    max_frames: Option<usize>,
) -> Result<RunRecord, StudyError> {
    let fail = |message: String| StudyError::Run {
        run: run.id.clone(),
        message,
    };
    let start = Instant::now();
    let dir = run_dir(out, run);
    // Interrupted earlier attempts at this run are cleaned up by the staging itself.
    let staged = StagedDir::new_kind(&dir, "study-run")
        .map_err(|e| fail(format!("cannot create {}: {e}", dir.display())))?;
    let scene_path = plan.scene_path(run);
    let doc =
        resolve_scene(&scene_path, &run.patches, run.seed).map_err(|e| fail(e.to_string()))?;
    let text = toml::to_string(&doc).map_err(|e| fail(format!("{}: {e}", scene_path.display())))?;
    let resolved = staged.path().join(SCENE_FILE);
    let write = |p: &Path, bytes: &[u8]| {
        std::fs::write(p, bytes).map_err(|e| fail(format!("{}: {e}", p.display())))
    };
    write(&resolved, text.as_bytes())?;
    let mut scene = Scene::load(&resolved).map_err(|e| {
        fail(format!(
            "{} with patches {}: {e}",
            scene_path.display(),
            patch_list(&run.patches)
        ))
    })?;
    // Outputs name the study's scene file, not the staging folder, so that they are the same
    // wherever the study is written.
    scene.file = scene_path.clone();
    let max_frames = max_frames.or(plan.spec.max_frames);
    let options = RunOptions {
        methods: plan.spec.methods.clone(),
        plane: PlaneMode::Fixed,
        max_frames,
        allow_missing: plan.spec.allow_missing,
        gates: Default::default(),
    };
    let output =
        run_scene(&scene, staged.path(), &options, |_, _| {}).map_err(|e| fail(e.to_string()))?;
    // run_scene replaced the staging folder's contents: the resolved scene goes back in.
    write(&output.dir.join(SCENE_FILE), text.as_bytes())?;
    let record = RunRecord {
        tool: "shaketrack".into(),
        version: crate::VERSION.into(),
        study: plan.spec.name.clone(),
        id: run.id.clone(),
        index: run.index,
        scene: run.scene.clone(),
        patches: run.patches.clone(),
        seed: run.seed,
        methods: options.methods.clone(),
        scene_sha256: scene_digest(&doc),
        max_frames,
        frames: output.frames,
        video_s: output.frames as f64 / scene.camera.frame_rate_hz,
        wall_s: start.elapsed().as_secs_f64(),
    };
    let json = serde_json::to_string_pretty(&record).expect("serialisable") + "\n";
    // The marker is written last, inside the staged folder, which then appears whole.
    write(&output.dir.join(DONE_MARKER), json.as_bytes())?;
    staged
        .commit()
        .map_err(|e| fail(format!("cannot move the run into {}: {e}", dir.display())))?;
    Ok(record)
}

/// The files of a finished run that [`aggregate`](super::aggregate) reads: its marker, its
/// resolved scene, each method's `metrics.json` and, where the run wrote it, each method's
/// error budget `budget-<method>.csv` (the design table's error with the plane height known).
fn score_files(record: &RunRecord, dir: &Path) -> Vec<PathBuf> {
    let mut files = vec![PathBuf::from(DONE_MARKER), PathBuf::from(SCENE_FILE)];
    for &m in &record.methods {
        files.push(Path::new(&validation_dir_name(m)).join(METRICS_FILE));
        let budget = PathBuf::from(budget_file_name(m));
        if dir.join(&budget).is_file() {
            files.push(budget);
        }
    }
    files
}

/// A method's error budget in a run folder: `budget-<method>.csv`.
pub fn budget_file_name(m: Method) -> String {
    format!(
        "budget-{}.csv",
        crate::pipeline::closed_loop::method_name(m)
    )
}

/// Copies the scores of every finished run of `plan` under `out` into `dest/runs/<id>/`: the
/// files [`aggregate`](super::aggregate) reads (the marker, the resolved scene, each method's
/// `metrics.json`), about 0.15 MB a run instead of the run folder's 40 MB. `dest` then
/// aggregates like `out` (`shaketrack study STUDY --out DEST --aggregate-only`), so finished
/// runs can be kept in a repository and pooled with runs made elsewhere (other machines, other
/// sessions). Each run's copy appears whole and replaces one already there; unfinished runs
/// are left out. Returns the ids copied, in plan order.
pub fn export_scores(plan: &Plan, out: &Path, dest: &Path) -> Result<Vec<String>, StudyError> {
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same(out, dest) {
        return Err(StudyError::Export {
            dest: dest.display().to_string(),
            message: "it is the study's own output folder".into(),
        });
    }
    prepare_root(dest, &["scores"], &[out])?;
    let mut copied = Vec::new();
    for run in &plan.runs {
        let dir = run_dir(out, run);
        if run_state(plan, run, out, None) != RunState::Done {
            continue;
        }
        let fail = |message: String| StudyError::Run {
            run: run.id.clone(),
            message,
        };
        let record = RunRecord::read(&dir).map_err(|e| fail(e.to_string()))?;
        let target = run_dir(dest, run);
        let staged = StagedDir::new_kind(&target, "study-run")
            .map_err(|e| fail(format!("cannot create {}: {e}", target.display())))?;
        for f in score_files(&record, &dir) {
            let (from, to) = (dir.join(&f), staged.path().join(&f));
            if let Some(parent) = to.parent() {
                std::fs::create_dir_all(parent)
                    .map_err(|e| fail(format!("{}: {e}", parent.display())))?;
            }
            std::fs::copy(&from, &to).map_err(|e| fail(format!("{}: {e}", from.display())))?;
        }
        staged.commit().map_err(|e| {
            fail(format!(
                "cannot move the scores into {}: {e}",
                target.display()
            ))
        })?;
        copied.push(run.id.clone());
    }
    Ok(copied)
}

fn patch_list(patches: &BTreeMap<String, toml::Value>) -> String {
    if patches.is_empty() {
        return "(none)".into();
    }
    patches
        .iter()
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Runs every unfinished run of the options' shard; finished runs are skipped. A failing (or
/// panicking) run is reported and the others go on. `on_event(run, status)` is called as each
/// run ends (from worker threads when `jobs > 1`). Returns each run of the shard with its
/// status, in plan order.
pub fn run_study<'p>(
    plan: &'p Plan,
    options: &StudyOptions,
    on_event: &(dyn Fn(&Run, &RunStatus) + Sync),
) -> Result<Vec<(&'p Run, RunStatus)>, StudyError> {
    let runs: Vec<&Run> = plan.shard(options.shard).collect();
    let one = |run: &'p Run| -> (&'p Run, RunStatus) {
        let state = run_state(plan, run, &options.out, options.max_frames);
        let status = if state == RunState::Done && !options.rerun {
            RunStatus::Skipped
        } else {
            match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                execute_run(plan, run, &options.out, options.max_frames)
            })) {
                Ok(Ok(record)) => RunStatus::Done(record),
                Ok(Err(e)) => RunStatus::Failed(e),
                Err(panic) => RunStatus::Failed(StudyError::Run {
                    run: run.id.clone(),
                    message: format!(
                        "panicked: {}",
                        panic
                            .downcast_ref::<String>()
                            .cloned()
                            .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                            .unwrap_or_default()
                    ),
                }),
            }
        };
        on_event(run, &status);
        (run, status)
    };
    if options.jobs > 1 {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(options.jobs)
            .build()
            .map_err(|e| StudyError::Run {
                run: "(pool)".into(),
                message: format!("cannot start {} worker threads: {e}", options.jobs),
            })?;
        Ok(pool.install(|| runs.par_iter().map(|r| one(r)).collect()))
    } else {
        Ok(runs.into_iter().map(one).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::slurm_array_list;

    #[test]
    fn slurm_array_lists_join_consecutive_indices() {
        assert_eq!(slurm_array_list(&[]), "");
        assert_eq!(slurm_array_list(&[7]), "7");
        assert_eq!(slurm_array_list(&[0, 1, 2, 3, 6, 9, 10]), "0-3,6,9-10");
        assert_eq!(slurm_array_list(&[10, 9, 3, 3, 1]), "1,3,9-10");
        assert_eq!(slurm_array_list(&[4, 5]), "4-5");
    }
}
