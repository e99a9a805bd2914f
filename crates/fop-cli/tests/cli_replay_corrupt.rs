//! Issue 13 failures 4 and 5: `fop replay` on damaged logs. A real log (written by the log
//! format's own writer, the one fopd uses, from real solves; see `common::log`) is damaged
//! 500 times, seeded: one-bit flips anywhere, truncations anywhere, and both. Each damaged
//! copy goes through the real `fop` binary. No run may end by a signal (a panic
//! abort or a failed allocation), no damaged file may pass as complete, a flip must be found
//! as corruption and a pure truncation as a cut.

mod common;

use std::path::{Path, PathBuf};

use common::code;

/// A small deterministic generator (xorshift64*), so the damage is the same every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Writes a real log with the log format's own writer (see `common::log`): the demo hand
/// and 400 solves with poses (so the Foxglove topics are in it too), in several chunks.
fn real_log(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("demo.mcap");
    common::log::write_log(&path, 400);
    path
}

fn replay(path: &Path) -> (i32, serde_json::Value, String) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_fop"))
        .args(["replay", "--json"])
        .arg(path)
        .output()
        .unwrap();
    let c = code(&o); // panics if the process died by a signal
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    let json = serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null);
    (c, json, err)
}

#[test]
fn five_hundred_damaged_logs_never_crash_replay_and_never_pass_as_clean() {
    let dir = std::env::temp_dir().join(format!("fop-replay-corrupt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let good_path = real_log(&dir.join("log"));
    let good = std::fs::read(&good_path).unwrap();
    eprintln!("real log: {} bytes", good.len());

    let (c, json, err) = replay(&good_path);
    assert_eq!(c, 0, "the undamaged log replays clean: {err}");
    assert_eq!(json["file_states"][0]["state"], "complete");

    let mut rng = Rng(0x5eed_0f13_2026_0001);
    let work = dir.join("damaged.mcap");
    let (mut flips, mut cuts, mut both) = (0, 0, 0);
    for trial in 0..500 {
        let mut bytes = good.clone();
        let kind = trial % 3;
        let mut what = String::new();
        if kind != 1 {
            let at = rng.below(bytes.len());
            let bit = rng.below(8);
            bytes[at] ^= 1 << bit;
            what += &format!("flip bit {bit} of byte {at} ");
        }
        if kind != 0 {
            let len = rng.below(bytes.len());
            bytes.truncate(len);
            what += &format!("truncate to {len} bytes");
        }
        std::fs::write(&work, &bytes).unwrap();
        let (c, json, err) = replay(&work);
        let state = json["file_states"][0]["state"].as_str().unwrap_or("");
        assert_ne!(c, 0, "trial {trial} ({what}) passed as clean");
        match kind {
            0 => {
                flips += 1;
                assert_eq!(c, 4, "trial {trial} ({what}): exit {c}, {state} {err}");
                assert_eq!(state, "corrupt", "trial {trial} ({what})");
                assert!(json["file_states"][0]["offset"].is_u64(), "trial {trial}");
            }
            1 => {
                cuts += 1;
                assert_eq!(c, 3, "trial {trial} ({what}): exit {c}, {state} {err}");
                assert_eq!(state, "cut_off", "trial {trial} ({what})");
            }
            _ => {
                both += 1;
                // A flip before the cut is corruption; a flip in the part cut away leaves a
                // clean cut.
                assert!(c == 3 || c == 4, "trial {trial} ({what}): exit {c} {err}");
            }
        }
    }
    eprintln!("{flips} flips, {cuts} truncations, {both} flips then truncations: no crash");

    // The case: a length field with its top bits set (a 4.6 EB allocation before).
    let mut bytes = good.clone();
    // The first record after the magic is the header; its length is bytes 9..17.
    bytes[16] ^= 0x40;
    std::fs::write(&work, &bytes).unwrap();
    let (c, _, err) = replay(&work);
    assert_eq!(c, 4, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
