//! Records the git commit the crate is built from as `SHAKETRACK_COMMIT` (12 hex digits, with
//! `-dirty` when tracked files under `src/` or the manifests differ from it; `unknown` outside
//! a git checkout or without git), so that every output's `version` names the code that wrote
//! it ([`shaketrack::VERSION`]).

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let commit = git(&["rev-parse", "--short=12", "HEAD"]).filter(|c| !c.is_empty());
    let value = match commit {
        Some(c) => {
            let dirty = git(&[
                "status",
                "--porcelain",
                "--untracked-files=no",
                "--",
                "src",
                "build.rs",
                "Cargo.toml",
                "Cargo.lock",
            ])
            .is_some_and(|s| !s.is_empty());
            if dirty { format!("{c}-dirty") } else { c }
        }
        None => "unknown".to_string(),
    };
    println!("cargo:rustc-env=SHAKETRACK_COMMIT={value}");
    // A new commit moves HEAD or the branch it names; an edit changes src/ (scanned whole).
    // Only paths that exist: cargo reruns a build script for a missing one on every build.
    let mut watch: Vec<String> = ["src", "build.rs", "Cargo.toml", "Cargo.lock"]
        .map(String::from)
        .to_vec();
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        for f in ["HEAD", "refs/heads", "packed-refs"] {
            watch.push(format!("{dir}/{f}"));
        }
    }
    for p in watch {
        if std::path::Path::new(&p).exists() {
            println!("cargo:rerun-if-changed={p}");
        }
    }
}
