//! Studies: sweeps over scene parameters and seeds, as a list of independent runs.
//!
//! A study file names one or more base scenes and the axes to sweep; [`Plan::expand`] turns it
//! into runs (the Cartesian product of the axes, times the seeds), each with a stable id derived
//! from its parameters. A run is a scene file plus *patches*: dotted TOML key paths set to values
//! (`"render.jpeg_quality" = 60`, `"targets.3.type" = "3_S"`), applied to the scene's TOML before
//! it is parsed, so any field of the scene schema can be swept without the study code knowing it.
//!
//! Runs are independent: `--shard I/N` selects every run whose index is `I mod N`, so a Slurm job
//! array (`--array=0-(N-1)`, shard `$SLURM_ARRAY_TASK_ID/N`) spreads a study over machines; a run
//! whose folder holds a completion marker recording what the plan asks of it (the same resolved
//! scene, methods and `max_frames`, see [`run_state`]) is skipped, so a study resumes where it
//! stopped; a run whose marker records anything else is stale and is redone.
//!
//! A run id is its readable part (scene stem, `axis=value` per axis, `seed<N>`, characters other
//! than ASCII letters, digits and `._-` replaced by `_`, at most [`MAX_READABLE`] characters)
//! then `__` and the first 12 hex digits of the SHA-256 of the exact scene path, patches and
//! seed ([`run_digest`]): two runs differ in id whenever they differ in what they run, however
//! their values sanitise. Two runs with the same id (a scene or an axis value listed twice) are
//! an error.
//!
//! A study's `name` is its output folder's name: 1 to 100 characters from ASCII letters, digits,
//! `.`, `_` and `-`, not starting with `.` (so no path, no hidden or parent folder).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::track::Method;

pub mod design;
pub mod exec;
pub mod section6;
pub mod summary;

pub use exec::{
    RunRecord, RunState, RunStatus, StudyOptions, execute_run, export_scores, prepare_root,
    progress, run_dir, run_state, run_study, slurm_array_list,
};
pub use summary::{Finding, Summary, aggregate};

/// Why a study could not be planned.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The study file could not be read.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// The cause (in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// The study file is not valid TOML for the schema.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A patch names a key path the scene does not have, or crosses a value that is not a table.
    #[error("{scene}: patch {key:?}: {message}")]
    Patch {
        /// The scene file.
        scene: String,
        /// The key path.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// One run of a study failed; the message names the run id and the cause.
    #[error("run {run}: {message}")]
    Run {
        /// The run id.
        run: String,
        /// What went wrong (with its causes).
        message: String,
    },
    /// Scores cannot be exported into that folder.
    #[error("exporting the scores into {dest}: {message}")]
    Export {
        /// The destination folder.
        dest: String,
        /// What is wrong.
        message: String,
    },
    /// The summary could not be written.
    #[error("summary {path}: {message}")]
    Summary {
        /// The file or folder.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// A study or scores folder that may not be used (see [`exec::prepare_root`]).
    #[error("{message}")]
    Folder {
        /// The folder.
        path: String,
        /// What is wrong, naming the folder.
        message: String,
    },
    /// A shard specification other than `I/N` with `I < N`.
    #[error("invalid shard {spec:?}: expected I/N with 0 <= I < N")]
    Shard {
        /// What was given.
        spec: String,
    },
}

/// One swept parameter: a dotted key path into the scene and the values it takes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// Dotted key path into the scene TOML (`render.jpeg_quality`; array elements by index:
    /// `targets.3.type`).
    pub key: String,
    /// The values, in order.
    pub values: Vec<toml::Value>,
    /// A short name for tables and plots (defaults to the key).
    #[serde(default)]
    pub name: Option<String>,
}

/// The study file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    /// The study's name (the output folder's name).
    pub name: String,
    /// What the study reproduces or asks, for the report.
    #[serde(default)]
    pub description: String,
    /// Base scene files, relative to the study file; each is swept over all axes.
    pub scenes: Vec<PathBuf>,
    /// Number of seeds per parameter combination.
    #[serde(default = "one")]
    pub seeds: u64,
    /// First seed.
    #[serde(default)]
    pub first_seed: u64,
    /// The methods each run analyses its frames with (default: both, on the same frames).
    #[serde(default = "both_methods")]
    pub methods: Vec<Method>,
    /// Analyse only the first N frames of each run (`--max-frames` overrides it).
    #[serde(default)]
    pub max_frames: Option<usize>,
    /// A target not found in a run's reference frame is lost from it on (NaN, counted in the
    /// tables as not measured) instead of failing the run: for sweeps where a small or distant
    /// target may not be detectable at all (default: false, the run fails naming it).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub allow_missing: bool,
    /// The swept parameters.
    #[serde(default, rename = "axis")]
    pub axes: Vec<Axis>,
}

fn one() -> u64 {
    1
}

fn both_methods() -> Vec<Method> {
    vec![Method::Article, Method::Refined]
}

/// One run of a study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Run {
    /// Position in the expanded plan (the shard key).
    pub index: usize,
    /// Stable id: scene stem, axis values and seed, e.g. `mid07__render.jpeg_quality=60__seed3`.
    pub id: String,
    /// The base scene file.
    pub scene: PathBuf,
    /// Patches (key path -> value) applied to the scene before parsing.
    pub patches: BTreeMap<String, toml::Value>,
    /// The run's seed (replaces the scene's `seed`).
    pub seed: u64,
}

/// An expanded study: every run, in a fixed order.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The study as read.
    pub spec: StudySpec,
    /// The folder the study file lives in (scene paths are relative to it).
    pub base_dir: PathBuf,
    /// Every run.
    pub runs: Vec<Run>,
}

/// A value as it stands in run ids and tables: a string as itself, an inline table as its
/// `key-value` pairs and an array as its elements, joined by `_` (`{ gain = 4.0 }` is
/// `gain-4.0`), every character other than ASCII letters, digits and `._-` replaced by `_`.
fn value_label(v: &toml::Value) -> String {
    fn plain(v: &toml::Value) -> String {
        match v {
            toml::Value::String(s) => s.clone(),
            toml::Value::Table(t) => t
                .iter()
                .map(|(k, v)| format!("{k}-{}", plain(v)))
                .collect::<Vec<_>>()
                .join("_"),
            toml::Value::Array(a) => a.iter().map(plain).collect::<Vec<_>>().join("_"),
            other => other.to_string(),
        }
    }
    plain(v)
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

impl Plan {
    /// The scene files the study reads, resolved against its folder (the inputs an output
    /// folder must not be, with the study file itself).
    pub fn scene_files(&self) -> Vec<PathBuf> {
        self.spec
            .scenes
            .iter()
            .map(|s| self.base_dir.join(s))
            .collect()
    }

    /// Reads and expands a study file.
    pub fn read(path: &Path) -> Result<Plan, StudyError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| StudyError::Io {
            path: name.clone(),
            error: source,
        })?;
        let spec: StudySpec = toml::from_str(&text).map_err(|e| StudyError::Parse {
            path: name.clone(),
            line: e
                .span()
                .map(|s| text[..s.start].matches('\n').count() + 1)
                .unwrap_or(1),
            message: e.message().to_string(),
        })?;
        check_spec(&spec, &text, &name)?;
        let plan = Plan::expand(spec, path.parent().unwrap_or(Path::new(".")).to_path_buf());
        let mut seen: BTreeMap<&str, &Run> = BTreeMap::new();
        for r in &plan.runs {
            if let Some(first) = seen.insert(&r.id, r) {
                return Err(StudyError::Parse {
                    path: name.clone(),
                    line: key_line(&text, "scenes"),
                    message: format!(
                        "runs {} and {} are the same run (scene {}, the same patches, seed {}): \
                         a scene or an axis value is listed twice",
                        first.index,
                        r.index,
                        r.scene.display(),
                        r.seed
                    ),
                });
            }
        }
        Ok(plan)
    }

    /// Expands a study: scenes × axis values (Cartesian product, last axis fastest) × seeds.
    /// Checks nothing: [`Plan::read`] refuses the studies that cannot be expanded right.
    pub fn expand(spec: StudySpec, base_dir: PathBuf) -> Plan {
        let mut runs = Vec::new();
        let combos: usize = spec.axes.iter().map(|a| a.values.len()).product();
        for scene in &spec.scenes {
            let stem = scene
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default();
            for c in 0..combos {
                let mut rest = c;
                let mut picks = vec![0; spec.axes.len()];
                for (i, a) in spec.axes.iter().enumerate().rev() {
                    picks[i] = rest % a.values.len();
                    rest /= a.values.len();
                }
                let mut patches = BTreeMap::new();
                let mut id = stem.clone();
                for (a, &p) in spec.axes.iter().zip(&picks) {
                    patches.insert(a.key.clone(), a.values[p].clone());
                    id.push_str(&format!(
                        "__{}={}",
                        a.name.as_deref().unwrap_or(&a.key),
                        value_label(&a.values[p])
                    ));
                }
                for s in 0..spec.seeds {
                    let seed = spec.first_seed.saturating_add(s);
                    let readable: String = format!("{id}__seed{seed}")
                        .chars()
                        .map(|c| {
                            if c.is_ascii_alphanumeric() || "._=-".contains(c) {
                                c
                            } else {
                                '_'
                            }
                        })
                        .take(MAX_READABLE)
                        .collect();
                    runs.push(Run {
                        index: runs.len(),
                        id: format!("{readable}__{}", run_digest(scene, &patches, seed)),
                        scene: scene.clone(),
                        patches: patches.clone(),
                        seed,
                    });
                }
            }
        }
        Plan {
            spec,
            base_dir,
            runs,
        }
    }

    /// The runs of shard `i` of `n` (every run whose index is `i mod n`).
    pub fn shard(&self, shard: Shard) -> impl Iterator<Item = &Run> {
        self.runs
            .iter()
            .filter(move |r| r.index % shard.count == shard.index)
    }
}

/// The longest readable part of a run id, characters.
pub const MAX_READABLE: usize = 150;

/// The most runs a study may expand to.
pub const MAX_RUNS: usize = 1_000_000;

/// The digest part of a run id: the first 12 hex digits of the SHA-256 of the scene path as the
/// study file gives it, each patch (`key = value` as TOML) and the seed.
pub fn run_digest(scene: &Path, patches: &BTreeMap<String, toml::Value>, seed: u64) -> String {
    let mut h = Sha256::new();
    h.update(scene.to_string_lossy().as_bytes());
    h.update(b"\n");
    for (k, v) in patches {
        h.update(format!("{k:?} = {v}\n").as_bytes());
    }
    h.update(format!("seed = {seed}\n").as_bytes());
    hex(&h.finalize())[..12].to_string()
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The 1-based line of the first top-level `key = ...` of a TOML text (1 when not found).
fn key_line(text: &str, key: &str) -> usize {
    for (i, line) in text.lines().enumerate() {
        let t = line.trim_start();
        if t.starts_with('[') {
            break;
        }
        if let Some(rest) = t.strip_prefix(key)
            && rest.trim_start().starts_with('=')
        {
            return i + 1;
        }
    }
    1
}

/// Whether `name` may name a study's output folder (see the module doc).
pub fn valid_study_name(name: &str) -> bool {
    (1..=100).contains(&name.len())
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c))
}

/// Refuses the studies that would expand to nothing, to duplicate runs or outside their folder;
/// each error names the study file, the line and the key.
fn check_spec(spec: &StudySpec, text: &str, path: &str) -> Result<(), StudyError> {
    let err = |key: &str, message: String| StudyError::Parse {
        path: path.to_string(),
        line: key_line(text, key),
        message: format!("{key}: {message}"),
    };
    if !valid_study_name(&spec.name) {
        return Err(err(
            "name",
            format!(
                "{:?} cannot name the study's output folder: use 1 to 100 ASCII letters, digits, \
                 '.', '_' or '-', not starting with '.'",
                spec.name
            ),
        ));
    }
    if spec.scenes.is_empty() {
        return Err(err("scenes", "no scene: the study has no run".into()));
    }
    if spec.seeds == 0 {
        return Err(err("seeds", "0 seeds: the study has no run".into()));
    }
    let last = spec.first_seed.checked_add(spec.seeds - 1);
    if last.is_none_or(|l| i64::try_from(l).is_err()) {
        return Err(err(
            "first_seed",
            format!(
                "seeds {} to {} + {} do not fit a TOML integer",
                spec.first_seed, spec.first_seed, spec.seeds
            ),
        ));
    }
    if spec.methods.is_empty() {
        return Err(err(
            "methods",
            "no method: nothing would be analysed".into(),
        ));
    }
    for (i, m) in spec.methods.iter().enumerate() {
        if spec.methods[..i].contains(m) {
            return Err(err("methods", format!("{m:?} is listed twice")));
        }
    }
    for (i, a) in spec.axes.iter().enumerate() {
        let axis_err = |message: String| StudyError::Parse {
            path: path.to_string(),
            line: text
                .lines()
                .position(|l| l.contains(&format!("{:?}", a.key)))
                .map_or(1, |i| i + 1),
            message: format!("axis {:?}: {message}", a.key),
        };
        if a.values.is_empty() {
            return Err(axis_err("values = []: the study has no run".into()));
        }
        if spec.axes[..i].iter().any(|b| b.key == a.key) {
            return Err(axis_err("the key is swept by two axes".into()));
        }
    }
    let combos = spec
        .axes
        .iter()
        .try_fold(spec.scenes.len() as u64, |n, a| {
            n.checked_mul(a.values.len() as u64)
        })
        .and_then(|n| n.checked_mul(spec.seeds));
    if combos.is_none_or(|n| n > MAX_RUNS as u64) {
        return Err(err(
            "seeds",
            format!("the study expands to more than {MAX_RUNS} runs"),
        ));
    }
    Ok(())
}

/// A slice of a study: shard `index` of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, `0..count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole study.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N`.
    pub fn parse(spec: &str) -> Result<Shard, StudyError> {
        let err = || StudyError::Shard {
            spec: spec.to_string(),
        };
        let (i, n) = spec.split_once('/').ok_or_else(err)?;
        let index: usize = i.trim().parse().map_err(|_| err())?;
        let count: usize = n.trim().parse().map_err(|_| err())?;
        if count == 0 || index >= count {
            return Err(err());
        }
        Ok(Shard { index, count })
    }
}

/// Applies patches to a parsed scene document. Array elements are addressed by index; a missing
/// final key in a table is added (so optional fields can be swept), a missing intermediate key is
/// an error naming the key path.
pub fn apply_patches(
    doc: &mut toml::Table,
    patches: &BTreeMap<String, toml::Value>,
    scene: &str,
) -> Result<(), StudyError> {
    for (key, value) in patches {
        let err = |message: String| StudyError::Patch {
            scene: scene.to_string(),
            key: key.clone(),
            message,
        };
        let parts: Vec<&str> = key.split('.').collect();
        let (last, path) = parts.split_last().ok_or_else(|| err("empty key".into()))?;
        if path.is_empty() {
            doc.insert(last.to_string(), value.clone());
            continue;
        }
        let mut node: &mut toml::Value = doc
            .get_mut(parts[0])
            .ok_or_else(|| err(format!("the scene has no key {:?}", parts[0])))?;
        for (depth, part) in path.iter().enumerate().skip(1) {
            node = match node {
                toml::Value::Table(t) => t
                    .get_mut(*part)
                    .ok_or_else(|| err(format!("no key {part:?} at depth {depth}")))?,
                toml::Value::Array(a) => {
                    let i: usize = part
                        .parse()
                        .map_err(|_| err(format!("{part:?} is not an array index")))?;
                    let len = a.len();
                    a.get_mut(i)
                        .ok_or_else(|| err(format!("index {i} out of range (length {len})")))?
                }
                _ => {
                    return Err(err(format!(
                        "{part:?} is inside a value that is not a table"
                    )));
                }
            };
        }
        match node {
            toml::Value::Table(t) => {
                t.insert(last.to_string(), value.clone());
            }
            toml::Value::Array(a) => {
                let i: usize = last
                    .parse()
                    .map_err(|_| err(format!("{last:?} is not an array index")))?;
                let len = a.len();
                *a.get_mut(i)
                    .ok_or_else(|| err(format!("index {i} out of range (length {len})")))? =
                    value.clone();
            }
            _ => return Err(err("the parent of the last key is not a table".into())),
        }
    }
    Ok(())
}

/// The marker a finished run leaves in its folder; a resumed study skips the run when it
/// records what the plan asks ([`run_state`]).
pub const DONE_MARKER: &str = "run-complete.json";

/// True when the run's folder holds a completion marker (whatever it records: see
/// [`run_state`] for whether it is current).
pub fn is_done(run_dir: &Path) -> bool {
    run_dir.join(DONE_MARKER).is_file()
}

impl Plan {
    /// The run's coordinates for tables: `("scene", stem)` then `(axis name, value)` per axis.
    pub fn labels(&self, run: &Run) -> Vec<(String, String)> {
        let stem = run
            .scene
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let mut out = vec![("scene".to_string(), stem)];
        for a in &self.spec.axes {
            let v = run.patches.get(&a.key).map(value_label).unwrap_or_default();
            out.push((a.name.clone().unwrap_or_else(|| a.key.clone()), v));
        }
        out
    }

    /// The run's scene file as a path usable from the current directory.
    pub fn scene_path(&self, run: &Run) -> PathBuf {
        self.base_dir.join(&run.scene)
    }
}

const MAX_CHAIN: usize = 8;

fn read_table(path: &Path) -> Result<toml::Table, StudyError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| StudyError::Io {
        path: name.clone(),
        error: source,
    })?;
    toml::from_str(&text).map_err(|e| StudyError::Parse {
        path: name,
        line: e
            .span()
            .map(|s| text[..s.start].matches('\n').count() + 1)
            .unwrap_or(1),
        message: e.message().to_string(),
    })
}

fn merge_into(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_into(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// The digest of a resolved scene ([`resolve_scene`]) that a run's marker records: the SHA-256 of
/// its TOML text with each record path cut to its folder and file name (the rest says where the
/// files lie, not what the run analysed, so the digest is the same on every checkout). It names
/// the run (its seed included); `Scene::digest`, which truths and tracks record, names the test
/// (the scene's content and its records' bytes, the seed apart).
pub fn scene_digest(doc: &toml::Table) -> String {
    let mut doc = doc.clone();
    if let Some(toml::Value::Table(gm)) = doc.get_mut("ground_motion") {
        for (_, component) in gm.iter_mut() {
            let Some(toml::Value::Table(record)) = component.get_mut("record") else {
                continue;
            };
            if let Some(toml::Value::String(p)) = record.get_mut("path") {
                let path = PathBuf::from(&*p);
                let tail: Vec<String> = path
                    .iter()
                    .rev()
                    .take(2)
                    .map(|c| c.to_string_lossy().to_string())
                    .collect();
                *p = tail.into_iter().rev().collect::<Vec<_>>().join("/");
            }
        }
    }
    let text = toml::to_string(&doc).unwrap_or_default();
    hex(&Sha256::digest(text.as_bytes()))
}

/// The scene a run analyses, as one self-contained TOML document: the scene file and the chain
/// of files it `extends` merged with the scene loader's rules (tables key by key, any other
/// value replaced whole), record paths made absolute (each relative to the file that gave its
/// `ground_motion.<axis>` table, as the loader resolves them), then the run's patches applied
/// and its seed set. Patches therefore reach keys that only a base file gives (the layout's
/// `targets`).
pub fn resolve_scene(
    scene: &Path,
    patches: &BTreeMap<String, toml::Value>,
    seed: u64,
) -> Result<toml::Table, StudyError> {
    let mut chain: Vec<(PathBuf, toml::Table)> = Vec::new();
    let mut current = scene.to_path_buf();
    loop {
        let mut table = read_table(&current)?;
        let next = table.remove("extends");
        let dir = current.parent().map(Path::to_path_buf).unwrap_or_default();
        chain.push((dir.clone(), table));
        match next {
            None => break,
            Some(toml::Value::String(rel)) if chain.len() < MAX_CHAIN => current = dir.join(rel),
            Some(_) => {
                return Err(StudyError::Parse {
                    path: current.display().to_string(),
                    line: 1,
                    message: format!(
                        "`extends` must be a path string, in a chain of at most {MAX_CHAIN} files"
                    ),
                });
            }
        }
    }
    let mut merged = toml::Table::new();
    let mut record_dirs: BTreeMap<String, PathBuf> = BTreeMap::new();
    for (dir, table) in chain.into_iter().rev() {
        if let Some(toml::Value::Table(gm)) = table.get("ground_motion") {
            for axis in ["x", "y", "z"] {
                if gm.get(axis).is_some_and(toml::Value::is_table) {
                    record_dirs.insert(axis.to_string(), dir.clone());
                }
            }
        }
        merge_into(&mut merged, table);
    }
    if let Some(toml::Value::Table(gm)) = merged.get_mut("ground_motion") {
        for (axis, dir) in &record_dirs {
            let Some(toml::Value::Table(component)) = gm.get_mut(axis) else {
                continue;
            };
            let Some(toml::Value::Table(record)) = component.get_mut("record") else {
                continue;
            };
            if let Some(toml::Value::String(p)) = record.get_mut("path") {
                let full = dir.join(&*p);
                let full = std::fs::canonicalize(&full).unwrap_or(full);
                *p = full.display().to_string();
            }
        }
    }
    apply_patches(&mut merged, patches, &scene.display().to_string())?;
    merged.insert(
        "seed".into(),
        toml::Value::Integer(i64::try_from(seed).map_err(|_| StudyError::Patch {
            scene: scene.display().to_string(),
            key: "seed".into(),
            message: format!("seed {seed} does not fit a TOML integer"),
        })?),
    );
    Ok(merged)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> StudySpec {
        toml::from_str(
            r#"
name = "sizes"
scenes = ["a/mid07.toml", "a/mid08.toml"]
seeds = 3
first_seed = 10
[[axis]]
key = "render.jpeg_quality"
values = [95, 60]
[[axis]]
key = "targets.3.type"
name = "type"
values = ["3", "3_M", "3_S"]
"#,
        )
        .unwrap()
    }

    #[test]
    fn expansion_is_the_product_in_a_fixed_order() {
        let plan = Plan::expand(spec(), PathBuf::from("."));
        assert_eq!(plan.runs.len(), 2 * 2 * 3 * 3);
        let readable = |i: usize| plan.runs[i].id.rsplit_once("__").unwrap().0.to_string();
        assert_eq!(readable(0), "mid07__render.jpeg_quality=95__type=3__seed10");
        // Last axis fastest, seeds innermost.
        assert_eq!(
            readable(3),
            "mid07__render.jpeg_quality=95__type=3_M__seed10"
        );
        assert_eq!(
            readable(35),
            "mid08__render.jpeg_quality=60__type=3_S__seed12"
        );
        let r = &plan.runs[35];
        assert_eq!(
            r.id.rsplit_once("__").unwrap().1,
            run_digest(&r.scene, &r.patches, r.seed)
        );
        let ids: std::collections::BTreeSet<_> = plan.runs.iter().map(|r| &r.id).collect();
        assert_eq!(ids.len(), plan.runs.len(), "ids are unique");
    }

    #[test]
    fn values_label_tables_and_arrays_by_their_parts() {
        let v = |s: &str| -> toml::Value {
            toml::from_str::<toml::Table>(&format!("v = {s}")).unwrap()["v"].clone()
        };
        assert_eq!(value_label(&v("\"3_S\"")), "3_S");
        assert_eq!(value_label(&v("57.5")), "57.5");
        assert_eq!(
            value_label(&v("{ exposure_scale = 0.25, gain = 4.0 }")),
            "exposure_scale-0.25_gain-4.0"
        );
        assert_eq!(
            value_label(&v("{ x = 0.59, y = 0.63, z = 1.16 }")),
            "x-0.59_y-0.63_z-1.16"
        );
        assert_eq!(value_label(&v("[0.0, 0.0, 55.0]")), "0.0_0.0_55.0");
        assert_eq!(value_label(&v("\"a b/c\"")), "a_b_c");
    }

    #[test]
    fn shards_partition_the_runs() {
        let plan = Plan::expand(spec(), PathBuf::from("."));
        let mut seen = vec![0; plan.runs.len()];
        for i in 0..5 {
            for r in plan.shard(Shard { index: i, count: 5 }) {
                seen[r.index] += 1;
            }
        }
        assert!(seen.iter().all(|&n| n == 1));
        assert_eq!(Shard::parse("2/8").unwrap(), Shard { index: 2, count: 8 });
        assert!(Shard::parse("8/8").is_err());
        assert!(Shard::parse("1").is_err());
        assert!(Shard::parse("a/2").is_err());
    }

    #[test]
    fn patches_reach_tables_and_arrays_and_name_bad_keys() {
        let mut doc: toml::Table = toml::from_str(
            r#"
seed = 0
[render]
jpeg_quality = 90
[[targets]]
id = "T0"
type = "1"
[[targets]]
id = "T1"
type = "2"
"#,
        )
        .unwrap();
        let mut p = BTreeMap::new();
        p.insert("render.jpeg_quality".to_string(), toml::Value::Integer(60));
        p.insert(
            "targets.1.type".to_string(),
            toml::Value::String("3_S".into()),
        );
        p.insert("render.bayer".to_string(), toml::Value::Boolean(true));
        p.insert("seed".to_string(), toml::Value::Integer(4));
        apply_patches(&mut doc, &p, "s.toml").unwrap();
        assert_eq!(doc["render"]["jpeg_quality"].as_integer(), Some(60));
        assert_eq!(doc["render"]["bayer"].as_bool(), Some(true));
        assert_eq!(doc["targets"][1]["type"].as_str(), Some("3_S"));
        assert_eq!(doc["targets"][0]["type"].as_str(), Some("1"));
        assert_eq!(doc["seed"].as_integer(), Some(4));
        for bad in [
            "camera.fx",
            "targets.7.type",
            "render.jpeg_quality.x",
            "targets.x.type",
        ] {
            let mut p = BTreeMap::new();
            p.insert(bad.to_string(), toml::Value::Integer(1));
            let e = apply_patches(&mut doc, &p, "s.toml")
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("s.toml: patch") && e.contains(bad), "{e}");
        }
    }

    #[test]
    fn study_file_errors_name_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("s.toml");
        std::fs::write(&f, "name = \"x\"\nscenes = [\"a.toml\"]\nseedz = 3\n").unwrap();
        let e = Plan::read(&f).unwrap_err().to_string();
        assert!(e.contains("s.toml:3:"), "{e}");
        let run_dir = dir.path().join("run");
        std::fs::create_dir_all(&run_dir).unwrap();
        assert!(!is_done(&run_dir));
        std::fs::write(run_dir.join(DONE_MARKER), "{}").unwrap();
        assert!(is_done(&run_dir));
    }
}
