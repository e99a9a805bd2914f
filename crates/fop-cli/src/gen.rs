//! `fop gen`: random grasp scenes as problem JSON Lines (`fop_models::scene`).

use std::io::{BufWriter, Write};
use std::process::ExitCode;

use fop_models::{Hand, SceneGenerator};

use crate::common::{EXIT_FAILED, EXIT_INPUT, EXIT_OK, exit, flush, positive_f64, write_line};

/// Arguments of `fop gen`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Random seed; the same seed gives the same scenes everywhere.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Number of scenes.
    #[arg(long, default_value_t = 1)]
    pub count: usize,
    /// The hand (four_finger_palm is the paper's: M = 5 point contacts).
    #[arg(long, default_value = "four_finger_palm",
          value_parser = ["four_finger_palm", "three_finger_palm", "parallel_jaw"])]
    pub hand: String,
    /// Friction coefficient of every contact (default: the hand's, 0.5).
    #[arg(long, value_parser = positive_f64)]
    pub mu: Option<f64>,
    /// Write to this file instead of standard output.
    #[arg(long, short)]
    pub output: Option<String>,
}

/// Runs `fop gen`.
pub fn run(args: Args) -> ExitCode {
    let Some(mut hand) = Hand::from_name(&args.hand) else {
        eprintln!("fop gen: --hand: unknown hand `{}`", args.hand);
        return exit(EXIT_INPUT);
    };
    if let Some(mu) = args.mu {
        hand.mu = mu;
    }
    let sink: Box<dyn Write> = match &args.output {
        None => Box::new(std::io::stdout().lock()),
        Some(path) => match std::fs::File::create(path) {
            Ok(f) => Box::new(f),
            Err(e) => {
                eprintln!("fop gen: {path}: {e}");
                return exit(EXIT_FAILED);
            }
        },
    };
    let mut out = BufWriter::with_capacity(1 << 16, sink);
    for scene in SceneGenerator::with_hand(args.seed, hand).take(args.count) {
        if write_line(&mut out, &scene.to_file().to_json_line()).is_err() {
            return exit(EXIT_FAILED);
        }
    }
    if flush(&mut out).is_err() {
        return exit(EXIT_FAILED);
    }
    exit(EXIT_OK)
}
