//! `fop gen`: random grasp scenes as problem JSON Lines (`fop_models::scene`).
//!
//! `-o FILE` writes a temporary file beside FILE and renames it over FILE only once every
//! scene is written, and refuses to replace an fopd log unless `--force` is given (see
//! `fop_log::output`): a failed or interrupted run leaves FILE as it was.

use std::io::{BufWriter, Write};
use std::process::ExitCode;

use fop_log::output::{AtomicFile, check_output};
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
    /// Write to this file instead of standard output (replaced only once complete).
    #[arg(long, short)]
    pub output: Option<String>,
    /// Let --output replace an fopd log.
    #[arg(long)]
    pub force: bool,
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
    let Some(path) = &args.output else {
        let mut out = BufWriter::with_capacity(1 << 16, std::io::stdout().lock());
        return match write_scenes(&args, hand, &mut out) {
            Ok(()) => exit(EXIT_OK),
            Err(()) => exit(EXIT_FAILED),
        };
    };
    let path = std::path::Path::new(path);
    let (guard, file) =
        match check_output(path, &[], args.force).and_then(|()| AtomicFile::create(path)) {
            Ok(x) => x,
            Err(e) => {
                eprintln!("fop gen: --output: {e}");
                return exit(EXIT_INPUT);
            }
        };
    let mut out = BufWriter::with_capacity(1 << 16, file);
    if write_scenes(&args, hand, &mut out).is_err() {
        return exit(EXIT_FAILED);
    }
    let synced = out
        .into_inner()
        .map_err(|e| e.into_error())
        .and_then(|f| f.sync_all());
    if let Err(e) = synced {
        eprintln!("fop gen: {}: {e}", path.display());
        return exit(EXIT_FAILED);
    }
    if let Err(e) = guard.commit() {
        eprintln!("fop gen: {e}");
        return exit(EXIT_FAILED);
    }
    exit(EXIT_OK)
}

/// Writes the scenes and flushes (`Err`: the message has been printed).
fn write_scenes(args: &Args, hand: Hand, out: &mut impl Write) -> Result<(), ()> {
    for scene in SceneGenerator::with_hand(args.seed, hand).take(args.count) {
        write_line(out, &scene.to_file().to_json_line())?;
    }
    flush(out)
}
