//! `shaketrack validate --track DIR --truth DIR --out DIR [--fail-above-mm [METHOD=]MM]`.

use std::path::Path;

use anyhow::Context;
use shaketrack::pipeline::StagedDir;
use shaketrack::pipeline::output::check_out;
use shaketrack::report::render_validation;
use shaketrack::signal::{FilterPhase, GroundTruthOptions};
use shaketrack::validate::{
    JUNIT_FILE, ThresholdSpec, Thresholds, TrackOutput, TruthFolder, ValidateOptions,
    gate::METHOD_NAMES, validate as score, write_junit,
};

/// Options of `validate`.
pub struct ValidateArgs<'a> {
    /// The `track` output folder.
    pub track: &'a Path,
    /// The truth folder (or the `simulate` output holding `truth/`).
    pub truth: &'a Path,
    /// The output folder.
    pub out: &'a Path,
    /// Forward-only filters instead of zero-phase.
    pub causal: bool,
    /// Override the reference frame.
    pub reference_frame: Option<usize>,
    /// Added to the vision time stamps, s.
    pub time_offset_s: f64,
    /// Band-passes given to the vision series.
    pub vision_passes: usize,
    /// Override the intensity, % MCE_R.
    pub mce_r_percent: Option<f64>,
    /// Override the event name.
    pub event: Option<String>,
    /// Replace an earlier shaketrack output at `out`.
    pub force: bool,
    /// Score despite a provenance mismatch.
    pub allow_mismatch: bool,
    /// `--fail-above-mm`: the gate's thresholds.
    pub fail_above_mm: &'a [ThresholdSpec],
}

/// The method a track folder's scores are gated as: `summary.json`'s `method`, else `track`.
fn track_method(track: &TrackOutput) -> String {
    track
        .summary
        .get("method")
        .and_then(|m| m.as_str())
        .unwrap_or("track")
        .to_string()
}

/// Runs `validate`.
pub fn validate(a: &ValidateArgs) -> anyhow::Result<()> {
    let thresholds = Thresholds::from_specs(a.fail_above_mm)?;
    check_out(a.out, &[a.track, a.truth], a.force)?;
    let spinner = super::progress_bar(2, "reading");
    let track = TrackOutput::read(a.track)?;
    // Thresholds that leave this track's method without one would gate nothing: refused before
    // anything is scored or written. A threshold for another method is not used (the same
    // flags may serve the folders of several methods).
    let method = track_method(&track);
    if !thresholds.is_empty() && thresholds.for_method(&method).is_none() {
        anyhow::bail!(
            "--fail-above-mm: no threshold applies to the track's method {method:?} ({}): give \
             MM for every method{}",
            a.track.join("summary.json").display(),
            if METHOD_NAMES.contains(&method.as_str()) {
                format!(", or {method}=MM")
            } else {
                String::new()
            }
        );
    }
    spinner.inc(1);
    let truth = TruthFolder::read(a.truth)?;
    spinner.finish_and_clear();
    for m in thresholds.per_method.keys().filter(|m| **m != method) {
        eprintln!("warning: --fail-above-mm {m}=...: not used, the track's method is {method:?}");
    }
    let options = ValidateOptions {
        ground_truth: GroundTruthOptions {
            phase: if a.causal {
                FilterPhase::Causal
            } else {
                FilterPhase::ZeroPhase
            },
            ..GroundTruthOptions::default()
        },
        reference_frame: a.reference_frame,
        time_offset_s: a.time_offset_s,
        vision_filter_passes: a.vision_passes,
        mce_r_percent: a.mce_r_percent,
        event: a.event.clone(),
        allow_mismatch: a.allow_mismatch,
        ..ValidateOptions::default()
    };
    let pb = super::progress_bar(track.targets.len(), "scoring");
    let (v, series) = score(&track, &truth, &options, |done, _| {
        pb.set_position(done as u64)
    })?;
    pb.finish_and_clear();
    for w in v.provenance.warnings.iter().chain(&v.warnings) {
        eprintln!("warning: {w}");
    }
    if !v.provenance.mismatches.is_empty() {
        eprintln!(
            "warning: scored with --allow-mismatch although the track and the truth differ: {}",
            v.provenance.mismatches.join("; ")
        );
    }
    let staged = StagedDir::new_kind(a.out, "validate")
        .with_context(|| format!("cannot create the output folder {}", a.out.display()))?;
    v.write(&series, staged.path())?;
    let gate = thresholds.check(&method, &v);
    write_junit(&staged.path().join(JUNIT_FILE), std::slice::from_ref(&gate))?;
    // The report reads the series back from the files: what scoring held is not needed.
    drop(series);
    drop(truth);
    drop(track);
    let pb = super::progress_bar(1, "report");
    render_validation(staged.path())?;
    pb.finish_and_clear();
    let out = staged.commit()?;
    println!(
        "{}: {} moving targets, frames {}-{}, {} filter",
        v.test,
        v.targets.len() / 2,
        v.frames[0],
        v.frames[1],
        v.filter.phase
    );
    if !v.provenance.mismatches.is_empty() {
        println!(
            "scored with --allow-mismatch: the track and the truth differ in {}",
            v.provenance.mismatches.join("; ")
        );
    }
    print_scores(&v, "");
    let lags: Vec<String> = v
        .regions
        .iter()
        .map(|r| {
            format!(
                "R{}{} {:+.1} (expected {:+.1})",
                r.region,
                r.direction,
                r.vision_lag_s * 1e3,
                r.expected_lag_s * 1e3
            )
        })
        .collect();
    println!(
        "time-base check, vision lag behind the accelerometer truth [ms]: {}",
        lags.join(", ")
    );
    println!("report: {}", out.join("report.html").display());
    print_gate(&gate, &out.join(JUNIT_FILE), "");
    super::gate_result(std::slice::from_ref(&gate))
}

/// Prints the gate's verdict of one method (the failures go to stderr at exit).
pub(crate) fn print_gate(
    gate: &shaketrack::validate::GateReport,
    junit: &std::path::Path,
    indent: &str,
) {
    match gate.threshold_mm {
        Some(t) => println!(
            "{indent}gate at {t} mm against the exact truth: {} of {} cases passed ({})",
            gate.cases.len() - gate.failures,
            gate.cases.len(),
            junit.display()
        ),
        None => println!("{indent}JUnit XML: {}", junit.display()),
    }
}

/// Prints a scored test's mean RMSE, overall and per pattern group, each line after `indent`.
pub(crate) fn print_scores(v: &shaketrack::validate::Validation, indent: &str) {
    let s = &v.summary;
    println!(
        "{indent}mean RMSE of the pattern groups: against the exact truth X {:.2} Y {:.2} mm, against the accelerometer truth X {:.2} Y {:.2} mm",
        s.avg_rmse_exact_m[0] * 1e3,
        s.avg_rmse_exact_m[1] * 1e3,
        s.avg_rmse_accel_m[0] * 1e3,
        s.avg_rmse_accel_m[1] * 1e3
    );
    for p in &v.patterns {
        println!(
            "{indent}  {:<10} exact X {:>6.2} Y {:>6.2} mm   accelerometer X {:>6.2} Y {:>6.2} mm",
            p.pattern,
            p.mean_exact_m[0] * 1e3,
            p.mean_exact_m[1] * 1e3,
            p.mean_accel_m[0] * 1e3,
            p.mean_accel_m[1] * 1e3
        );
    }
}
