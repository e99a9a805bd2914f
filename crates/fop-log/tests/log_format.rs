//! The file format fopd writes (`fop_log::file`), checked against readers that are not ours
//! and against being cut anywhere:
//! - a finished file is valid MCAP for the `mcap` crate: its streaming reader gives every
//!   message in order, its summary reader finds the schemas, channels and statistics, and
//!   every message can be found through the chunk and message indexes, the way an indexed
//!   reader (Foxglove's) seeks;
//! - a file cut at any byte reads as a prefix of what was written, and a file as it stood
//!   right after a `sync` (what a SIGKILL leaves) gives back every message written before
//!   that sync, the chunk still being written included;
//! - such a cut file is still read by the `mcap` crate's streaming reader up to the chunk
//!   being written: every message of the chunks ended before the cut, in order, then an
//!   error (never a panic, never a message that was not written);
//! - [`fop_log::read_log_bytes`] reads a log in memory exactly as [`read_log`] reads it from
//!   a file.

use std::io::{Cursor, Seek, SeekFrom, Write};
use std::sync::{Arc, Mutex};

use fop_log::file::{LogFile, Topic};
use fop_log::{FileState, read_log, read_log_bytes};

/// An in-memory file that the test can look at while the log writes into it.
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

impl Shared {
    fn bytes(&self) -> Vec<u8> {
        self.0.lock().unwrap().get_ref().clone()
    }
}

/// One written message: topic, log time, payload.
type Msg = (Topic, u64, Vec<u8>);

/// A deterministic generator (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
}

/// A payload like the daemon's: JSON text that compresses, of varying length, now and then
/// one larger than an LZ4 block (64 KiB).
fn payload(rng: &mut Rng, k: usize) -> Vec<u8> {
    let len = if k % 97 == 50 {
        70_000 + (rng.next() % 20_000) as usize
    } else {
        100 + (rng.next() % 1500) as usize
    };
    let mut s = format!("{{\"id\":{k},\"v\":[");
    while s.len() < len {
        s += &format!("{:.6},", (rng.next() % 1_000_000) as f64 * 1e-6);
    }
    s += "0]}";
    s.into_bytes()
}

/// The file as it stood after a sync, with the number of messages written before it.
type Snapshot = (usize, Vec<u8>);

/// Writes `n` messages, syncing every few and ending a chunk now and then, and returns the
/// messages, the file as it stood after each sync and the finished file.
fn write_log(n: usize) -> (Vec<Msg>, Vec<Snapshot>, Vec<u8>) {
    let sink = Shared::default();
    let mut log = LogFile::create(sink.clone()).unwrap();
    let mut rng = Rng(0x00f0_0d26);
    let mut written = Vec::new();
    let mut snapshots = Vec::new();
    let t0 = 1_700_000_000_000_000_000u64;
    for k in 0..n {
        let topic = Topic::ALL[(rng.next() % 5) as usize];
        // Mostly increasing times, now and then one from the past (the fair queue may
        // serve an older request later): the message indexes must still be sorted.
        let t = if k % 13 == 7 {
            t0 + (k as u64).saturating_sub(5) * 1_000_000
        } else {
            t0 + k as u64 * 1_000_000
        };
        let data = payload(&mut rng, k);
        log.write(topic, t, &data).unwrap();
        written.push((topic, t, data));
        if rng.next().is_multiple_of(3) {
            log.sync().unwrap();
            snapshots.push((written.len(), sink.bytes()));
        }
        if k % 150 == 149 {
            log.end_chunk().unwrap();
            snapshots.push((written.len(), sink.bytes()));
        }
    }
    log.finish(Default::default()).unwrap();
    (written, snapshots, sink.bytes())
}

fn temp_file(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("fop-log-format-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{tag}.mcap"))
}

/// What our reader gets from `bytes`: the state, and per topic its payloads.
fn ours(bytes: &[u8], tag: &str) -> (FileState, Vec<Vec<Vec<u8>>>, u64) {
    let p = temp_file(tag);
    std::fs::write(&p, bytes).unwrap();
    let names: Vec<&str> = Topic::ALL.iter().map(|t| t.name()).collect();
    let r = read_log(&p, &names).unwrap();
    let _ = std::fs::remove_file(&p);
    let m = read_log_bytes(bytes, &names);
    assert_eq!(
        (m.state, &m.messages, m.recovered, m.offset, &m.problem),
        (r.state, &r.messages, r.recovered, r.offset, &r.problem),
        "{tag}: the same read in memory as from the file"
    );
    (r.state, r.messages, r.recovered)
}

fn per_topic(msgs: &[Msg]) -> Vec<Vec<Vec<u8>>> {
    Topic::ALL
        .iter()
        .map(|t| {
            msgs.iter()
                .filter(|m| m.0 == *t)
                .map(|m| m.2.clone())
                .collect()
        })
        .collect()
}

#[test]
fn a_finished_log_is_valid_mcap_for_the_mcap_crate_and_indexed_readers() {
    let (written, _, bytes) = write_log(600);
    // Ours.
    let (state, got, _) = ours(&bytes, "complete");
    assert_eq!(state, FileState::Complete);
    assert_eq!(got, per_topic(&written));

    // The mcap crate's streaming reader: every message, in order, on the right channel.
    let stream: Vec<mcap::Message> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .collect();
    assert_eq!(stream.len(), written.len());
    for (m, (topic, t, data)) in stream.iter().zip(&written) {
        assert_eq!(m.channel.topic, topic.name());
        assert_eq!(m.log_time, *t);
        assert_eq!(m.publish_time, *t);
        assert_eq!(&m.data[..], &data[..]);
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        assert_eq!(
            schema.name,
            fop_log::file::topic_schema(*topic).name,
            "{}",
            topic.name()
        );
    }

    // Its summary reader.
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let stats = summary.stats.as_ref().expect("statistics");
    assert_eq!(stats.message_count, written.len() as u64);
    assert_eq!(stats.channel_count, 5);
    assert_eq!(stats.schema_count, 5);
    assert_eq!(stats.chunk_count as usize, summary.chunk_indexes.len());
    assert!(
        summary.chunk_indexes.len() >= 4,
        "600 messages in several chunks"
    );
    for topic in Topic::ALL {
        let n = written.iter().filter(|m| m.0 == topic).count() as u64;
        let id = topic.channel_id();
        assert_eq!(
            stats.channel_message_counts.get(&id).copied().unwrap_or(0),
            n
        );
        assert_eq!(summary.channels[&id].topic, topic.name());
    }
    assert_eq!(
        stats.message_start_time,
        written.iter().map(|m| m.1).min().unwrap()
    );
    assert_eq!(
        stats.message_end_time,
        written.iter().map(|m| m.1).max().unwrap()
    );

    // Every message through the chunk and message indexes, as an indexed reader seeks.
    let mut found: Vec<(u64, Vec<u8>)> = Vec::new();
    for ci in &summary.chunk_indexes {
        let indexes = summary.read_message_indexes(&bytes, ci).unwrap();
        assert!(!indexes.is_empty());
        let in_chunk: Vec<mcap::Message> = summary
            .stream_chunk(&bytes, ci)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        let mut entries = 0;
        for (channel, list) in &indexes {
            assert!(
                list.windows(2).all(|w| w[0].log_time <= w[1].log_time),
                "message index of {} sorted by time",
                channel.topic
            );
            for e in list {
                assert!(e.log_time >= ci.message_start_time && e.log_time <= ci.message_end_time);
                let m = summary.seek_message(&bytes, ci, e).unwrap();
                assert_eq!(m.channel.id, channel.id);
                assert_eq!(m.log_time, e.log_time);
                found.push((m.log_time, m.data.to_vec()));
                entries += 1;
            }
        }
        assert_eq!(
            entries,
            in_chunk.len(),
            "every message of the chunk is indexed"
        );
    }
    let mut expect: Vec<(u64, Vec<u8>)> = written.iter().map(|m| (m.1, m.2.clone())).collect();
    found.sort();
    expect.sort();
    assert_eq!(found, expect);
}

#[test]
fn a_log_cut_right_after_a_sync_gives_back_everything_written_before_it() {
    let (written, snapshots, _) = write_log(400);
    assert!(snapshots.len() > 100);
    let mut recovered_any = false;
    for (i, (n, bytes)) in snapshots.iter().enumerate() {
        let (state, got, recovered) = ours(bytes, &format!("sync-{i}"));
        assert_eq!(state, FileState::CutOff, "snapshot {i}");
        assert_eq!(
            got,
            per_topic(&written[..*n]),
            "snapshot {i} after {n} messages"
        );
        recovered_any |= recovered > 0;
    }
    assert!(
        recovered_any,
        "some snapshots end inside the chunk being written"
    );
}

#[test]
fn a_log_cut_at_any_byte_reads_as_a_prefix() {
    let (written, _, bytes) = write_log(250);
    let all = per_topic(&written);
    let mut last = 0;
    let step = (bytes.len() / 1500).max(1);
    let cuts: Vec<usize> = (0..bytes.len()).step_by(step).collect();
    for (i, &cut) in cuts.iter().enumerate() {
        let (state, got, _) = ours(&bytes[..cut], &format!("cut-{i}"));
        assert_eq!(state, FileState::CutOff, "cut at {cut}");
        let mut total = 0;
        for (g, a) in got.iter().zip(&all) {
            assert!(a.starts_with(g), "cut at {cut}: not a prefix");
            total += g.len();
        }
        assert!(
            total >= last,
            "cut at {cut}: fewer messages than a shorter cut"
        );
        last = total;
    }
    // Short of its last byte, the file holds every message.
    let (state, got, _) = ours(&bytes[..bytes.len() - 1], "cut-last");
    assert_eq!(state, FileState::CutOff);
    assert_eq!(got, all);
}

#[test]
fn a_damaged_block_of_the_chunk_being_written_is_corruption() {
    let sink = Shared::default();
    let mut log = LogFile::create(sink.clone()).unwrap();
    let mut rng = Rng(7);
    for k in 0..50 {
        log.write(Topic::Request, k, &payload(&mut rng, k as usize))
            .unwrap();
        log.sync().unwrap();
    }
    let good = sink.bytes();
    let (state, got, recovered) = ours(&good, "open");
    assert_eq!(state, FileState::CutOff);
    assert_eq!(got[0].len(), 50);
    assert_eq!(recovered, 50);
    // Flip one bit in the middle of the blocks: the block checksum catches it.
    let mut bad = good.clone();
    let at = good.len() - good.len() / 4;
    bad[at] ^= 0x08;
    let (state, got, _) = ours(&bad, "open-bad");
    assert_eq!(state, FileState::Corrupt);
    assert!(got[0].is_empty(), "nothing of a damaged chunk is taken");
}

/// What the `mcap` crate's streaming reader gets from `bytes` before its first error (if
/// any): (topic, log time, payload) of each message, and whether it ended in an error.
fn mcap_stream(bytes: &[u8]) -> (Vec<(String, u64, Vec<u8>)>, bool) {
    let mut got = Vec::new();
    let stream = match mcap::MessageStream::new(bytes) {
        Ok(s) => s,
        Err(_) => return (got, true),
    };
    for m in stream {
        match m {
            Ok(m) => got.push((m.channel.topic.clone(), m.log_time, m.data.to_vec())),
            Err(_) => return (got, true),
        }
    }
    (got, false)
}

#[test]
fn a_log_cut_as_a_sigkill_leaves_it_reads_in_the_mcap_crate_up_to_the_open_chunk() {
    let (written, snapshots, _) = write_log(400);
    let as_stream = |msgs: &[Msg]| -> Vec<(String, u64, Vec<u8>)> {
        msgs.iter()
            .map(|(t, at, d)| (t.name().to_string(), *at, d.clone()))
            .collect()
    };
    // The messages of the chunks ended so far: those before the last `end_chunk` snapshot.
    let mut closed = 0;
    let mut saw_closed_chunks = false;
    for (i, (n, bytes)) in snapshots.iter().enumerate() {
        let is_end_chunk = n % 150 == 0 && snapshots.get(i + 1).is_none_or(|next| next.0 != *n);
        if is_end_chunk {
            closed = *n;
        }
        let (got, failed) = mcap_stream(bytes);
        assert!(
            failed,
            "snapshot {i}: a cut file has no footer, the reader says so"
        );
        assert_eq!(
            got,
            as_stream(&written[..closed]),
            "snapshot {i} ({n} written, {closed} in ended chunks): the mcap crate reads the \
             ended chunks, nothing of the open one"
        );
        saw_closed_chunks |= closed > 0;
        // Ours reads more: the open chunk's complete blocks too.
        let (_, ours_got, _) = ours(bytes, &format!("mcap-cut-{i}"));
        assert_eq!(ours_got, per_topic(&written[..*n]), "snapshot {i}");
    }
    assert!(saw_closed_chunks, "some snapshots follow an ended chunk");
}
