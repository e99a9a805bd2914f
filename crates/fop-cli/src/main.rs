//! `fop`: solve, check and generate grasp force optimization problems.
//!
//! One module per subcommand; each exposes `Args` (clap) and `run(Args) -> ExitCode`. To add
//! a subcommand: a module, one [`Command`] variant, one match arm in `main`.
//!
//! Exit codes (all subcommands): 0 everything solved (infeasible is a valid answer) or
//! agreed; 1 some problem errored (or, for `check`, disagreed with its reference); 2 the
//! input could not be read or parsed (or the command line was invalid). `replay` adds 3 (a
//! log is cut off or still being written) and 4 (a log is corrupt); see `replay.rs`.

mod check;
mod closure;
mod common;
// `gen` is a reserved word in edition 2024; the file keeps the subcommand's name.
#[path = "gen.rs"]
mod generate;
mod replay;
mod solve;
mod worst_case;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Certified grasp force optimization (Boyd & Wegbreit, IEEE T-RO 2007).
#[derive(Parser, Debug)]
#[command(name = "fop", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
enum Command {
    /// Solve problems (JSON or JSON Lines), one JSON result line per problem.
    Solve(solve::Args),
    /// Solve corpus files and compare every line with its reference.
    Check(check::Args),
    /// Write random grasp scenes as problem JSON Lines.
    Gen(generate::Args),
    /// Re-solve every request of an fopd MCAP log and report differences.
    Replay(replay::Args),
    /// Force closure and the closure measure G of each problem's contacts.
    Closure(closure::Args),
    /// Worst case of each problem over its wrench box (64 vertices + centre).
    WorstCase(worst_case::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Solve(args) => solve::run(args),
        Command::Check(args) => check::run(args),
        Command::Gen(args) => generate::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Closure(args) => closure::run(args),
        Command::WorstCase(args) => worst_case::run(args),
    }
}
