//! Where the tests' data lives: the copies committed in the repository, and the project's shared
//! folder, which the tests read only when `SHAKETRACK_SHARED` names it.
//!
//! The shared folder holds what may not be copied into the repository (the ground-motion records
//! marked "no" in its `ground_motions/README.md`, its `format_samples/`, the OpenSees references
//! driven by those records). A test that needs it calls [`shared`] first: without the variable it
//! prints one line, `skipped: TEST: needs SHAKETRACK_SHARED=<path to the shared folder> (WHAT)`,
//! and returns; with it, it runs on that folder. CI sets it (`.ci/run`).
#![allow(dead_code)]

use std::io::Write;
use std::path::{Component, Path, PathBuf};

use shaketrack::scene::{Scene, load_spec};

/// The opt-in: the path of the project's shared folder.
pub const VAR: &str = "SHAKETRACK_SHARED";

/// The repository's root.
pub const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The folders holding committed copies of the copyable records, one folder per record.
pub const RECORD_DIRS: [&str; 2] = [
    concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/records"),
    concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/ground_motions"),
];

/// The shared folder named by `SHAKETRACK_SHARED`, or `None` after printing one line that names
/// the calling test and `what` it skips. A variable that names no folder is a mistake the tests
/// must not hide: that panics.
pub fn shared(what: &str) -> Option<PathBuf> {
    match std::env::var_os(VAR) {
        Some(dir) if !dir.is_empty() => {
            let dir = PathBuf::from(dir);
            assert!(
                dir.is_dir(),
                "{VAR}={} is not a folder (it must name the project's shared folder)",
                dir.display()
            );
            Some(dir)
        }
        _ => {
            let thread = std::thread::current();
            let test = thread.name().unwrap_or("test");
            // Straight to the process's stderr: the test harness captures `eprintln!`, and a skip
            // must show in the summary of a plain `cargo test`.
            let _ = writeln!(
                std::io::stderr(),
                "skipped: {test}: needs {VAR}=<path to the shared folder> ({what})"
            );
            None
        }
    }
}

/// A committed record, `FOLDER/FILE` as in the shared `ground_motions/records/` (for example
/// `07_imperialvalley1940_elcentro9/RSN6_IMPVALL.I_I-ELC180-hor1.AT2`).
pub fn committed_record(rel: &str) -> PathBuf {
    RECORD_DIRS
        .iter()
        .map(|d| Path::new(d).join(rel))
        .find(|p| p.is_file())
        .unwrap_or_else(|| panic!("{rel} is in none of {RECORD_DIRS:?}"))
}

/// Every committed record file, sorted.
pub fn committed_record_files() -> Vec<PathBuf> {
    let mut files = Vec::new();
    for dir in RECORD_DIRS {
        for entry in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{dir}: {e}")) {
            let folder = entry.unwrap().path();
            if folder.is_dir() {
                files.extend(files_in(&folder));
            }
        }
    }
    files.sort();
    files
}

/// The files (not folders) directly in `dir`, sorted.
pub fn files_in(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    v.sort();
    v
}

/// `path` with `.` and `..` components folded away, without touching the file system.
fn lexical(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if out.file_name().is_some() => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out
}

/// The records the scene file at `path` names in the shared folder beside the repository (the CD
/// Phase II scenes whose records may not be copied name them as `../../../shared/...`), relative
/// to that folder.
pub fn shared_records_of(path: &Path) -> Vec<PathBuf> {
    let (spec, _) = load_spec(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let beside = lexical(&Path::new(ROOT).join("../shared"));
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut out = Vec::new();
    if let Some(gm) = &spec.ground_motion {
        let gm = gm.get_ref();
        for c in [&gm.x, &gm.y, &gm.z].into_iter().flatten() {
            if let Some(r) = &c.get_ref().record
                && let Ok(rest) = lexical(&dir.join(&r.path)).strip_prefix(&beside)
                && !out.iter().any(|p: &PathBuf| p == rest)
            {
                out.push(rest.to_path_buf());
            }
        }
    }
    out
}

/// Loads the scene file at `path`, reading the records it names in the shared folder beside the
/// repository from `shared` instead (the folder `SHAKETRACK_SHARED` names, which need not be
/// beside the repository). Any error panics with the scene's message.
pub fn load_scene(path: &Path, shared: Option<&Path>) -> Scene {
    let (mut spec, sources) = load_spec(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    if let (Some(shared), Some(gm)) = (shared, spec.ground_motion.as_mut()) {
        let beside = lexical(&Path::new(ROOT).join("../shared"));
        let dir = path.parent().unwrap_or(Path::new("."));
        let gm = gm.get_mut();
        for c in [&mut gm.x, &mut gm.y, &mut gm.z].into_iter().flatten() {
            if let Some(r) = c.get_mut().record.as_mut()
                && let Ok(rest) = lexical(&dir.join(&r.path)).strip_prefix(&beside)
            {
                r.path = shared.join(rest).display().to_string();
            }
        }
    }
    Scene::build(spec, &sources, path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Loads every scene file in `paths`, in order. Those that read records from the shared folder
/// are loaded only with the opt-in; without it they are left out, after one line naming them.
pub fn load_scenes(paths: &[PathBuf]) -> Vec<(PathBuf, Scene)> {
    let needs: Vec<(&PathBuf, Vec<PathBuf>)> = paths
        .iter()
        .map(|p| (p, shared_records_of(p)))
        .filter(|(_, r)| !r.is_empty())
        .collect();
    let shared = if needs.is_empty() {
        None
    } else {
        let mut files: Vec<String> = needs.iter().map(|(p, _)| short(p)).collect();
        files.dedup();
        let mut records: Vec<String> = needs
            .iter()
            .flat_map(|(_, r)| r.iter().map(|p| p.display().to_string()))
            .collect();
        records.sort();
        records.dedup();
        shared(&format!(
            "the scenes {}, which read {} from the shared folder; the other {} scenes run",
            files.join(", "),
            records.join(", "),
            paths.len() - needs.len()
        ))
    };
    paths
        .iter()
        .filter(|p| shared.is_some() || !needs.iter().any(|(q, _)| q == p))
        .map(|p| (p.clone(), load_scene(p, shared.as_deref())))
        .collect()
}

/// `path` relative to the repository's root, for messages.
pub fn short(path: &Path) -> String {
    path.strip_prefix(ROOT)
        .unwrap_or(path)
        .display()
        .to_string()
}
