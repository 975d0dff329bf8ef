//! Output folders: written atomically, marked as shaketrack's, and never replacing anything
//! shaketrack did not write.
//!
//! # The marker
//!
//! Every output folder shaketrack creates holds the file [`MARKER`] (`.shaketrack-output.json`),
//! a JSON object:
//!
//! ```json
//! { "tool": "shaketrack", "format": 1, "version": "0.1.0+<commit>", "kind": "run" }
//! ```
//!
//! `format` is the marker's own format version ([`MARKER_FORMAT`]); `kind` says which command
//! or part wrote the folder (`simulate`, `track`, `validate`, `run`, `report`, `figures`,
//! `study`, `study-run`, `scores`, `summary`). While a folder is being written (in its staging
//! folder, see below) the marker also holds a `staging` object naming the writing process (its
//! PID, its start time in clock ticks since boot and the boot id), so that a later run can tell
//! a live staging folder from one a killed process left behind. The marker is the only thing
//! that makes a folder replaceable: a folder without it is never removed, renamed or written
//! into.
//!
//! # Rules for an output path (`--out`)
//!
//! [`check_out`] is the one check every command runs before it starts:
//!
//! - a path that does not exist is created (its parent folders too);
//! - an existing folder that carries the marker is replaced only when the user asked for it
//!   (`--force`); an existing folder without the marker is refused;
//! - an existing path that is not a folder (a file, a FIFO, a device, a socket) is refused, and
//!   so is a symbolic link, wherever it points: shaketrack never replaces a link nor follows one
//!   to replace what it points to;
//! - an output equal to or inside one of the command's inputs, or containing one, is refused
//!   (paths compared canonicalised; for an output that does not exist yet, its nearest existing
//!   ancestor is canonicalised and the rest appended).
//!
//! # Staging, replacement and interruption
//!
//! [`StagedDir`] writes into a hidden sibling `.NAME.partial-PID` that is renamed onto `NAME`
//! only when the job succeeds, so an error never leaves a partial result where a complete one
//! is expected. Replacing an earlier (marked) result renames it to `.NAME.replaced-PID`, moves
//! the new folder in, and then removes the old one. Live staging folders are kept in a
//! process-wide registry: on SIGINT or SIGTERM ([`install_signal_cleanup`]) they are removed
//! and the process exits with 130 or 143. A SIGKILL cannot be caught: the next [`StagedDir`]
//! for the same path removes a `.NAME.partial-*` or `.NAME.replaced-*` sibling whose writer is
//! gone (no process with its PID and start time) when it carries the marker or is empty, and
//! names it in a warning and leaves it otherwise.
//!
//! Error messages never need to name a staging folder: [`user_facing`] rewrites any staging
//! path in a message into the final path it stood for.

use std::path::{Component, Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

/// The marker file's name inside every output folder shaketrack writes.
pub const MARKER: &str = ".shaketrack-output.json";

/// The marker's format version.
pub const MARKER_FORMAT: u32 = 1;

/// The content of [`MARKER`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Marker {
    /// Always `shaketrack`.
    pub tool: String,
    /// [`MARKER_FORMAT`].
    pub format: u32,
    /// The version that wrote the folder.
    pub version: String,
    /// What wrote it (`run`, `track`, ...).
    pub kind: String,
    /// Present only while the folder is being written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub staging: Option<Writer>,
}

/// The process writing a staging folder.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Writer {
    /// Its PID.
    pub pid: u32,
    /// Its start time, clock ticks after boot (`/proc/PID/stat` field 22), where known.
    pub start_ticks: Option<u64>,
    /// The boot it started in (`/proc/sys/kernel/random/boot_id`), where known.
    pub boot_id: Option<String>,
}

impl Marker {
    fn new(kind: &str, staging: Option<Writer>) -> Marker {
        Marker {
            tool: "shaketrack".into(),
            format: MARKER_FORMAT,
            version: crate::VERSION.into(),
            kind: kind.into(),
            staging,
        }
    }

    /// Reads the marker of `dir`: `None` when `dir` has none (or one that is not shaketrack's).
    pub fn read(dir: &Path) -> Option<Marker> {
        let p = dir.join(MARKER);
        // The marker itself must be a plain file, not a link to one elsewhere.
        if !std::fs::symlink_metadata(&p).ok()?.is_file() {
            return None;
        }
        let m: Marker = serde_json::from_str(&std::fs::read_to_string(&p).ok()?).ok()?;
        (m.tool == "shaketrack").then_some(m)
    }

    fn write(&self, dir: &Path) -> std::io::Result<()> {
        std::fs::write(
            dir.join(MARKER),
            serde_json::to_string_pretty(self).expect("serialisable") + "\n",
        )
    }
}

/// Writes the final marker of `kind` into `dir` (for output roots that are not staged, such as
/// a study's folder, which runs fill in over time).
pub fn mark(dir: &Path, kind: &str) -> std::io::Result<()> {
    Marker::new(kind, None).write(dir)
}

/// Why an output path is refused.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// An existing path that is not a folder shaketrack wrote.
    #[error(
        "{path}: exists and is not a folder shaketrack wrote (it has no {MARKER}); it is left \
         untouched: choose another output folder"
    )]
    NotOurs {
        /// The output path.
        path: String,
    },
    /// An existing path that is not a folder at all.
    #[error("{path}: exists and is {what}, not a folder; it is left untouched")]
    NotAFolder {
        /// The output path.
        path: String,
        /// What it is (`a file`, `a symbolic link`, ...).
        what: &'static str,
    },
    /// An earlier shaketrack output, which only `--force` replaces.
    #[error(
        "{path}: holds an earlier shaketrack output ({kind}, written by {version}); give --force \
         to replace it"
    )]
    Exists {
        /// The output path.
        path: String,
        /// Its marker's kind.
        kind: String,
        /// Its marker's version.
        version: String,
    },
    /// The output and an input overlap.
    #[error("the output {out} {how} the input {input}: refusing to write there")]
    Overlap {
        /// The output path.
        out: String,
        /// The input path.
        input: String,
        /// `is`, `is inside` or `contains`.
        how: &'static str,
    },
    /// A path could not be examined.
    #[error("{path}: {error}")]
    Io {
        /// The path.
        path: String,
        /// The cause.
        error: std::io::Error,
    },
}

/// What an existing path is, in words, when it is not a plain folder.
fn not_a_folder(meta: &std::fs::Metadata) -> Option<&'static str> {
    let t = meta.file_type();
    if t.is_symlink() {
        return Some("a symbolic link");
    }
    if t.is_dir() {
        return None;
    }
    if t.is_file() {
        return Some("a file");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return Some("a FIFO");
        }
        if t.is_char_device() || t.is_block_device() {
            return Some("a device");
        }
        if t.is_socket() {
            return Some("a socket");
        }
    }
    Some("not a folder")
}

/// The marker of an existing output path `path`, `Ok(None)` when nothing is there, or why it
/// may not be replaced at all (not a plain folder, or no marker).
fn replaceable(path: &Path) -> Result<Option<Marker>, OutputError> {
    let shown = path.display().to_string();
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(error) => return Err(OutputError::Io { path: shown, error }),
    };
    if let Some(what) = not_a_folder(&meta) {
        return Err(OutputError::NotAFolder { path: shown, what });
    }
    match Marker::read(path) {
        Some(m) => Ok(Some(m)),
        None => Err(OutputError::NotOurs { path: shown }),
    }
}

/// `path` made absolute with symbolic links resolved: its nearest existing ancestor is
/// canonicalised and the components below it appended (`.` dropped, `..` going up).
pub fn resolve(path: &Path) -> std::io::Result<PathBuf> {
    let abs = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()?.join(path)
    };
    let mut rest: Vec<Component> = Vec::new();
    let mut base = abs.as_path();
    let canon = loop {
        match std::fs::canonicalize(base) {
            Ok(c) => break c,
            Err(_) => {
                let Some(parent) = base.parent() else {
                    break base.to_path_buf();
                };
                if let Some(c) = base.components().next_back() {
                    rest.push(c);
                }
                base = parent;
            }
        }
    };
    let mut out = canon;
    for c in rest.into_iter().rev() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other.as_os_str()),
        }
    }
    Ok(out)
}

/// The check every command runs on its output path before it starts (see the module doc):
/// `out` must not exist, or be a folder shaketrack wrote and `force` given; it must not equal,
/// lie inside or contain any of `inputs`.
pub fn check_out(out: &Path, inputs: &[&Path], force: bool) -> Result<(), OutputError> {
    let shown = out.display().to_string();
    let io = |path: &Path| {
        let path = path.display().to_string();
        move |error| OutputError::Io { path, error }
    };
    let o = resolve(out).map_err(io(out))?;
    for input in inputs {
        let i = resolve(input).map_err(io(input))?;
        let how = if o == i {
            "is"
        } else if o.starts_with(&i) {
            "is inside"
        } else if i.starts_with(&o) {
            "contains"
        } else {
            continue;
        };
        return Err(OutputError::Overlap {
            out: shown,
            input: input.display().to_string(),
            how,
        });
    }
    if let Some(m) = replaceable(out)?
        && !force
    {
        return Err(OutputError::Exists {
            path: shown,
            kind: m.kind,
            version: m.version,
        });
    }
    Ok(())
}

/// The live staging folders (staging path, final path) and whether the process is ending.
struct Registry {
    live: Vec<(PathBuf, PathBuf)>,
    /// Every staging folder of the process with its final path, for [`user_facing`].
    names: Vec<(String, String)>,
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry {
    live: Vec::new(),
    names: Vec::new(),
});
static ENDING: AtomicBool = AtomicBool::new(false);

fn registry() -> std::sync::MutexGuard<'static, Registry> {
    REGISTRY.lock().unwrap_or_else(|p| p.into_inner())
}

/// `message` with every staging folder of this process replaced by the final path it stood
/// for: what errors show the user (a staging folder is gone once the error is reported).
pub fn user_facing(message: &str) -> String {
    let mut names = registry().names.clone();
    // Nested staging folders first: their paths start with their parents'.
    names.sort_by_key(|(s, _)| std::cmp::Reverse(s.len()));
    let mut m = message.to_string();
    for (staging, target) in &names {
        if m.contains(staging.as_str()) {
            m = m.replace(staging.as_str(), target);
        }
    }
    m
}

/// The writing process as recorded in a staging marker.
fn this_writer() -> Writer {
    let pid = std::process::id();
    Writer {
        pid,
        start_ticks: start_ticks(pid),
        boot_id: boot_id(),
    }
}

/// A process's start time in clock ticks after boot (Linux: `/proc/PID/stat` field 22).
fn start_ticks(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may hold spaces: count after it.
    let after = &stat[stat.rfind(')')? + 1..];
    after.split_whitespace().nth(19)?.parse().ok()
}

fn boot_id() -> Option<String> {
    std::fs::read_to_string("/proc/sys/kernel/random/boot_id")
        .ok()
        .map(|s| s.trim().to_string())
}

/// Whether the process that wrote a staging folder may still be running. Without `/proc` it
/// cannot be told, and the answer is yes (the folder is left).
fn writer_alive(pid: u32, recorded: Option<&Writer>) -> bool {
    if !Path::new("/proc/self/stat").exists() {
        return true;
    }
    let Some(now) = start_ticks(pid) else {
        return false;
    };
    match recorded {
        // The same PID in another boot, or started at another time, is another process.
        Some(w) => {
            w.pid == pid
                && w.start_ticks.is_none_or(|t| t == now)
                && w.boot_id
                    .as_ref()
                    .is_none_or(|b| boot_id().as_ref() == Some(b))
        }
        None => true,
    }
}

/// The PID at the end of a leftover's name (`.NAME.partial-PID`, `.NAME.replaced-PID`).
fn leftover_pid(entry: &str, name: &str) -> Option<u32> {
    let stem = name.trim_start_matches('.');
    let rest = entry.trim_start_matches('.').strip_prefix(stem)?;
    let tail = rest
        .strip_prefix(".partial-")
        .or_else(|| rest.strip_prefix(".replaced-"))?;
    // A nested staging folder (`..NAME.partial-P.partial-Q`) belongs to the outer writer P.
    let pid = tail.split('.').next()?;
    pid.parse().ok()
}

/// Removes the leftovers of killed writers beside `target` (see the module doc); warns about
/// those it may not remove.
fn clean_leftovers(parent: &Path, name: &str) {
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    let live: Vec<PathBuf> = registry().live.iter().map(|(s, _)| s.clone()).collect();
    for e in entries.flatten() {
        let entry = e.file_name().to_string_lossy().to_string();
        let Some(pid) = leftover_pid(&entry, name) else {
            continue;
        };
        let path = e.path();
        if live.iter().any(|l| l == &path) {
            continue;
        }
        let is_dir = std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_dir());
        if !is_dir {
            continue;
        }
        let marker = Marker::read(&path);
        if writer_alive(pid, marker.as_ref().and_then(|m| m.staging.as_ref())) {
            continue;
        }
        let empty = std::fs::read_dir(&path).is_ok_and(|mut d| d.next().is_none());
        if marker.is_some() || empty {
            if let Err(err) = std::fs::remove_dir_all(&path) {
                eprintln!(
                    "warning: cannot remove {}, left by an interrupted shaketrack: {err}",
                    path.display()
                );
            }
        } else {
            eprintln!(
                "warning: {} looks like an interrupted output folder but has no {MARKER}: left \
                 as it is (remove it if it is not yours)",
                path.display()
            );
        }
    }
}

/// A folder being written. Dropped without [`StagedDir::commit`], it is removed.
#[derive(Debug)]
pub struct StagedDir {
    target: PathBuf,
    staging: PathBuf,
    kind: String,
    committed: bool,
}

fn refused(e: OutputError) -> std::io::Error {
    let kind = match &e {
        OutputError::Io { error, .. } => error.kind(),
        _ => std::io::ErrorKind::AlreadyExists,
    };
    std::io::Error::new(kind, e.to_string())
}

impl StagedDir {
    /// [`StagedDir::new_kind`] of kind `output`.
    pub fn new(target: &Path) -> std::io::Result<StagedDir> {
        StagedDir::new_kind(target, "output")
    }

    /// Starts writing `target`: creates a marked staging folder beside it. `target` itself is
    /// not touched until [`StagedDir::commit`]; an existing `target` that commit could not
    /// replace (not a plain folder with the marker) is refused here already. Whether a marked
    /// one may be replaced is the caller's decision ([`check_out`]).
    pub fn new_kind(target: &Path, kind: &str) -> std::io::Result<StagedDir> {
        // A target without a final name (`.`, `..`, `/`): its canonical path has one.
        let target = match target.file_name() {
            Some(_) => target.to_path_buf(),
            None => std::fs::canonicalize(target)?,
        };
        replaceable(&target).map_err(refused)?;
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent)?;
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_else(|| "out".into());
        clean_leftovers(&parent, &name);
        let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
        let mut reg = registry();
        if ENDING.load(Ordering::SeqCst) {
            return Err(std::io::Error::other("the process is being interrupted"));
        }
        if reg.live.iter().any(|(s, _)| s == &staging) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                format!("{} is already being written", target.display()),
            ));
        }
        // A folder of this name not registered here is another (dead) process's with our PID.
        match Marker::read(&staging) {
            Some(_) => std::fs::remove_dir_all(&staging)?,
            None if staging.exists() => {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::AlreadyExists,
                    format!(
                        "{}: exists and has no {MARKER}; it is left untouched",
                        staging.display()
                    ),
                ));
            }
            None => {}
        }
        reg.live.push((staging.clone(), target.clone()));
        reg.names
            .push((staging.display().to_string(), target.display().to_string()));
        let made = std::fs::create_dir(&staging)
            .and_then(|()| Marker::new(kind, Some(this_writer())).write(&staging));
        if let Err(e) = made {
            reg.live.retain(|(s, _)| s != &staging);
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e);
        }
        Ok(StagedDir {
            target,
            staging,
            kind: kind.to_string(),
            committed: false,
        })
    }

    /// The folder to write into.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The final path.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Moves the finished folder into place, replacing an earlier result at `target` only if
    /// it is a folder with the marker (anything else is left as it is, and this is an error).
    pub fn commit(mut self) -> std::io::Result<PathBuf> {
        // The final marker: the same, without the writer.
        Marker::new(&self.kind, None).write(&self.staging)?;
        let mut reg = registry();
        if ENDING.load(Ordering::SeqCst) {
            return Err(std::io::Error::other("the process is being interrupted"));
        }
        if replaceable(&self.target).map_err(refused)?.is_some() {
            let name = self
                .target
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default();
            let old = self
                .staging
                .with_file_name(format!(".{name}.replaced-{}", std::process::id()));
            if Marker::read(&old).is_some() {
                std::fs::remove_dir_all(&old)?;
            }
            std::fs::rename(&self.target, &old)?;
            if let Err(e) = std::fs::rename(&self.staging, &self.target) {
                let _ = std::fs::rename(&old, &self.target);
                return Err(e);
            }
            if let Err(e) = std::fs::remove_dir_all(&old) {
                eprintln!(
                    "warning: cannot remove the replaced output {}: {e}",
                    old.display()
                );
            }
        } else {
            std::fs::rename(&self.staging, &self.target)?;
        }
        reg.live.retain(|(s, _)| s != &self.staging);
        self.committed = true;
        Ok(self.target.clone())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let mut reg = registry();
            let _ = std::fs::remove_dir_all(&self.staging);
            reg.live.retain(|(s, _)| s != &self.staging);
        }
    }
}

/// Removes every live staging folder and stops new ones (the process is ending).
fn remove_live() -> Vec<PathBuf> {
    let mut reg = registry();
    ENDING.store(true, Ordering::SeqCst);
    let mut removed = Vec::new();
    for (staging, target) in reg.live.drain(..) {
        // Worker threads may still be adding files: retry a few times.
        for _ in 0..20 {
            match std::fs::remove_dir_all(&staging) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    std::thread::sleep(std::time::Duration::from_millis(5))
                }
                _ => break,
            }
        }
        removed.push(target);
    }
    removed
}

/// On SIGINT or SIGTERM, removes every live staging folder and exits with 128 + the signal
/// (130, 143). Call once, early in `main`.
pub fn install_signal_cleanup() -> std::io::Result<()> {
    #[cfg(unix)]
    {
        use signal_hook::consts::{SIGINT, SIGTERM};
        let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
        std::thread::Builder::new()
            .name("signals".into())
            .spawn(move || {
                if let Some(sig) = signals.forever().next() {
                    let removed = remove_live();
                    let name = if sig == SIGINT { "SIGINT" } else { "SIGTERM" };
                    for t in &removed {
                        eprintln!("{name}: the unfinished {} was removed", t.display());
                    }
                    std::process::exit(128 + sig);
                }
            })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn nothing_appears_until_commit_and_failures_leave_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("result");
        {
            let s = StagedDir::new(&out).unwrap();
            std::fs::write(s.path().join("a.csv"), "x").unwrap();
            assert!(!out.exists());
            // Dropped without commit: an error path.
        }
        assert!(!out.exists());
        assert_eq!(names(dir.path()), Vec::<String>::new(), "no staging left");
        let s = StagedDir::new_kind(&out, "test").unwrap();
        std::fs::write(s.path().join("a.csv"), "1").unwrap();
        s.commit().unwrap();
        assert_eq!(std::fs::read_to_string(out.join("a.csv")).unwrap(), "1");
        let m = Marker::read(&out).unwrap();
        assert_eq!((m.kind.as_str(), m.staging), ("test", None));
        // A second run replaces the first (marked) one whole.
        let s = StagedDir::new(&out).unwrap();
        std::fs::write(s.path().join("b.csv"), "2").unwrap();
        s.commit().unwrap();
        assert!(!out.join("a.csv").exists());
        assert_eq!(std::fs::read_to_string(out.join("b.csv")).unwrap(), "2");
        assert_eq!(names(dir.path()), ["result"]);
    }

    #[test]
    fn unmarked_folders_and_non_folders_are_never_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let user = dir.path().join("mine");
        std::fs::create_dir(&user).unwrap();
        std::fs::write(user.join("data.txt"), "keep").unwrap();
        let e = StagedDir::new(&user).unwrap_err().to_string();
        assert!(e.contains("mine") && e.contains(MARKER), "{e}");
        let file = dir.path().join("file");
        std::fs::write(&file, "keep").unwrap();
        let e = StagedDir::new(&file).unwrap_err().to_string();
        assert!(e.contains("is a file"), "{e}");
        // The marker appearing in between is checked again at commit: a folder the user made
        // meanwhile is not replaced either.
        let later = dir.path().join("later");
        let s = StagedDir::new(&later).unwrap();
        std::fs::create_dir(&later).unwrap();
        std::fs::write(later.join("data.txt"), "keep").unwrap();
        assert!(s.commit().is_err());
        assert_eq!(
            std::fs::read_to_string(later.join("data.txt")).unwrap(),
            "keep"
        );
        assert_eq!(
            std::fs::read_to_string(user.join("data.txt")).unwrap(),
            "keep"
        );
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep");
        assert_eq!(names(dir.path()), ["file", "later", "mine"]);
    }

    #[test]
    fn outputs_overlapping_inputs_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("x/frames");
        std::fs::create_dir_all(&input).unwrap();
        let x = dir.path().join("x");
        for (out, how) in [
            (x.clone(), "contains"),
            (input.clone(), "is"),
            (input.join("new/deeper"), "is inside"),
            (dir.path().join("x/other/../frames/y"), "is inside"),
        ] {
            let e = check_out(&out, &[&input], true).unwrap_err().to_string();
            assert!(e.contains(how), "{}: {e}", out.display());
        }
        check_out(&dir.path().join("x/out"), &[&input], false).unwrap();
        check_out(&dir.path().join("frames2"), &[&input], false).unwrap();
    }

    #[test]
    fn leftover_names_give_their_writers_pid() {
        assert_eq!(leftover_pid(".run.partial-12", "run"), Some(12));
        assert_eq!(leftover_pid(".run.replaced-7", "run"), Some(7));
        assert_eq!(leftover_pid("..run.partial-3.partial-4", "run"), Some(3));
        assert_eq!(leftover_pid(".run2.partial-3", "run"), None);
        assert_eq!(leftover_pid(".run.partial-x", "run"), None);
        assert_eq!(leftover_pid("run", "run"), None);
    }

    #[test]
    fn staging_paths_in_messages_become_the_final_path() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("res");
        let s = StagedDir::new(&out).unwrap();
        let inner = StagedDir::new(&s.path().join("track")).unwrap();
        let msg = format!("{}: bad", inner.path().join("a.csv").display());
        assert_eq!(
            user_facing(&msg),
            format!("{}: bad", out.join("track/a.csv").display())
        );
    }
}
