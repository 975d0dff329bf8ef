//! Command-line parsing (clap derive) and dispatch. Each subcommand is a variant of [`Command`]
//! with its own argument struct and a `run_*` function; adding `simulate`, `track`, `validate`,
//! `run`, `study` or `report` is a new variant, a new struct and a new arm in [`run`].

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

mod report;
mod scene;
mod simulate;
mod validate;

/// UAV vision-based earthquake displacement monitoring of buildings from reference targets,
/// with a simulator that knows the exact answer.
#[derive(Debug, Parser)]
#[command(name = "shaketrack", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Work with scene files.
    #[command(subcommand)]
    Scene(SceneCommand),
    /// Simulate a test: the exact truth (target, camera and table trajectories, accelerometer
    /// records) of a scene.
    Simulate {
        /// The scene file (TOML).
        scene: PathBuf,
        /// The output folder (written atomically: nothing appears on error).
        #[arg(long)]
        out: PathBuf,
        /// Write only the truth, no frames.
        #[arg(long)]
        truth_only: bool,
        /// Simulate only the first N frames.
        #[arg(long)]
        max_frames: Option<usize>,
        /// Override the scene's seed.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Score a `track` output against a truth folder (exact and accelerometer-derived as §5.1.1
    /// of the article) and write metrics (CSV, JSON), series and an HTML report.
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
        /// Forward-only (causal) filters instead of zero-phase.
        #[arg(long)]
        causal: bool,
        /// The reference frame of the displacements (default: summary.json's, else the first).
        #[arg(long)]
        reference_frame: Option<usize>,
        /// Seconds added to the vision time stamps before the accelerometer truth is sampled.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        time_offset_s: f64,
        /// Band-passes given to the vision series: 3 matches the truth's three (acceleration,
        /// velocity, displacement), 1 is the literal reading of §5.2.
        #[arg(long, default_value_t = 3)]
        vision_passes: usize,
        /// The test's intensity in % of MCE_R (default: from the truth's description).
        #[arg(long)]
        mce_r_percent: Option<f64>,
        /// The earthquake event, for Eq. (11)-(12) (default: from the truth's description).
        #[arg(long)]
        event: Option<String>,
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
    },
}

/// `shaketrack scene ...`.
#[derive(Debug, Subcommand)]
pub enum SceneCommand {
    /// Load, build and check a scene file and print what the nominal camera sees.
    Check {
        /// The scene file (TOML).
        file: PathBuf,
    },
}

/// Parses the process arguments (exits with clap's message on bad usage).
pub fn parse() -> Cli {
    Cli::parse()
}

/// Runs a parsed command; errors go to stderr with their causes, and the exit code is 1.
pub fn run(cli: Cli) -> ExitCode {
    let result = match cli.command {
        Command::Scene(SceneCommand::Check { file }) => {
            scene::check(&file).with_context(|| format!("scene check {}", file.display()))
        }
        Command::Simulate {
            scene,
            out,
            truth_only,
            max_frames,
            seed,
        } => simulate::simulate(&simulate::SimulateOptions {
            scene: &scene,
            out: &out,
            truth_only,
            max_frames,
            seed,
        })
        .with_context(|| format!("simulate {}", scene.display())),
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
        } => validate::validate(&validate::ValidateArgs {
            track: &track,
            truth: &truth,
            out: &out,
            causal,
            reference_frame,
            time_offset_s,
            vision_passes,
            mce_r_percent,
            event,
        })
        .with_context(|| format!("validate {}", track.display())),
        Command::Report { dirs, out } => report::report(&dirs, out.as_deref()).context("report"),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
