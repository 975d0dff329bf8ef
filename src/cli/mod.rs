//! Command-line parsing (clap derive) and dispatch. Each subcommand is a variant of [`Command`]
//! with its own argument struct and a `run_*` function; adding `simulate`, `track`, `validate`,
//! `run`, `study` or `report` is a new variant, a new struct and a new arm in [`run`].

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

mod scene;
mod simulate;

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
    /// records), the survey file a real user would have, and the rendered frames (a PNG folder
    /// or an MP4, per the scene's `[output]`).
    Simulate {
        /// The scene file (TOML).
        scene: PathBuf,
        /// The output folder (written atomically: nothing appears on error).
        #[arg(long)]
        out: PathBuf,
        /// Write only the truth, no survey and no frames.
        #[arg(long)]
        truth_only: bool,
        /// Simulate only the first N frames (truth and frames).
        #[arg(long)]
        max_frames: Option<usize>,
        /// Override the scene's seed.
        #[arg(long)]
        seed: Option<u64>,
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
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
