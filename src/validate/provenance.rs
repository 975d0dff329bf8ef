//! What a truth folder and a track folder belong to (`provenance.json` in each), and the check
//! `validate` makes before it scores one against the other.
//!
//! A truth (`simulate`, `run`) records the test it was simulated from: the digest of the
//! resolved scene ([`crate::scene::Scene::digest`]), the seed, the frame rate, the frames
//! simulated and the target ids. A track (`track`, `run`) records what its survey and its
//! frames say: the survey's frame rate and target ids, the frames analysed, and the scene
//! digest and seed only when the survey carries them (its `[simulation]` table, which the
//! surveys written by `simulate` and `run` have and a user's own survey has not).
//!
//! [`check`] compares the two:
//!
//! - another scene, another seed, another frame rate, or stationary targets the truth does not
//!   have: the track was not made from this truth's test. An error, unless the caller allows the
//!   mismatch (real footage scored against a truth made elsewhere), and then it is stated in the
//!   scores ([`ProvenanceCheck`] in `metrics.json`, and the report);
//! - a frame analysed that the truth does not have, or a moving target the truth does not have:
//!   scoring is meaningless, an error even so;
//! - a folder without `provenance.json` (written by hand, or by a shaketrack before it existed),
//!   or a track whose survey carries no simulation: what cannot be compared is a warning.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::ValidateError;

/// The provenance file's name, in a truth folder and in a track folder.
pub const PROVENANCE_FILE: &str = "provenance.json";

/// `provenance.json`: what a truth or a track belongs to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// `shaketrack`.
    pub tool: String,
    /// Version of the tool that wrote it.
    pub version: String,
    /// `truth` or `track`.
    pub kind: String,
    /// Digest of the resolved scene (`None`: a track whose survey does not say).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene_digest: Option<String>,
    /// The scene's seed (`None`: a track whose survey does not say).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Frame rate, frames per second.
    pub frame_rate_hz: f64,
    /// Frames simulated (truth) or analysed (track), `[first, end)`.
    pub frames: [usize; 2],
    /// Stationary target ids (ground and towers), in file order.
    pub stationary: Vec<String>,
    /// Moving (roof) target ids, in file order.
    pub moving: Vec<String>,
}

impl Provenance {
    /// Writes `provenance.json` into `dir`.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        std::fs::write(
            dir.join(PROVENANCE_FILE),
            serde_json::to_string_pretty(self).expect("serialisable") + "\n",
        )
    }

    /// Reads `dir/provenance.json`; `None` when the folder has none.
    pub fn read(dir: &Path) -> Result<Option<Provenance>, ValidateError> {
        let path = dir.join(PROVENANCE_FILE);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(error) => {
                return Err(ValidateError::Io {
                    path: path.display().to_string(),
                    error,
                });
            }
        };
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| ValidateError::Json {
                path: path.display().to_string(),
                message: e.to_string(),
            })
    }
}

/// What [`check`] found, kept in `metrics.json` (`provenance`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ProvenanceCheck {
    /// Both folders had `provenance.json` and were compared.
    pub checked: bool,
    /// The caller allowed a mismatch (`validate --allow-mismatch`).
    pub allow_mismatch: bool,
    /// Each field that differs, with both values (scored anyway: `allow_mismatch`).
    pub mismatches: Vec<String>,
    /// What could not be compared.
    pub warnings: Vec<String>,
}

fn missing(of: &[String], within: &[String]) -> Vec<String> {
    of.iter()
        .filter(|id| !within.contains(id))
        .cloned()
        .collect()
}

/// Compares a track's provenance with a truth's (see the module documentation); the folders
/// name them in errors and warnings.
pub fn check(
    track: Option<&Provenance>,
    track_dir: &Path,
    truth: Option<&Provenance>,
    truth_dir: &Path,
    allow_mismatch: bool,
) -> Result<ProvenanceCheck, ValidateError> {
    let mut out = ProvenanceCheck {
        allow_mismatch,
        ..ProvenanceCheck::default()
    };
    let absent = |dir: &Path, what: &str| {
        format!(
            "{} has no {PROVENANCE_FILE} (written by hand or by an older shaketrack): cannot \
             check that the {what} belongs to the same test (scene, seed, frame rate, frames, \
             targets)",
            dir.display(),
        )
    };
    let (track, truth) = match (track, truth) {
        (Some(a), Some(b)) => (a, b),
        (a, b) => {
            if a.is_none() {
                out.warnings.push(absent(track_dir, "track"));
            }
            if b.is_none() {
                out.warnings.push(absent(truth_dir, "truth"));
            }
            return Ok(out);
        }
    };
    out.checked = true;
    let mismatch = |fields: Vec<String>, overridable: bool| ValidateError::Mismatch {
        track: track_dir.display().to_string(),
        truth: truth_dir.display().to_string(),
        fields: fields.join("; "),
        hint: if overridable {
            "pass --allow-mismatch to score them anyway (real footage against a truth made \
             elsewhere)"
                .into()
        } else {
            "scoring them together is meaningless, even with --allow-mismatch".into()
        },
    };

    // What makes scoring meaningless.
    let mut hard = Vec::new();
    let [a, b] = track.frames;
    let [ta, tb] = truth.frames;
    if a < ta || b > tb {
        hard.push(format!(
            "frames: the track has frames {a}..{b}, the truth only {ta}..{tb}"
        ));
    }
    let unknown = missing(&track.moving, &truth.moving);
    if !unknown.is_empty() {
        hard.push(format!(
            "moving targets: the truth has no {} (it has {})",
            unknown.join(" "),
            truth.moving.join(" ")
        ));
    }
    if !hard.is_empty() {
        return Err(mismatch(hard, false));
    }

    // What says the track was made from another test.
    let mut soft = Vec::new();
    match (&track.scene_digest, &truth.scene_digest) {
        (Some(x), Some(y)) if x != y => soft.push(format!(
            "scene digest: track {x}, truth {y} (another scene, or the scene was edited)"
        )),
        (None, Some(_)) => out.warnings.push(format!(
            "the survey of {} records no simulation (a user's survey): its scene and seed \
             cannot be compared with the truth's",
            track_dir.display()
        )),
        _ => {}
    }
    if let (Some(x), Some(y)) = (track.seed, truth.seed)
        && x != y
    {
        soft.push(format!("seed: track {x}, truth {y}"));
    }
    let (fa, fb) = (track.frame_rate_hz, truth.frame_rate_hz);
    let same_rate = (fa - fb).abs() <= 1e-9 * fa.abs().max(fb.abs());
    if !same_rate {
        soft.push(format!("frame rate: track {fa} Hz, truth {fb} Hz"));
    }
    let unknown = missing(&track.stationary, &truth.stationary);
    if !unknown.is_empty() {
        soft.push(format!(
            "stationary targets: the truth has no {}",
            unknown.join(" ")
        ));
    }
    if !soft.is_empty() && !allow_mismatch {
        return Err(mismatch(soft, true));
    }
    out.mismatches = soft;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth() -> Provenance {
        Provenance {
            tool: "shaketrack".into(),
            version: crate::VERSION.into(),
            kind: "truth".into(),
            scene_digest: Some("d1".into()),
            seed: Some(0),
            frame_rate_hz: 59.94,
            frames: [0, 10],
            stationary: vec!["A1".into(), "A2".into()],
            moving: vec!["r1".into(), "r2".into()],
        }
    }

    #[test]
    fn mismatches_are_refused_or_stated_and_meaningless_pairs_always_refused() {
        let (tk, tr) = (Path::new("tk"), Path::new("tr"));
        let truth = truth();
        let mut track = Provenance {
            kind: "track".into(),
            frames: [0, 5],
            moving: vec!["r2".into()],
            ..truth.clone()
        };
        let ok = check(Some(&track), tk, Some(&truth), tr, false).unwrap();
        assert!(ok.checked && ok.mismatches.is_empty() && ok.warnings.is_empty());

        track.seed = Some(3);
        track.frame_rate_hz = 30.0;
        let e = check(Some(&track), tk, Some(&truth), tr, false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("tk") && e.contains("tr") && e.contains("seed: track 3, truth 0"),
            "{e}"
        );
        assert!(e.contains("frame rate: track 30 Hz") && e.contains("--allow-mismatch"));
        let allowed = check(Some(&track), tk, Some(&truth), tr, true).unwrap();
        assert_eq!(allowed.mismatches.len(), 2);
        assert!(allowed.allow_mismatch);

        track.frames = [0, 11];
        let e = check(Some(&track), tk, Some(&truth), tr, true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("frames 0..11, the truth only 0..10"), "{e}");
        track.frames = [0, 5];
        track.moving = vec!["r9".into()];
        let e = check(Some(&track), tk, Some(&truth), tr, true)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("the truth has no r9") && e.contains("meaningless"),
            "{e}"
        );

        // A user's survey (no digest, no seed) is compared on what it has, with a warning.
        track.moving = vec!["r1".into()];
        track.scene_digest = None;
        track.seed = None;
        track.frame_rate_hz = 59.94;
        let c = check(Some(&track), tk, Some(&truth), tr, false).unwrap();
        assert!(c.checked && c.mismatches.is_empty() && c.warnings.len() == 1);
        let c = check(None, tk, Some(&truth), tr, false).unwrap();
        assert!(!c.checked && c.warnings[0].contains("tk has no provenance.json"));
    }
}
