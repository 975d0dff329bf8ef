//! The digest of a resolved scene ([`Scene::digest`]): what a truth and a track record so that
//! `validate` can tell whether they come from the same test.
//!
//! It is taken over the scene's content, not its bytes: the merged tree of the scene file and
//! the files it `extends` (a key overridden in the scene counts once, as its final value), in a
//! canonical text (keys sorted, numbers as the values they denote, so `1.0`, `1.00` and `1e0`
//! are the same scene; comments and layout do not count), followed by the bytes of every
//! ground-motion record file it reads. The top-level `seed` is left out: a scene run with
//! another seed (`--seed`, a study's seeds) is the same scene, and the seed is recorded beside
//! the digest. The hash is SHA-256 (the `sha2` crate, which the study's run markers use too).

use std::fmt::Write as _;

use sha2::{Digest, Sha256};
use toml::de::{DeTable, DeValue};

use super::{MotionSource, Scene, SceneError, Sources, merged_tree};

fn canonical_value(v: &DeValue<'_>, out: &mut String) {
    match v {
        DeValue::String(s) => {
            let _ = write!(out, "{:?}", s.as_ref());
        }
        DeValue::Integer(i) => {
            let digits = i.as_str().replace('_', "");
            match i128::from_str_radix(&digits, i.radix()) {
                Ok(n) => {
                    let _ = write!(out, "{n}");
                }
                Err(_) => out.push_str(&digits),
            }
        }
        DeValue::Float(f) => {
            let text = f.as_str().replace('_', "");
            match text.parse::<f64>() {
                // Integers and floats stay apart (`1` and `1.0` are different TOML types).
                Ok(x) => {
                    let _ = write!(out, "f{x:?}");
                }
                Err(_) => out.push_str(&text),
            }
        }
        DeValue::Boolean(b) => {
            let _ = write!(out, "{b}");
        }
        DeValue::Datetime(d) => {
            let _ = write!(out, "d{d}");
        }
        DeValue::Array(a) => {
            out.push('[');
            for (k, x) in a.iter().enumerate() {
                if k > 0 {
                    out.push(',');
                }
                canonical_value(x.get_ref(), out);
            }
            out.push(']');
        }
        DeValue::Table(t) => canonical_table(t, out, false),
    }
}

fn canonical_table(t: &DeTable<'_>, out: &mut String, top: bool) {
    let mut entries: Vec<(&str, &DeValue<'_>)> = t
        .iter()
        .map(|(k, v)| (k.get_ref().as_ref(), v.get_ref()))
        .filter(|(k, _)| !(top && *k == "seed"))
        .collect();
    entries.sort_by(|a, b| a.0.cmp(b.0));
    out.push('{');
    for (k, (key, v)) in entries.into_iter().enumerate() {
        if k > 0 {
            out.push(',');
        }
        let _ = write!(out, "{key:?}=");
        canonical_value(v, out);
    }
    out.push('}');
}

/// The canonical text of the scene's merged tree (without the top-level `seed`).
fn canonical_text(sources: &Sources) -> Result<String, SceneError> {
    let tree = merged_tree(sources)?;
    let mut out = String::new();
    canonical_table(tree.get_ref(), &mut out, true);
    Ok(out)
}

/// The digest of `scene`, loaded from `sources`: `sha256:` and 64 hex digits.
pub(super) fn scene_digest(sources: &Sources, scene: &Scene) -> Result<String, SceneError> {
    let mut h = Sha256::new();
    h.update(canonical_text(sources)?.as_bytes());
    for c in scene.ground_motion.components.iter().flatten() {
        if let MotionSource::Record { path, .. } = &c.source {
            h.update(b"\0record\0");
            // An unreadable record fails the truth with its own message: here it counts as
            // its path only.
            match std::fs::read(path) {
                Ok(bytes) => h.update(&bytes),
                Err(_) => h.update(path.display().to_string().as_bytes()),
            }
        }
    }
    let hex: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    Ok(format!("sha256:{hex}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn digest_of(dir: &std::path::Path, name: &str, text: &str) -> String {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        Scene::load(&p).unwrap().digest
    }

    #[test]
    fn the_digest_follows_the_content_not_the_text_nor_the_seed() {
        let dir = tempfile::tempdir().unwrap();
        let base = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
        let scene = |extra: &str| format!("extends = {:?}\n{extra}\n", base.display().to_string());
        let a = digest_of(dir.path(), "a.toml", &scene("duration_s = 20.0"));
        let same = digest_of(
            dir.path(),
            "b.toml",
            &scene("# another layout\nseed = 7\nduration_s = 2_0.00"),
        );
        assert_eq!(a, same);
        assert!(a.starts_with("sha256:") && a.len() == 7 + 64, "{a}");
        let other = digest_of(dir.path(), "c.toml", &scene("duration_s = 21.0"));
        assert_ne!(a, other);
        assert_ne!(a, Scene::load(&base).unwrap().digest);
    }
}
