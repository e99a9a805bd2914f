//! The MCAP log reader, replay and export on damaged and hostile logs. The first input byte
//! picks how the rest becomes a log and which export runs:
//! - bit 0 clear: the rest is the file as it is (a real log with mutations: lengths, CRCs,
//!   LZ4 frames, cuts anywhere);
//! - bit 0 set: the rest is a list of lines, each a message written with the log format's
//!   own writer (`fop_log::file::LogFile`), so that the CRCs are right and what is fuzzed is
//!   the records' content: `q`, `r`, `s`, `t`, `x` + text for a request, response, scene,
//!   transform or stats message, `S` a sync, `C` the end of a chunk, `K` the file cut here
//!   (as a SIGKILL leaves it: the chunk being written is recovered from its blocks).
//!
//! Bits 1–2 pick the export (CSV, JSON Lines, ROS 2 bag). The file is read by
//! `fop_log::read_log` and replayed with the export as `fop replay --export` does. Nothing
//! may panic; the reader's state must be consistent (a complete file has no problem, a file
//! that is not complete says where), and a replay that reads the file must export.
#![no_main]

use std::io::{Cursor, Seek, SeekFrom, Write};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use fop_log::export::{ExportFormat, Exporter};
use fop_log::file::{LogFile, Topic};
use fop_log::replay::{ReplayOptions, replay_files_with};
use fop_log::{FileState, TOPIC_REQUEST, TOPIC_RESPONSE, TOPIC_SCENE, TOPIC_STATS, TOPIC_TF};
use libfuzzer_sys::fuzz_target;

/// A directory of this process's own on a RAM file system (the export syncs its output).
fn work_dir() -> PathBuf {
    let base = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    let d = base.join(format!("fop-fuzz-log-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("a work directory");
    d
}

/// An in-memory file the fuzz target can look at while the log writes into it.
#[derive(Clone, Default)]
struct Shared(Arc<Mutex<Cursor<Vec<u8>>>>);

impl Write for Shared {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().write(b)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for Shared {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.0.lock().unwrap().seek(pos)
    }
}

/// The log the lines describe (see the module docs).
fn build_log(lines: &[u8]) -> Vec<u8> {
    let sink = Shared::default();
    let mut log = LogFile::create(sink.clone()).expect("in memory");
    let mut t = 1_700_000_000_000_000_000u64;
    let mut cut = false;
    for line in lines.split(|&b| b == b'\n') {
        let Some((&op, body)) = line.split_first() else {
            continue;
        };
        t += 1_000_000;
        let topic = match op {
            b'q' => Topic::Request,
            b'r' => Topic::Response,
            b's' => Topic::Scene,
            b't' => Topic::Transform,
            b'x' => Topic::Stats,
            b'S' => {
                log.sync().expect("in memory");
                continue;
            }
            b'C' => {
                log.end_chunk().expect("in memory");
                continue;
            }
            b'K' => {
                log.sync().expect("in memory");
                cut = true;
                break;
            }
            _ => continue,
        };
        log.write(topic, t, body).expect("in memory");
    }
    if !cut {
        log.finish(Default::default()).expect("in memory");
    }
    let bytes = sink.0.lock().unwrap().get_ref().clone();
    bytes
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let bytes = if mode & 1 == 0 {
        rest.to_vec()
    } else {
        build_log(rest)
    };
    let dir = work_dir();
    let log = dir.join("in.mcap");
    let out = dir.join(match (mode >> 1) % 3 {
        0 => "out.csv",
        1 => "out.jsonl",
        _ => "out-bag.mcap",
    });
    let format = match (mode >> 1) % 3 {
        0 => ExportFormat::Csv,
        1 => ExportFormat::Jsonl,
        _ => ExportFormat::Ros2,
    };
    let _ = std::fs::remove_file(&out);
    std::fs::write(&log, &bytes).expect("write the log");

    let topics = [
        TOPIC_REQUEST,
        TOPIC_RESPONSE,
        TOPIC_SCENE,
        TOPIC_TF,
        TOPIC_STATS,
    ];
    let read = fop_log::read_log(&log, &topics).expect("a file that exists can be read");
    match read.state {
        FileState::Complete => {
            assert!(read.offset.is_none() && read.problem.is_none() && read.recovered == 0);
        }
        _ => assert!(read.offset.is_some() && read.problem.is_some(), "{read:?}"),
    }
    assert!(read.offset.is_none_or(|o| o <= bytes.len() as u64));

    let inputs = [log.clone()];
    let mut exporter = Exporter::create(format, &out, &inputs, false).expect("a fresh output");
    match replay_files_with(&inputs, &ReplayOptions::default(), Some(&mut exporter)) {
        Ok(report) => {
            assert!(
                report.compared + report.protocol_only + report.unreplayable <= report.requests
            );
            assert_eq!(report.complete, read.state == FileState::Complete);
            exporter
                .finish()
                .expect("the export of a replayed log is written");
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
    let _ = std::fs::remove_file(&out);
});
