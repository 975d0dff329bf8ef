//! Command-line parsing (clap derive) and dispatch. Each subcommand is a variant of [`Command`]
//! with its own argument struct and a `run_*` function; adding `simulate`, `track`, `validate`,
//! `run`, `study` or `report` is a new variant, a new struct and a new arm in [`run`].

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use shaketrack::limits::{Interval, MAX_FRAMES, check_count};
use shaketrack::validate::{GATE_FAILED_EXIT_CODE, GateReport, ThresholdSpec};

mod report;
mod run;
mod scene;
mod simulate;
mod study;
mod track;
mod validate;

/// UAV vision-based earthquake displacement monitoring of buildings from reference targets,
/// with a simulator that knows the exact answer.
#[derive(Debug, Parser)]
#[command(name = "shaketrack", version = shaketrack::VERSION, about, after_help = EXIT_CODES)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The exit codes, in the help of the commands that can give them all.
const EXIT_CODES: &str = "Exit codes: 0 success; 1 error (the message names the file, line, key, \
frame or target; no output is left); 2 bad usage; 3 a --fail-above-mm gate failed (validate, \
run: the outputs are written in full first, junit.xml included); 130/143 interrupted by \
SIGINT/SIGTERM.";

/// The help of `--fail-above-mm`.
const FAIL_ABOVE_HELP: &str = "Fail (exit code 3, after writing every output) when a moving \
target's RMSE against the exact truth, in X or Y, or the mean over the pattern groups is above \
MM millimetres, or a target is lost in every frame or not in the track. MM applies to every \
method; METHOD=MM (article, refined) to one, over MM (validate: the track's method, from its \
summary.json, must get one; run: METHOD must be run). Repeatable. With or without it, each validation folder gets junit.xml (JUnit XML: one test case per target and direction, with its \
RMSE); without it nothing fails.";

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Work with scene files.
    #[command(subcommand)]
    Scene(SceneCommand),
    /// Simulate a test: the exact truth (target, camera and table trajectories, accelerometer
    /// records), the survey file a real user would have, and the rendered frames (a PNG folder
    /// or an MP4, per the scene's `[output]`).
    Simulate {
        /// The scene file (TOML).
        scene: PathBuf,
        /// The output folder (written atomically: nothing appears on error).
        #[arg(long)]
        out: PathBuf,
        /// Replace an existing output folder that shaketrack wrote (it holds
        /// `.shaketrack-output.json`), once the new one is complete. Without it an existing
        /// output is refused; a folder shaketrack did not write, or a path that is not a folder,
        /// is refused even with it.
        #[arg(long)]
        force: bool,
        /// Write only the truth, no survey and no frames.
        #[arg(long)]
        truth_only: bool,
        /// Simulate only the first N frames (truth and frames).
        #[arg(long, value_parser = parse_frame_count)]
        max_frames: Option<usize>,
        /// Override the scene's seed.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// The closed loop: simulate the scene, render its frames lazily, analyse them exactly as real
    /// footage, and draw up the error budget against the exact truth.
    #[command(after_help = EXIT_CODES)]
    Run {
        /// The scene file (TOML).
        scene: PathBuf,
        /// The output folder (default: the scene's `[output] directory`, else `out/<name>`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace an existing output folder that shaketrack wrote (it holds
        /// `.shaketrack-output.json`), once the new one is complete. Without it an existing
        /// output is refused; a folder shaketrack did not write, or a path that is not a folder,
        /// is refused even with it.
        #[arg(long)]
        force: bool,
        /// Which trackers (`both`: the article's and the refined, on the same frames).
        #[arg(long, value_enum, default_value_t = MethodsArg::Both)]
        method: MethodsArg,
        /// The roof model of displacements.csv (both are in displacements_all.csv).
        #[arg(long, value_enum, default_value_t = PlaneArg::Fixed)]
        plane: PlaneArg,
        /// Only the first N frames.
        #[arg(long, value_parser = parse_frame_count)]
        max_frames: Option<usize>,
        /// Override the scene's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// A target not found at its ROI in the reference frame is reported lost from it on
        /// (NaN, status `lost:not_detected`, a warning) instead of ending the analysis.
        #[arg(long)]
        allow_missing: bool,
        #[arg(long, value_name = "[METHOD=]MM", help = FAIL_ABOVE_HELP,
              value_parser = parse_threshold, allow_negative_numbers = true)]
        fail_above_mm: Vec<ThresholdSpec>,
    },
    /// Measure displacements from footage: track the targets, estimate each frame's camera pose
    /// from the stationary ones and reconstruct the moving ones on the roof.
    Track {
        /// A folder of frames (PNG, JPEG or TIFF): each file's frame number is the number in
        /// its name (natural order: frame_2 before frame_10), and it times the frame; a gap in
        /// the numbering, a number given twice or a broken link is an error.
        #[arg(long, conflicts_with = "video", required_unless_present = "video")]
        frames: Option<PathBuf>,
        /// A video file (decoded by ffmpeg, which must be installed).
        #[arg(long)]
        video: Option<PathBuf>,
        /// The survey file (calibration, target coordinates, ROIs; see `shaketrack::survey`).
        #[arg(long)]
        survey: PathBuf,
        /// The output folder (written atomically).
        #[arg(long)]
        out: PathBuf,
        /// Replace an existing output folder that shaketrack wrote (it holds
        /// `.shaketrack-output.json`), once the new one is complete. Without it an existing
        /// output is refused; a folder shaketrack did not write, or a path that is not a folder,
        /// is refused even with it.
        #[arg(long)]
        force: bool,
        /// Which trackers.
        #[arg(long, value_enum, default_value_t = MethodArg::Article)]
        method: MethodArg,
        /// The roof model of displacements.csv (both are in displacements_all.csv).
        #[arg(long, value_enum, default_value_t = PlaneArg::Fixed)]
        plane: PlaneArg,
        /// Frames START:END of the source (END exclusive); START must be the survey's
        /// reference frame.
        #[arg(long, value_parser = parse_range)]
        range: Option<std::ops::Range<usize>>,
        /// A target not found at its ROI in the reference frame is reported lost from it on
        /// (NaN, status `lost:not_detected`, a warning) instead of ending the analysis.
        #[arg(long)]
        allow_missing: bool,
        /// Analyse a frame folder with gaps in its numbering (dropped frames): each frame is
        /// timed by its own number, and the missing ones are named in a warning.
        #[arg(long)]
        allow_gaps: bool,
    },
    /// Score a `track` output against a truth folder (exact and accelerometer-derived as §5.1.1
    /// of the article) and write metrics (CSV, JSON), series, an HTML report and junit.xml.
    #[command(after_help = EXIT_CODES)]
    Validate {
        /// The `track` output folder (displacements.csv, camera.csv, summary.json).
        #[arg(long)]
        track: PathBuf,
        /// The truth folder (`simulate --truth-only` output, or its `truth/` folder).
        #[arg(long)]
        truth: PathBuf,
        /// The output folder (written atomically).
        #[arg(long)]
        out: PathBuf,
        /// Replace an existing output folder that shaketrack wrote (it holds
        /// `.shaketrack-output.json`), once the new one is complete. Without it an existing
        /// output is refused; a folder shaketrack did not write, or a path that is not a folder,
        /// is refused even with it.
        #[arg(long)]
        force: bool,
        /// Forward-only (causal) filters instead of zero-phase.
        #[arg(long)]
        causal: bool,
        /// The reference frame of the displacements (default: summary.json's, else the first).
        #[arg(long, value_parser = parse_frame_number)]
        reference_frame: Option<usize>,
        /// Seconds added to the vision time stamps before the accelerometer truth is sampled.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true,
              value_parser = parse_time_offset_s)]
        time_offset_s: f64,
        /// Band-passes given to the vision series: 3 matches the truth's three (acceleration,
        /// velocity, displacement), 1 is the literal reading of §5.2.
        #[arg(long, default_value_t = 3, value_parser = parse_vision_passes)]
        vision_passes: usize,
        /// The test's intensity in % of MCE_R (default: from the truth's description).
        #[arg(long, value_parser = parse_mce_r_percent)]
        mce_r_percent: Option<f64>,
        /// The earthquake event, for Eq. (11)-(12) (default: from the truth's description).
        #[arg(long)]
        event: Option<String>,
        /// Score the track even though its provenance.json says it comes from another scene,
        /// seed or frame rate than the truth (real footage against a truth made elsewhere);
        /// the mismatch is stated in the output. A frame or a moving target the truth lacks is
        /// an error even so.
        #[arg(long)]
        allow_mismatch: bool,
        #[arg(long, value_name = "[METHOD=]MM", help = FAIL_ABOVE_HELP,
              value_parser = parse_threshold, allow_negative_numbers = true)]
        fail_above_mm: Vec<ThresholdSpec>,
    },
    /// Run a study: a sweep of scenes, parameters and seeds (see scenes/studies/README.md), each
    /// run through the closed loop and scored; finished runs are skipped (resumable); then every
    /// finished run is aggregated into `<out>/summary/`.
    Study {
        /// The study file (TOML).
        file: PathBuf,
        /// The output folder (default: `out/studies/<name>`). An existing one must be a study
        /// folder shaketrack wrote (it holds `.shaketrack-output.json`): its finished runs are
        /// kept (the study resumes).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Rerun the finished runs too: each run folder is replaced once its new run is
        /// complete.
        #[arg(long, conflicts_with_all = ["aggregate_only", "list", "unfinished"])]
        force: bool,
        /// Run only shard I of N (runs whose index is I mod N), e.g. for a Slurm job array.
        #[arg(long)]
        shard: Option<String>,
        /// Runs at a time (1: one after the other, each using every core).
        #[arg(long, default_value_t = 1, value_parser = parse_jobs)]
        jobs: usize,
        /// Only the first N frames of each run (overrides the study file).
        #[arg(long, value_parser = parse_frame_count)]
        max_frames: Option<usize>,
        /// Run nothing; only aggregate the finished runs.
        #[arg(long, conflicts_with_all = ["shard", "jobs"])]
        aggregate_only: bool,
        /// Also copy every finished run's scores (marker, resolved scene, metrics.json per
        /// method; about 0.15 MB a run) into DIR/runs/, a folder that `--out DIR
        /// --aggregate-only` aggregates like the full one.
        #[arg(long, value_name = "DIR")]
        export_scores: Option<PathBuf>,
        /// Run nothing: list the runs (of --shard, if given) with whether each has finished in
        /// --out, and the unfinished ones' indices as a Slurm --array list.
        #[arg(long, conflicts_with_all = ["jobs", "aggregate_only", "export_scores"])]
        list: bool,
        /// Run nothing: print only the unfinished runs' indices, as a Slurm --array list (to
        /// resubmit just those: `--array=$(...)` with `SHARDS=<runs in the plan>`, see
        /// scenes/studies/slurm-array.sbatch); nothing on standard output when all have finished.
        #[arg(long, conflicts_with_all = ["jobs", "aggregate_only", "export_scores", "list"])]
        unfinished: bool,
    },
    /// Re-render the report of a scored folder; with several folders and --out, the
    /// cross-test report (Figures 13-16 over tests).
    Report {
        /// Scored folders (written by `validate`).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder of the cross-test report (needed with several folders).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace an existing output folder that shaketrack wrote (it holds
        /// `.shaketrack-output.json`), once the new one is complete. Without it an existing
        /// output is refused; a folder shaketrack did not write, or a path that is not a folder,
        /// is refused even with it.
        #[arg(long)]
        force: bool,
    },
}

/// `--method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// The article's algorithms (§3): Otsu, Sobel, Harris + quadratic sub-pixel, KLT; Canny +
    /// circular Hough.
    Article,
    /// The refined trackers (saddle-point corners, template tracking, ellipse fits).
    Refined,
}

/// `run --method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodsArg {
    /// The article's algorithms.
    Article,
    /// The refined trackers.
    Refined,
    /// Both, on the same frames.
    Both,
}

/// `--plane`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlaneArg {
    /// Each target moves in its plane Z = Z0 (the article, Eq. 8-9).
    Fixed,
    /// The roof moves as a rigid body in 6 DoF, solved from all its targets.
    Rigid,
}

/// `--time-offset-s`: finite, within an hour either way.
const TIME_OFFSET_S: Interval = Interval::closed(-3600.0, 3600.0, "s");

/// `--mce-r-percent`: a test's intensity in % of MCE_R (the article's tests span 10-100 %).
const MCE_R_PERCENT: Interval = Interval::above(0.0, 1000.0, "%");

/// A real number of the command line, checked finite and inside `interval`.
fn number_in(s: &str, interval: Interval) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    interval.check(v).map_err(|e| e.to_string())
}

/// An integer of the command line in `[min, max]`.
fn count_in(s: &str, min: u64, max: u64) -> Result<usize, String> {
    let v: u64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a whole number"))?;
    let v = check_count(v, min, max)?;
    usize::try_from(v).map_err(|_| format!("{v} does not fit this machine's integers"))
}

fn parse_time_offset_s(s: &str) -> Result<f64, String> {
    number_in(s, TIME_OFFSET_S)
}

fn parse_mce_r_percent(s: &str) -> Result<f64, String> {
    number_in(s, MCE_R_PERCENT)
}

/// `--max-frames`: at least one frame, at most [`MAX_FRAMES`].
fn parse_frame_count(s: &str) -> Result<usize, String> {
    count_in(s, 1, MAX_FRAMES as u64)
}

/// A frame number: below [`MAX_FRAMES`].
fn parse_frame_number(s: &str) -> Result<usize, String> {
    count_in(s, 0, MAX_FRAMES as u64 - 1)
}

/// `--vision-passes`: the truth's pipeline has three band-passes; one is §5.2's literal reading.
fn parse_vision_passes(s: &str) -> Result<usize, String> {
    count_in(s, 1, 3)
}

/// `--jobs`: runs at a time.
fn parse_jobs(s: &str) -> Result<usize, String> {
    count_in(s, 1, 1024)
}

/// `--fail-above-mm`: `MM` or `METHOD=MM`, MM finite and above 0.
fn parse_threshold(s: &str) -> Result<ThresholdSpec, String> {
    s.parse().map_err(|e| match e {
        // clap names the value already.
        shaketrack::validate::GateError::Spec { message, .. } => message,
        e => e.to_string(),
    })
}

/// The gate failed: the outputs are written; [`run`] prints the summary and exits with
/// [`GATE_FAILED_EXIT_CODE`].
#[derive(Debug)]
pub struct GateFailed {
    /// The reports with a failure.
    pub reports: Vec<GateReport>,
}

impl std::fmt::Display for GateFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let cases: usize = self.reports.iter().map(|r| r.failures).sum();
        write!(f, "the gate failed: {cases} cases")?;
        for r in &self.reports {
            write!(f, "\n{}", r.summary())?;
        }
        Ok(())
    }
}

impl std::error::Error for GateFailed {}

/// `Err(GateFailed)` when any of `reports` failed.
pub(crate) fn gate_result(reports: &[GateReport]) -> anyhow::Result<()> {
    let failed: Vec<GateReport> = reports.iter().filter(|r| !r.passed()).cloned().collect();
    if failed.is_empty() {
        Ok(())
    } else {
        Err(GateFailed { reports: failed }.into())
    }
}

/// Parses `A:B` (frames A to B-1), `A:` or `:B`.
fn parse_range(s: &str) -> Result<std::ops::Range<usize>, String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("{s:?}: expected START:END (END exclusive), START: or :END"))?;
    let num = |t: &str, default: usize| -> Result<usize, String> {
        if t.is_empty() {
            Ok(default)
        } else {
            t.parse()
                .map_err(|_| format!("{t:?} is not a frame number"))
        }
    };
    let (a, b) = (num(a, 0)?, num(b, usize::MAX)?);
    if b <= a {
        return Err(format!("{s:?}: the range is empty"));
    }
    Ok(a..b)
}

/// A progress bar (hidden when the environment variable `CI` is set).
pub fn progress_bar(len: usize, what: &str) -> indicatif::ProgressBar {
    let pb = if std::env::var_os("CI").is_some() {
        indicatif::ProgressBar::hidden()
    } else if len == 0 {
        indicatif::ProgressBar::new_spinner()
    } else {
        indicatif::ProgressBar::new(len as u64)
    };
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg:>12} [{bar:40}] {pos}/{len} ({per_sec}, eta {eta})",
        )
        .expect("template")
        .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// `shaketrack scene ...`.
#[derive(Debug, Subcommand)]
pub enum SceneCommand {
    /// Load, build and check a scene file and print what the nominal camera sees.
    Check {
        /// The scene file (TOML).
        file: PathBuf,
        /// Override the scene's seed (a study's seeds draw other synthetic inputs).
        #[arg(long)]
        seed: Option<u64>,
    },
}

fn plane_mode(p: PlaneArg) -> shaketrack::reconstruct::PlaneMode {
    match p {
        PlaneArg::Fixed => shaketrack::reconstruct::PlaneMode::Fixed,
        PlaneArg::Rigid => shaketrack::reconstruct::PlaneMode::Rigid,
    }
}

/// Parses the process arguments (exits with clap's message on bad usage).
pub fn parse() -> Cli {
    Cli::parse()
}

/// Runs a parsed command; errors go to stderr with their causes, and the exit code is 1; a
/// failed gate prints its summary on stderr and exits with [`GATE_FAILED_EXIT_CODE`].
pub fn run(cli: Cli) -> ExitCode {
    if let Err(e) = shaketrack::pipeline::output::install_signal_cleanup() {
        eprintln!(
            "warning: cannot catch SIGINT and SIGTERM ({e}): an interrupted run leaves its staging folder"
        );
    }
    let result = match cli.command {
        Command::Scene(SceneCommand::Check { file, seed }) => {
            scene::check(&file, seed).with_context(|| format!("scene check {}", file.display()))
        }
        Command::Simulate {
            scene,
            out,
            truth_only,
            max_frames,
            seed,
            force,
        } => simulate::simulate(&simulate::SimulateOptions {
            scene: &scene,
            out: &out,
            force,
            truth_only,
            max_frames,
            seed,
        })
        .with_context(|| format!("simulate {}", scene.display())),
        Command::Run {
            scene,
            out,
            method,
            plane,
            max_frames,
            seed,
            allow_missing,
            force,
            fail_above_mm,
        } => run::run(&run::RunArgs {
            scene: &scene,
            out: out.as_deref(),
            force,
            methods: match method {
                MethodsArg::Article => vec![shaketrack::track::Method::Article],
                MethodsArg::Refined => vec![shaketrack::track::Method::Refined],
                MethodsArg::Both => vec![
                    shaketrack::track::Method::Article,
                    shaketrack::track::Method::Refined,
                ],
            },
            plane: plane_mode(plane),
            max_frames,
            seed,
            allow_missing,
            fail_above_mm: &fail_above_mm,
        })
        .with_context(|| format!("run {}", scene.display())),
        Command::Track {
            frames,
            video,
            survey,
            out,
            method,
            plane,
            range,
            allow_missing,
            force,
            allow_gaps,
        } => track::run(&track::TrackArgs {
            force,
            frames: frames.as_deref(),
            video: video.as_deref(),
            survey: &survey,
            out: &out,
            method: match method {
                MethodArg::Article => shaketrack::track::Method::Article,
                MethodArg::Refined => shaketrack::track::Method::Refined,
            },
            plane: plane_mode(plane),
            range,
            allow_missing,
            allow_gaps,
        })
        .with_context(|| format!("track with survey {}", survey.display())),
        Command::Validate {
            track,
            truth,
            out,
            causal,
            reference_frame,
            time_offset_s,
            vision_passes,
            mce_r_percent,
            event,
            force,
            allow_mismatch,
            fail_above_mm,
        } => validate::validate(&validate::ValidateArgs {
            force,
            track: &track,
            truth: &truth,
            out: &out,
            causal,
            reference_frame,
            time_offset_s,
            vision_passes,
            mce_r_percent,
            event,
            allow_mismatch,
            fail_above_mm: &fail_above_mm,
        })
        .with_context(|| format!("validate {}", track.display())),
        Command::Study {
            file,
            out,
            shard,
            jobs,
            max_frames,
            aggregate_only,
            export_scores,
            list,
            unfinished,
            force,
        } => study::study(&study::StudyArgs {
            force,
            file: &file,
            out: out.as_deref(),
            shard: shard.as_deref(),
            jobs,
            max_frames,
            aggregate_only,
            export_scores: export_scores.as_deref(),
            list,
            unfinished,
        })
        .with_context(|| format!("study {}", file.display())),
        Command::Report { dirs, out, force } => {
            report::report(&dirs, out.as_deref(), force).context("report")
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.downcast_ref::<GateFailed>().is_some() => {
            let g = e.downcast_ref::<GateFailed>().expect("checked");
            eprintln!("{g}");
            ExitCode::from(GATE_FAILED_EXIT_CODE)
        }
        Err(e) => {
            // A staging folder named in a message is gone: name the path the user gave.
            let message = shaketrack::pipeline::output::user_facing(&format!("{e:#}"));
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}
