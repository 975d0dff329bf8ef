//! The `shaketrack` command. Parsing and wiring only: see `cli`.

mod cli;

fn main() -> std::process::ExitCode {
    cli::run(cli::parse())
}
