//! The CI gate on a scored test: a regression check a tracker team runs in its own CI against a
//! committed scene, whose exact truth is deterministic (same scene, same seed, same numbers on
//! every machine), so a threshold on the error fails only when the measurement changed (the
//! tracker got worse, or the simulator changed).
//!
//! [`Gate::check`] turns a [`Validation`] into a [`GateReport`]: one [`GateCase`] per scored
//! moving target and direction (its RMSE against the **exact** truth, [`TargetScore::exact`]),
//! one per direction for the test's mean over the pattern groups
//! ([`TestSummary::avg_rmse_exact_m`](super::TestSummary::avg_rmse_exact_m)), and one per
//! direction for each moving target of the truth the track has no row for
//! ([`Validation::unscored`]). A case fails when its RMSE is above the threshold, or is not a
//! finite number: a target lost in every frame (its RMSE has no valid sample and is NaN), a
//! target not scored at all, or a mean with no finite group. A target lost in some frames only
//! is judged on the frames it was measured in; its missing samples are in the case.
//!
//! [`report_only`] makes the same cases without a threshold (nothing fails; a lost or unscored
//! target is `skipped`), so every scored folder carries the values in the same form.
//!
//! [`junit_xml`] and [`write_junit`] write reports as JUnit XML, the format CI systems display
//! (GitLab's test reports, GitHub Actions' JUnit reporters, Jenkins): `<testsuites>` with one
//! `<testsuite>` per report (method), a `<testcase name="r1-t4 X"
//! classname="shaketrack.<method>.<pattern group>">` per case with its RMSE in `<properties>`
//! and `<system-out>`, and a `<failure message>` or `<skipped message>` where it did not pass.
//! The writer is a few lines of this module rather than an XML crate: four element types and
//! attribute escaping (`& < > " '`, control characters as references or U+FFFD) are all it needs,
//! and the tests read its output back with the XML reader the crate already has (`roxmltree`).
//!
//! The command line maps a failed gate to exit code [`GATE_FAILED_EXIT_CODE`].

use std::cmp::Ordering;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use serde::Serialize;

use super::{TargetScore, Validation};

/// The exit code of `validate` and `run` when a gate fails (1 is an error, 2 bad usage).
pub const GATE_FAILED_EXIT_CODE: u8 = 3;

/// The file the command line writes a scored folder's [`GateReport`] to.
pub const JUNIT_FILE: &str = "junit.xml";

/// Why a gate could not be set up or its report not written.
#[derive(Debug, thiserror::Error)]
pub enum GateError {
    /// A threshold that is not a finite number above zero.
    #[error(
        "{value} is not a valid threshold: the RMSE bound must be a finite number of mm above 0"
    )]
    Threshold {
        /// The value given.
        value: f64,
    },
    /// A threshold specification that does not parse (`MM` or `METHOD=MM`).
    #[error("{spec:?}: {message}")]
    Spec {
        /// The text given.
        spec: String,
        /// What is wrong.
        message: String,
    },
    /// A file could not be written.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        error: std::io::Error,
    },
}

/// The gate: the largest RMSE against the exact truth that a target (and the mean over the
/// pattern groups) may have, in each direction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Gate {
    /// The bound, mm: finite and above 0 ([`Gate::new`] checks it; [`Gate::check`] with any
    /// other value fails every case rather than pass one unchecked).
    pub max_rmse_exact_mm: f64,
}

impl Gate {
    /// A gate at `max_rmse_exact_mm`, which must be finite and above 0.
    pub fn new(max_rmse_exact_mm: f64) -> Result<Gate, GateError> {
        if max_rmse_exact_mm.is_finite() && max_rmse_exact_mm > 0.0 {
            Ok(Gate { max_rmse_exact_mm })
        } else {
            Err(GateError::Threshold {
                value: max_rmse_exact_mm,
            })
        }
    }

    /// Checks the scores of `v` (made by the tracker `method`) against this gate.
    pub fn check(&self, method: &str, v: &Validation) -> GateReport {
        evaluate(Some(self.max_rmse_exact_mm), method, v)
    }
}

/// The cases of `v` without a threshold: each reports its value and none fails (a lost or
/// unscored target is skipped, with the reason).
pub fn report_only(method: &str, v: &Validation) -> GateReport {
    evaluate(None, method, v)
}

/// How a case came out.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "status", content = "message", rename_all = "snake_case")]
pub enum CaseOutcome {
    /// Within the threshold (or no threshold and a finite value).
    Passed,
    /// Above the threshold, or no finite value under a threshold: why.
    Failed(String),
    /// No finite value and no threshold: why.
    Skipped(String),
}

/// One checked value: a target in one direction, or the mean over the pattern groups.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GateCase {
    /// `<target> <direction>` (`r1-t4 X`) or `mean of the pattern groups X`.
    pub name: String,
    /// `shaketrack.<method>.<pattern group>` (`shaketrack.<method>.mean` for the mean).
    pub classname: String,
    /// The target (`None` for the mean).
    pub target: Option<String>,
    /// `X` or `Y`.
    pub direction: String,
    /// RMSE against the exact truth, mm (NaN where there is none).
    pub rmse_exact_mm: f64,
    /// Samples scored (0 for a lost or unscored target; the mean: the groups with a value).
    pub valid: usize,
    /// Samples skipped because the track has no finite value there.
    pub missing: usize,
    /// Passed, failed or skipped.
    pub outcome: CaseOutcome,
}

impl GateCase {
    /// True unless the case failed.
    pub fn passed(&self) -> bool {
        !matches!(self.outcome, CaseOutcome::Failed(_))
    }
}

/// A gate's verdict on one method's scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GateReport {
    /// The tracker (`refined`, `article`, or a track's own `summary.json` method).
    pub method: String,
    /// The test (scene) name.
    pub test: String,
    /// The bound, mm (`None`: [`report_only`]).
    pub threshold_mm: Option<f64>,
    /// Every checked value, targets in the scores' order, then the means.
    pub cases: Vec<GateCase>,
    /// Cases that failed.
    pub failures: usize,
}

impl GateReport {
    /// True when no case failed.
    pub fn passed(&self) -> bool {
        self.failures == 0
    }

    /// The cases that failed.
    pub fn failed(&self) -> impl Iterator<Item = &GateCase> {
        self.cases.iter().filter(|c| !c.passed())
    }

    /// Cases skipped (no value and no threshold).
    pub fn skipped(&self) -> usize {
        self.cases
            .iter()
            .filter(|c| matches!(c.outcome, CaseOutcome::Skipped(_)))
            .count()
    }

    /// A summary for a terminal: one line for the method, then one per failed case.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        let bound = match self.threshold_mm {
            Some(t) => format!("{t} mm against the exact truth"),
            None => "no threshold".into(),
        };
        let _ = write!(
            s,
            "{}: {} of {} cases failed the gate ({bound})",
            self.method,
            self.failures,
            self.cases.len()
        );
        for c in self.failed() {
            if let CaseOutcome::Failed(m) = &c.outcome {
                let _ = write!(s, "\n  {} ({}): {m}", c.name, c.classname);
            }
        }
        s
    }
}

fn mm(v: f64) -> String {
    format!("{v:.3}")
}

/// The outcome of a value `rmse_mm` against `threshold` (`None`: report only); `why_none` says
/// why there is no finite value, if there is none.
fn judge(rmse_mm: f64, threshold: Option<f64>, why_none: impl FnOnce() -> String) -> CaseOutcome {
    if !rmse_mm.is_finite() {
        let why = why_none();
        return match threshold {
            Some(_) => CaseOutcome::Failed(why),
            None => CaseOutcome::Skipped(why),
        };
    }
    match threshold {
        // Within only when at most the threshold: a threshold that is not a number fails too.
        Some(t)
            if !matches!(
                rmse_mm.partial_cmp(&t),
                Some(Ordering::Less | Ordering::Equal)
            ) =>
        {
            CaseOutcome::Failed(format!(
                "RMSE {} mm against the exact truth exceeds {t} mm",
                mm(rmse_mm)
            ))
        }
        _ => CaseOutcome::Passed,
    }
}

fn target_case(method: &str, s: &TargetScore, threshold: Option<f64>) -> GateCase {
    let value = s.exact.value * 1e3;
    let outcome = judge(value, threshold, || {
        if s.exact.valid == 0 {
            format!(
                "lost: no valid sample in {} frames, so no RMSE against the exact truth",
                s.exact.missing
            )
        } else {
            format!("RMSE against the exact truth is {value}, not a finite number")
        }
    });
    GateCase {
        name: format!("{} {}", s.target, s.direction),
        classname: format!("shaketrack.{method}.{}", s.pattern),
        target: Some(s.target.clone()),
        direction: s.direction.clone(),
        rmse_exact_mm: value,
        valid: s.exact.valid,
        missing: s.exact.missing,
        outcome,
    }
}

fn evaluate(threshold: Option<f64>, method: &str, v: &Validation) -> GateReport {
    let mut cases: Vec<GateCase> = v
        .targets
        .iter()
        .map(|s| target_case(method, s, threshold))
        .collect();
    let frames = v.frames[1].saturating_sub(v.frames[0]) + 1;
    for u in &v.unscored {
        for direction in ["X", "Y"] {
            cases.push(GateCase {
                name: format!("{} {direction}", u.target),
                classname: format!("shaketrack.{method}.{}", u.pattern),
                target: Some(u.target.clone()),
                direction: direction.into(),
                rmse_exact_mm: f64::NAN,
                valid: 0,
                missing: frames,
                outcome: judge(f64::NAN, threshold, || {
                    "not scored: the track has no row for this moving target of the truth".into()
                }),
            });
        }
    }
    for (d, direction) in ["X", "Y"].into_iter().enumerate() {
        let value = v.summary.avg_rmse_exact_m[d] * 1e3;
        let groups = v
            .patterns
            .iter()
            .filter(|p| p.mean_exact_m[d].is_finite())
            .count();
        cases.push(GateCase {
            name: format!("mean of the pattern groups {direction}"),
            classname: format!("shaketrack.{method}.mean"),
            target: None,
            direction: direction.into(),
            rmse_exact_mm: value,
            valid: groups,
            missing: v.patterns.len() - groups,
            outcome: judge(value, threshold, || {
                "no pattern group has a finite RMSE against the exact truth".into()
            }),
        });
    }
    let failures = cases.iter().filter(|c| !c.passed()).count();
    GateReport {
        method: method.to_string(),
        test: v.test.clone(),
        threshold_mm: threshold,
        cases,
        failures,
    }
}

/// The thresholds of a command line: one for every method, and any per method (which wins).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Thresholds {
    /// The bound of every method without its own.
    pub all: Option<Gate>,
    /// Per method name (`article`, `refined`).
    pub per_method: BTreeMap<String, Gate>,
}

/// One `--fail-above-mm` value: `MM`, or `METHOD=MM`.
#[derive(Debug, Clone, PartialEq)]
pub struct ThresholdSpec {
    /// The method (`None`: every method).
    pub method: Option<String>,
    /// The gate.
    pub gate: Gate,
}

/// The method names a [`ThresholdSpec`] may give.
pub const METHOD_NAMES: [&str; 2] = ["article", "refined"];

impl std::str::FromStr for ThresholdSpec {
    type Err = GateError;

    fn from_str(text: &str) -> Result<ThresholdSpec, GateError> {
        let spec_err = |message: String| GateError::Spec {
            spec: text.to_string(),
            message,
        };
        let (method, number) = match text.split_once('=') {
            Some((m, n)) => {
                let m = m.trim();
                if !METHOD_NAMES.contains(&m) {
                    return Err(spec_err(format!(
                        "unknown method {m:?}: expected MM or METHOD=MM with METHOD one of {}",
                        METHOD_NAMES.join(", ")
                    )));
                }
                (Some(m.to_string()), n)
            }
            None => (None, text),
        };
        let number = number.trim();
        if number.is_empty() {
            return Err(spec_err(
                "no value: expected MM or METHOD=MM, e.g. 1.0 or refined=0.5".into(),
            ));
        }
        let value: f64 = number
            .parse()
            .map_err(|_| spec_err(format!("{number:?} is not a number of mm")))?;
        let gate = Gate::new(value).map_err(|e| spec_err(e.to_string()))?;
        Ok(ThresholdSpec { method, gate })
    }
}

impl Thresholds {
    /// Collects specs: at most one for every method and one per method.
    pub fn from_specs(specs: &[ThresholdSpec]) -> Result<Thresholds, GateError> {
        let mut t = Thresholds::default();
        for s in specs {
            let spec = match &s.method {
                Some(m) => format!("{m}={}", s.gate.max_rmse_exact_mm),
                None => s.gate.max_rmse_exact_mm.to_string(),
            };
            let earlier = match &s.method {
                None => t.all.replace(s.gate),
                Some(m) => t.per_method.insert(m.clone(), s.gate),
            };
            if earlier.is_some() {
                return Err(GateError::Spec {
                    spec,
                    message: match &s.method {
                        None => "a second threshold for every method: give one MM, and \
                                 METHOD=MM for a method that differs"
                            .into(),
                        Some(m) => format!("a second threshold for method {m}"),
                    },
                });
            }
        }
        Ok(t)
    }

    /// True when no threshold is set (every report is [`report_only`]).
    pub fn is_empty(&self) -> bool {
        self.all.is_none() && self.per_method.is_empty()
    }

    /// The gate of `method`: its own, else the one for every method.
    pub fn for_method(&self, method: &str) -> Option<Gate> {
        self.per_method.get(method).copied().or(self.all)
    }

    /// Checks that every per-method threshold names one of `methods` (the methods that are
    /// scored), so none is silently unused.
    pub fn check_methods(&self, methods: &[&str]) -> Result<(), GateError> {
        for (m, g) in &self.per_method {
            if !methods.contains(&m.as_str()) {
                return Err(GateError::Spec {
                    spec: format!("{m}={}", g.max_rmse_exact_mm),
                    message: format!(
                        "method {m} is not scored here (scored: {}); give MM alone for every \
                         method",
                        if methods.is_empty() {
                            "none".to_string()
                        } else {
                            methods.join(", ")
                        }
                    ),
                });
            }
        }
        Ok(())
    }

    /// [`Gate::check`] with `method`'s gate, or [`report_only`] when it has none.
    pub fn check(&self, method: &str, v: &Validation) -> GateReport {
        match self.for_method(method) {
            Some(g) => g.check(method, v),
            None => report_only(method, v),
        }
    }
}

/// Text escaped for XML 1.0 content and attribute values: the five special characters become
/// entities, tab, newline and carriage return character references (so attributes keep them),
/// and the characters XML 1.0 cannot hold at all (other control characters, U+FFFE, U+FFFF)
/// U+FFFD.
pub fn xml_escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' => out.push_str("&#9;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

fn number(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.6}")
    } else {
        "NaN".into()
    }
}

/// `reports` as a JUnit XML document (one `<testsuite>` per report).
pub fn junit_xml(reports: &[GateReport]) -> String {
    let e = xml_escape;
    let tests: usize = reports.iter().map(|r| r.cases.len()).sum();
    let failures: usize = reports.iter().map(|r| r.failures).sum();
    let skipped: usize = reports.iter().map(|r| r.skipped()).sum();
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<testsuites name="shaketrack gate" tests="{tests}" failures="{failures}" errors="0" skipped="{skipped}" time="0">"#
    );
    for r in reports {
        let threshold = r
            .threshold_mm
            .map(|t| t.to_string())
            .unwrap_or_else(|| "none".into());
        let _ = writeln!(
            x,
            r#"  <testsuite name="{}" tests="{}" failures="{}" errors="0" skipped="{}" time="0">"#,
            e(&format!("shaketrack.{}", r.method)),
            r.cases.len(),
            r.failures,
            r.skipped()
        );
        let _ = writeln!(x, "    <properties>");
        for (name, value) in [
            ("test", r.test.as_str()),
            ("method", r.method.as_str()),
            ("truth", "exact"),
            ("max_rmse_exact_mm", threshold.as_str()),
            ("tool", "shaketrack"),
            ("version", crate::VERSION),
        ] {
            let _ = writeln!(
                x,
                r#"      <property name="{}" value="{}"/>"#,
                e(name),
                e(value)
            );
        }
        let _ = writeln!(x, "    </properties>");
        for c in &r.cases {
            let _ = writeln!(
                x,
                r#"    <testcase name="{}" classname="{}" time="0">"#,
                e(&c.name),
                e(&c.classname)
            );
            let _ = writeln!(x, "      <properties>");
            for (name, value) in [
                ("rmse_exact_mm", number(c.rmse_exact_mm)),
                ("valid_samples", c.valid.to_string()),
                ("missing_samples", c.missing.to_string()),
            ] {
                let _ = writeln!(x, r#"        <property name="{name}" value="{value}"/>"#);
            }
            let _ = writeln!(x, "      </properties>");
            match &c.outcome {
                CaseOutcome::Passed => {}
                CaseOutcome::Failed(m) => {
                    let _ = writeln!(
                        x,
                        r#"      <failure message="{}" type="gate">{}</failure>"#,
                        e(m),
                        e(m)
                    );
                }
                CaseOutcome::Skipped(m) => {
                    let _ = writeln!(x, r#"      <skipped message="{}"/>"#, e(m));
                }
            }
            let _ = writeln!(
                x,
                "      <system-out>RMSE against the exact truth {} mm over {} samples ({} \
                 missing); threshold {}</system-out>",
                if c.rmse_exact_mm.is_finite() {
                    mm(c.rmse_exact_mm)
                } else {
                    "NaN".into()
                },
                c.valid,
                c.missing,
                e(&threshold)
            );
            let _ = writeln!(x, "    </testcase>");
        }
        let _ = writeln!(x, "  </testsuite>");
    }
    let _ = writeln!(x, "</testsuites>");
    x
}

/// Writes [`junit_xml`] of `reports` to `path` atomically: into a hidden sibling
/// `.NAME.partial-PID`, renamed onto `path` once complete, so no partial file is ever at `path`
/// (an existing file there is replaced only then).
pub fn write_junit(path: &Path, reports: &[GateReport]) -> Result<(), GateError> {
    let io = |error| GateError::Io {
        path: path.display().to_string(),
        error,
    };
    let name = path.file_name().ok_or_else(|| {
        io(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a file name",
        ))
    })?;
    let staging = path.with_file_name(format!(
        ".{}.partial-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&staging)?;
        f.write_all(junit_xml(reports).as_bytes())?;
        f.sync_all()?;
        std::fs::rename(&staging, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&staging);
    }
    result.map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::validate::{PatternScore, Rmse, UnscoredTarget, rmse};

    /// A scored test of two targets (`a`: type 1, `b`: type 4), each direction's exact RMSE
    /// computed from a measurement that is the truth plus a known error.
    fn validation() -> Validation {
        let truth: Vec<f64> = (0..100).map(|i| 0.01 * (i as f64 * 0.1).sin()).collect();
        // A constant 0.8 mm error: RMSE 0.8 mm exactly (to rounding).
        let a_x: Vec<f64> = truth.iter().map(|t| t + 0.0008).collect();
        // Alternating ±0.3 mm: RMSE 0.3 mm.
        let a_y: Vec<f64> = truth
            .iter()
            .enumerate()
            .map(|(i, t)| t + if i % 2 == 0 { 0.0003 } else { -0.0003 })
            .collect();
        // 0.5 mm, with the last 10 samples lost.
        let b_x: Vec<f64> = truth
            .iter()
            .enumerate()
            .map(|(i, t)| if i >= 90 { f64::NAN } else { t + 0.0005 })
            .collect();
        let score = |target: &str, pattern: &str, dir: &str, m: &[f64]| TargetScore {
            target: target.into(),
            pattern: pattern.into(),
            region: 1,
            direction: dir.into(),
            tile_m: None,
            feature_px: None,
            black_and_white: true,
            exact: rmse(m, &truth),
            exact_peak: None,
            accel: rmse(m, &truth),
            accel_peak: None,
            truth_gap: rmse(&truth, &truth),
            peak_truth_m: 0.01,
        };
        let targets = vec![
            score("a", "Type 1", "X", &a_x),
            score("a", "Type 1", "Y", &a_y),
            score("b", "Type 4", "X", &b_x),
            score("b", "Type 4", "Y", &truth),
        ];
        let group = |p: &str, x: f64, y: f64| PatternScore {
            pattern: p.into(),
            targets: 1,
            mean_accel_m: [x, y],
            mean_exact_m: [x, y],
            box_accel: None,
            box_exact: None,
        };
        let patterns = vec![
            group("Type 1", targets[0].exact.value, targets[1].exact.value),
            group("Type 4", targets[2].exact.value, targets[3].exact.value),
        ];
        let avg = [0, 1].map(|d| (patterns[0].mean_exact_m[d] + patterns[1].mean_exact_m[d]) / 2.0);
        let json = serde_json::json!({
            "tool": "shaketrack", "version": "test", "seed": 0, "test": "ci test",
            "scene": "scenes/ci.toml", "track_dir": "t", "truth_dir": "u",
            "track_method": "refined", "reference_frame": 0, "frames": [0, 99],
            "frame_rate_hz": 59.94, "time_offset_s": 0.0,
            "filter": { "phase": "zero-phase", "order": 4, "band_hz": [0.1, 25.0],
                        "baseline_samples": 0, "taper_s": 0.0, "pad_s": 0.0, "vision_passes": 3 },
            "targets": [], "patterns": [],
            "summary": { "test": "ci test", "event": "e", "mce_r_percent": null,
                         "pia_g": [0.0, 0.0], "avg_rmse_accel_m": avg, "avg_rmse_exact_m": avg },
            "tile_points": [], "tile_bins": [], "regions": [], "camera": null,
        });
        let mut v: Validation = serde_json::from_value(json).unwrap();
        v.targets = targets;
        v.patterns = patterns;
        v
    }

    fn case<'a>(r: &'a GateReport, name: &str) -> &'a GateCase {
        r.cases.iter().find(|c| c.name == name).unwrap()
    }

    #[test]
    fn a_known_rmse_passes_above_and_fails_just_below() {
        let v = validation();
        let above = Gate::new(0.801).unwrap().check("refined", &v);
        assert!(above.passed(), "{}", above.summary());
        assert_eq!(above.cases.len(), 4 + 2);
        let a = case(&above, "a X");
        assert_eq!(a.classname, "shaketrack.refined.Type 1");
        assert!((a.rmse_exact_mm - 0.8).abs() < 1e-9, "{}", a.rmse_exact_mm);
        assert!((case(&above, "a Y").rmse_exact_mm - 0.3).abs() < 1e-9);
        let b = case(&above, "b X");
        assert_eq!((b.valid, b.missing), (90, 10));
        assert!((b.rmse_exact_mm - 0.5).abs() < 1e-9);
        // The mean of the groups: X (0.8 + 0.5) / 2, Y (0.3 + 0) / 2.
        let mean = case(&above, "mean of the pattern groups X");
        assert_eq!(mean.classname, "shaketrack.refined.mean");
        assert!((mean.rmse_exact_mm - 0.65).abs() < 1e-9);

        let below = Gate::new(0.799).unwrap().check("refined", &v);
        assert_eq!(below.failures, 1, "{}", below.summary());
        let failed: Vec<&str> = below.failed().map(|c| c.name.as_str()).collect();
        assert_eq!(failed, ["a X"]);
        assert_eq!(
            case(&below, "a X").outcome,
            CaseOutcome::Failed("RMSE 0.800 mm against the exact truth exceeds 0.799 mm".into())
        );
        assert!(
            below
                .summary()
                .contains("a X (shaketrack.refined.Type 1): RMSE 0.800 mm")
        );
        // Below the mean too: the mean's case fails as well.
        let low = Gate::new(0.6).unwrap().check("article", &v);
        let failed: Vec<&str> = low.failed().map(|c| c.name.as_str()).collect();
        assert_eq!(failed, ["a X", "mean of the pattern groups X"]);
    }

    #[test]
    fn lost_unscored_and_nan_fail_under_a_threshold_and_are_skipped_without() {
        let mut v = validation();
        // `b` lost in every frame: no valid sample, RMSE NaN (as `rmse` gives it).
        v.targets[3].exact = rmse(&[f64::NAN; 100], &[0.0; 100]);
        assert!(v.targets[3].exact.value.is_nan());
        // A corrupt value with valid samples.
        v.targets[1].exact = Rmse {
            value: f64::INFINITY,
            valid: 100,
            missing: 0,
        };
        v.unscored.push(UnscoredTarget {
            target: "c".into(),
            pattern: "Type 3".into(),
            region: Some(2),
        });
        let r = Gate::new(100.0).unwrap().check("refined", &v);
        let failed: Vec<&str> = r.failed().map(|c| c.name.as_str()).collect();
        assert_eq!(failed, ["a Y", "b Y", "c X", "c Y"], "{}", r.summary());
        let msg = |n: &str| match &case(&r, n).outcome {
            CaseOutcome::Failed(m) => m.clone(),
            o => panic!("{n}: {o:?}"),
        };
        assert!(msg("b Y").starts_with("lost: no valid sample in 100 frames"));
        assert!(msg("a Y").contains("not a finite number"));
        assert!(msg("c X").starts_with("not scored"));
        assert_eq!(case(&r, "c Y").classname, "shaketrack.refined.Type 3");
        // A mean with no finite group fails.
        v.summary.avg_rmse_exact_m[1] = f64::NAN;
        let r = Gate::new(100.0).unwrap().check("refined", &v);
        assert!(!case(&r, "mean of the pattern groups Y").passed());
        // Without a threshold nothing fails: the same cases are skipped, with the reason.
        let r = report_only("refined", &v);
        assert!(r.passed() && r.threshold_mm.is_none());
        // (a Y, b Y, c X, c Y and the mean of Y.)
        assert_eq!(r.skipped(), 5);
        assert!(
            matches!(&case(&r, "b Y").outcome, CaseOutcome::Skipped(m) if m.starts_with("lost"))
        );
        // A threshold that bypassed `Gate::new` fails every case rather than pass it.
        let r = Gate {
            max_rmse_exact_mm: f64::NAN,
        }
        .check("refined", &validation());
        assert_eq!(r.failures, r.cases.len());
    }

    #[test]
    fn thresholds_are_checked_and_combined() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(Gate::new(bad).is_err(), "{bad}");
        }
        let p = |s: &str| s.parse::<ThresholdSpec>();
        assert_eq!(p("1.5").unwrap().method, None);
        assert_eq!(p("refined=0.5").unwrap().method.as_deref(), Some("refined"));
        for (bad, why) in [
            ("-1", "not a valid threshold"),
            ("nan", "not a valid threshold"),
            ("inf", "not a valid threshold"),
            ("0", "not a valid threshold"),
            ("refined=", "no value"),
            ("", "no value"),
            ("bogus=1", "unknown method \"bogus\""),
            ("one", "is not a number"),
        ] {
            let e = p(bad).unwrap_err().to_string();
            assert!(e.contains(why), "{bad}: {e}");
        }
        let specs = [p("1").unwrap(), p("refined=0.5").unwrap()];
        let t = Thresholds::from_specs(&specs).unwrap();
        assert_eq!(t.for_method("refined").unwrap().max_rmse_exact_mm, 0.5);
        assert_eq!(t.for_method("article").unwrap().max_rmse_exact_mm, 1.0);
        assert!(t.check_methods(&["refined"]).is_ok());
        let only = Thresholds::from_specs(&[p("article=3").unwrap()]).unwrap();
        assert!(only.for_method("refined").is_none());
        let e = only.check_methods(&["refined"]).unwrap_err().to_string();
        assert!(e.contains("method article is not scored here"), "{e}");
        assert!(Thresholds::from_specs(&[p("1").unwrap(), p("2").unwrap()]).is_err());
        let twice = [p("refined=1").unwrap(), p("refined=2").unwrap()];
        assert!(Thresholds::from_specs(&twice).is_err());
        assert!(Thresholds::default().is_empty());
    }

    #[test]
    fn junit_parses_counts_and_escapes_user_text() {
        let mut v = validation();
        let id = "r1<&\">'\u{1}x";
        v.targets[0].target = id.into();
        v.test = "a \"test\" & <more>".into();
        let r = Gate::new(0.6).unwrap().check("refined", &v);
        let other = report_only("article", &v);
        let xml = junit_xml(&[r.clone(), other]);
        let doc = roxmltree::Document::parse(&xml).unwrap();
        let root = doc.root_element();
        assert_eq!(root.tag_name().name(), "testsuites");
        assert_eq!(root.attribute("tests"), Some("12"));
        assert_eq!(root.attribute("failures"), Some("2"));
        let suites: Vec<_> = root
            .children()
            .filter(|n| n.has_tag_name("testsuite"))
            .collect();
        assert_eq!(suites.len(), 2);
        assert_eq!(suites[0].attribute("name"), Some("shaketrack.refined"));
        assert_eq!(suites[0].attribute("tests"), Some("6"));
        assert_eq!(suites[0].attribute("failures"), Some("2"));
        assert_eq!(suites[1].attribute("failures"), Some("0"));
        let prop = |n: roxmltree::Node, name: &str| {
            n.descendants()
                .find(|p| p.has_tag_name("property") && p.attribute("name") == Some(name))
                .and_then(|p| p.attribute("value"))
                .map(String::from)
        };
        assert_eq!(prop(suites[0], "test").as_deref(), Some(v.test.as_str()));
        assert_eq!(prop(suites[0], "max_rmse_exact_mm").as_deref(), Some("0.6"));
        let cases: Vec<_> = suites[0]
            .children()
            .filter(|n| n.has_tag_name("testcase"))
            .collect();
        assert_eq!(cases.len(), 6);
        // The id comes back whole, its control character replaced (XML cannot hold it).
        assert_eq!(cases[0].attribute("name"), Some("r1<&\">'\u{FFFD}x X"));
        assert_eq!(
            cases[0].attribute("classname"),
            Some("shaketrack.refined.Type 1")
        );
        assert_eq!(prop(cases[0], "rmse_exact_mm").as_deref(), Some("0.800000"));
        let failure = cases[0]
            .children()
            .find(|n| n.has_tag_name("failure"))
            .unwrap();
        assert_eq!(
            failure.attribute("message"),
            Some("RMSE 0.800 mm against the exact truth exceeds 0.6 mm")
        );
        let out = cases[1]
            .children()
            .find(|n| n.has_tag_name("system-out"))
            .unwrap();
        assert!(out.text().unwrap().contains("0.300 mm over 100 samples"));
        assert!(cases[1].children().all(|n| !n.has_tag_name("failure")));
        assert_eq!(xml_escape("a\tb\nc"), "a&#9;b&#10;c");

        // Written atomically: the file is the document, no staging file is left.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(JUNIT_FILE);
        write_junit(&path, &[r]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(roxmltree::Document::parse(&text).is_ok());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        assert!(write_junit(&dir.path().join("no/such/dir/junit.xml"), &[]).is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
