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
//! Bits 1–2 pick the export (CSV, JSON Lines, ROS 2 bag). The log is read in memory by
//! `fop_log::read_log_bytes` (what `fop_log::read_log` does once it has the file's bytes; no
//! file is written for it, which keeps the target fast) and replayed with the export as
//! `fop replay --export` does; only an export with something to export writes a file. Nothing
//! may panic; the reader's state must be consistent (a complete file has no problem, a file
//! that is not complete says where), reading two topics gives what reading all gives for
//! them, and a replay that reads the file must export.
#![no_main]

use std::io::{Cursor, Seek, SeekFrom, Write};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use fop_log::export::{ExportFormat, Exporter};
use fop_log::file::{LogFile, Topic};
use fop_log::replay::{ReplayOptions, replay_reads_with};
use fop_log::{
    FileState, TOPIC_REQUEST, TOPIC_RESPONSE, TOPIC_SCENE, TOPIC_STATS, TOPIC_TF, read_log_bytes,
};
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
    // Every topic once, for the reader's own invariants.
    let topics = [
        TOPIC_REQUEST,
        TOPIC_RESPONSE,
        TOPIC_SCENE,
        TOPIC_TF,
        TOPIC_STATS,
    ];
    let all = read_log_bytes(&bytes, &topics);
    match all.state {
        FileState::Complete => {
            assert!(all.offset.is_none() && all.problem.is_none() && all.recovered == 0);
        }
        FileState::InProgress => panic!("a log in memory has no writer"),
        _ => assert!(all.offset.is_some() && all.problem.is_some(), "{all:?}"),
    }
    assert!(all.offset.is_none_or(|o| o <= bytes.len() as u64));

    // The replay reads the file again, for its two topics, as `fop replay` does.
    let read = read_log_bytes(&bytes, &[TOPIC_REQUEST, TOPIC_RESPONSE]);
    assert_eq!(read.state, all.state);
    assert_eq!(read.messages[0], all.messages[0]);
    assert_eq!(read.messages[1], all.messages[1]);
    let path = PathBuf::from("fuzz.mcap");
    let mut exporter = None;
    if !read.messages[0].is_empty() {
        // An export only when there is something to export (it writes a file).
        let (format, name) = match (mode >> 1) % 3 {
            0 => (ExportFormat::Csv, "out.csv"),
            1 => (ExportFormat::Jsonl, "out.jsonl"),
            _ => (ExportFormat::Ros2, "out-bag.mcap"),
        };
        let out = work_dir().join(name);
        let _ = std::fs::remove_file(&out);
        exporter = Some((
            Exporter::create(format, &out, std::slice::from_ref(&path), false)
                .expect("a fresh output"),
            out,
        ));
    }
    let complete = read.state == FileState::Complete;
    let result = replay_reads_with(
        [Ok((path, read))],
        &ReplayOptions::default(),
        exporter.as_mut().map(|(x, _)| x),
    );
    match result {
        Ok(report) => {
            assert!(
                report.compared + report.protocol_only + report.unreplayable <= report.requests
            );
            assert_eq!(report.complete, complete);
            if let Some((x, out)) = exporter {
                x.finish().expect("the export of a replayed log is written");
                let _ = std::fs::remove_file(&out);
            }
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
});
