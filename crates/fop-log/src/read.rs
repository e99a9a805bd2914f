//! Reading fopd MCAP logs, trusting nothing in the file.
//!
//! The reader walks the records of the file itself (the layout is in the MCAP
//! specification) so that it knows the byte offset of every problem, and checks everything
//! the fopd writer puts in: the magic at both ends, every record length against the bytes
//! that are there, every chunk's CRC over its decompressed records (and the LZ4 or zstd
//! frame's own checks), the data section CRC and the summary section CRC. No length read from the file
//! decides an allocation: records are slices of the file as read, and a chunk is
//! decompressed into a buffer that grows with the bytes actually produced, up to
//! [`MAX_CHUNK_BYTES`].
//!
//! A file ends up in one of four states ([`FileState`]):
//! - **complete**: the writer finished it, and every check passed;
//! - **in progress**: a live fopd still holds its lock; read up to what it has written so
//!   far (as a cut-off file);
//! - **cut off**: it ends early (a crash or a full disk), and what is there is intact; read
//!   up to the cut, including the complete blocks of the chunk that was being written
//!   ([`LogRead::recovered`] messages; see below);
//! - **corrupt**: a check failed at [`LogRead::offset`]; read up to the last intact chunk
//!   before it.
//!
//! A file that ends with the MCAP magic claims to be finished, so in such a file a record
//! that runs past the end is corruption, not a cut.
//!
//! ## The chunk being written
//!
//! fopd writes each chunk into the file as it grows (`crate::file`): a placeholder header,
//! then an LZ4 frame whose blocks carry their own checksum, one block per hand-over to the
//! OS. A file that ends inside a chunk (the daemon was killed, or the disk filled) has no
//! chunk CRC for it yet, so the reader recovers what each block's checksum vouches for:
//! it walks the frame's block structure, decompresses only the complete blocks (liblz4
//! checks each block's checksum), and takes the complete records in them. A chunk frame
//! without block checksums (written before fopd wrote them), or one whose frame header is
//! itself cut, gives nothing. A block that fails its checksum makes the file corrupt, as any
//! other failed check does.

use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

use crate::LogError;

/// The MCAP magic, at the start and the end of a file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Largest decompressed chunk the reader accepts (fopd writes chunks of about 1 MiB).
pub const MAX_CHUNK_BYTES: u64 = 64 * 1024 * 1024;

/// What a log file turned out to be.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FileState {
    /// Finished by the writer; every CRC and length checked.
    Complete,
    /// Still being written by a running fopd (its lock is held).
    InProgress,
    /// Ends early; everything before the cut is intact.
    CutOff,
    /// A check failed at `offset`.
    Corrupt,
}

impl FileState {
    /// `complete`, `in progress`, `cut off`, `corrupt`.
    pub fn describe(self) -> &'static str {
        match self {
            FileState::Complete => "complete",
            FileState::InProgress => "in progress",
            FileState::CutOff => "cut off",
            FileState::Corrupt => "corrupt",
        }
    }
}

/// The messages of the requested topics and what the file turned out to be.
#[derive(Debug)]
pub struct LogRead {
    /// The file's state.
    pub state: FileState,
    /// For each requested topic, its messages in file order (only from intact chunks).
    pub messages: Vec<Vec<Vec<u8>>>,
    /// Log time of the last message read (ns since the Unix epoch), if any.
    pub last_good_ns: Option<u64>,
    /// Byte offset of the problem (the cut or the corruption); `None` if complete.
    pub offset: Option<u64>,
    /// What the problem is; `None` if complete.
    pub problem: Option<String>,
    /// Messages (of every topic) recovered from the chunk the file ends inside; 0 if the
    /// file ends between chunks or is complete.
    pub recovered: u64,
}

/// A structural problem at an offset; `cut` means the file just ends there.
struct Problem {
    offset: u64,
    what: String,
    cut: bool,
}

fn corrupt(offset: usize, what: impl Into<String>) -> Problem {
    Problem {
        offset: offset as u64,
        what: what.into(),
        cut: false,
    }
}

fn cut(offset: usize, what: impl Into<String>) -> Problem {
    Problem {
        offset: offset as u64,
        what: what.into(),
        cut: true,
    }
}

fn u16_at(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(b.get(at..at + 2)?.try_into().ok()?))
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

/// A length-prefixed (u32) string at `at`; returns it and the offset after it.
fn str_at(b: &[u8], at: usize) -> Option<(&str, usize)> {
    let n = u32_at(b, at)? as usize;
    let start = at + 4;
    let end = start.checked_add(n)?;
    let s = std::str::from_utf8(b.get(start..end)?).ok()?;
    Some((s, end))
}

struct Walker<'a> {
    wanted: &'a [&'a str],
    /// Channel id → index into `wanted` (None: a channel we do not collect).
    channels: HashMap<u16, Option<usize>>,
    messages: Vec<Vec<Vec<u8>>>,
    last_good_ns: Option<u64>,
    recovered: u64,
}

impl Walker<'_> {
    fn channel(&mut self, body: &[u8]) -> Option<()> {
        let id = u16_at(body, 0)?;
        let _schema = u16_at(body, 2)?;
        let (topic, _) = str_at(body, 4)?;
        let idx = self.wanted.iter().position(|t| *t == topic);
        self.channels.insert(id, idx);
        Some(())
    }

    /// Parses a message record; returns (topic index, log time, data) or `Err` if malformed.
    fn message<'b>(&self, body: &'b [u8]) -> Result<(Option<usize>, u64, &'b [u8]), String> {
        let (Some(ch), Some(t)) = (u16_at(body, 0), u64_at(body, 6)) else {
            return Err("message record too short".into());
        };
        let Some(&idx) = self.channels.get(&ch) else {
            return Err(format!("message on unknown channel {ch}"));
        };
        Ok((idx, t, &body[22..]))
    }

    /// Checks and decompresses a chunk, then walks its records. Messages are collected only
    /// if the whole chunk is intact.
    fn chunk(&mut self, body: &[u8], at: usize) -> Result<(), Problem> {
        let bad = |what: String| corrupt(at, what);
        let (Some(size), Some(crc)) = (u64_at(body, 16), u32_at(body, 24)) else {
            return Err(bad("chunk header too short".into()));
        };
        let Some((compression, after)) = str_at(body, 28) else {
            return Err(bad("chunk compression field runs past the chunk".into()));
        };
        let Some(compressed_size) = u64_at(body, after) else {
            return Err(bad("chunk header too short".into()));
        };
        let records = &body[after + 8..];
        if compressed_size != records.len() as u64 {
            return Err(bad(format!(
                "chunk says {compressed_size} compressed bytes, the record holds {}",
                records.len()
            )));
        }
        if size > MAX_CHUNK_BYTES {
            return Err(bad(format!(
                "chunk claims {size} decompressed bytes (limit {MAX_CHUNK_BYTES})"
            )));
        }
        if crc == 0 {
            return Err(bad("chunk has no CRC (fopd always writes one)".into()));
        }
        let owned;
        let data: &[u8] = match compression {
            "" => records,
            "lz4" => {
                let mut out = Vec::new();
                let dec =
                    lz4::Decoder::new(records).map_err(|e| bad(format!("chunk LZ4 frame: {e}")))?;
                dec.take(size + 1)
                    .read_to_end(&mut out)
                    .map_err(|e| bad(format!("chunk LZ4 data: {e}")))?;
                owned = out;
                &owned
            }
            "zstd" => {
                let mut out = Vec::new();
                let dec = zstd::stream::read::Decoder::with_buffer(records)
                    .map_err(|e| bad(format!("chunk zstd frame: {e}")))?;
                dec.take(size + 1)
                    .read_to_end(&mut out)
                    .map_err(|e| bad(format!("chunk zstd data: {e}")))?;
                owned = out;
                &owned
            }
            other => {
                return Err(bad(format!(
                    "chunk compression {other:?} is not lz4, zstd or none"
                )));
            }
        };
        if data.len() as u64 != size {
            return Err(bad(format!(
                "chunk decompressed to {} bytes, its header says {size}",
                data.len()
            )));
        }
        let got = crc32fast::hash(data);
        if got != crc {
            return Err(bad(format!(
                "chunk CRC mismatch (stored {crc:#010x}, computed {got:#010x})"
            )));
        }
        // Intact: walk the records inside.
        self.chunk_records(data, at, false).map(|_| ())
    }

    /// Walks the records of a decompressed chunk and collects its messages, all or none.
    /// With `partial` (the chunk being written, see [`Self::cut_chunk`]) the data may end
    /// inside a record, which is then left out; otherwise that is corruption. Returns the
    /// number of messages (of any topic) in the records.
    fn chunk_records(&mut self, data: &[u8], at: usize, partial: bool) -> Result<u64, Problem> {
        let bad = |what: String| corrupt(at, what);
        let mut found: Vec<(usize, &[u8])> = Vec::new();
        let mut last_ns = self.last_good_ns;
        let mut n = 0;
        let mut p = 0;
        while p < data.len() {
            let (Some(&op), Some(len)) = (data.get(p), u64_at(data, p + 1)) else {
                if partial {
                    break;
                }
                return Err(bad("record header cut inside the chunk".into()));
            };
            let Some(end) = (p as u64 + 9)
                .checked_add(len)
                .filter(|&e| e <= data.len() as u64)
            else {
                if partial {
                    break;
                }
                return Err(bad("record runs past the end of its chunk".into()));
            };
            let end = end as usize;
            let rec = &data[p + 9..end];
            match op {
                0x03 => {}
                0x04 => self
                    .channel(rec)
                    .ok_or_else(|| bad("malformed channel record in chunk".into()))?,
                0x05 => {
                    let (idx, t, payload) = self.message(rec).map_err(bad)?;
                    last_ns = Some(last_ns.map_or(t, |x| x.max(t)));
                    n += 1;
                    if let Some(i) = idx {
                        found.push((i, payload));
                    }
                }
                other => return Err(bad(format!("record opcode {other:#04x} inside a chunk"))),
            }
            p = end;
        }
        self.last_good_ns = last_ns;
        for (i, payload) in found {
            self.messages[i].push(payload.to_vec());
        }
        Ok(n)
    }

    /// The chunk the file ends inside (`body`: what is there of the record after its opcode
    /// and length, at file offset `at`): recovers the messages of its complete, checksummed
    /// LZ4 blocks (see the module docs). Returns how many it recovered.
    fn cut_chunk(&mut self, body: &[u8], at: usize) -> Result<u64, Problem> {
        let Some((compression, after)) = str_at(body, 28) else {
            return Ok(0);
        };
        let Some(records_len) = u64_at(body, after) else {
            return Ok(0);
        };
        if compression != "lz4" {
            return Ok(0);
        }
        let frame = &body[after + 8..];
        let frame = &frame[..frame
            .len()
            .min(usize::try_from(records_len).unwrap_or(usize::MAX))];
        let complete = match lz4_complete_blocks(frame) {
            Ok(Some(n)) => n,
            Ok(None) => return Ok(0),
            Err(what) => return Err(corrupt(at, format!("chunk being written: {what}"))),
        };
        let mut out = Vec::new();
        let dec = lz4::Decoder::new(&frame[..complete])
            .map_err(|e| corrupt(at, format!("chunk being written: LZ4 frame: {e}")))?;
        dec.take(MAX_CHUNK_BYTES + 1)
            .read_to_end(&mut out)
            .map_err(|e| corrupt(at, format!("chunk being written: LZ4 block: {e}")))?;
        if out.len() as u64 > MAX_CHUNK_BYTES {
            return Err(corrupt(
                at,
                format!("chunk being written holds more than {MAX_CHUNK_BYTES} bytes"),
            ));
        }
        let n = self.chunk_records(&out, at, true)?;
        self.recovered += n;
        Ok(n)
    }

    /// Walks the whole file; `Ok` only if it is complete.
    fn walk(&mut self, data: &[u8]) -> Result<(), Problem> {
        let n = data.len();
        let claims_finished = n > MAGIC.len() && data.ends_with(MAGIC);
        let ends = |at: usize, what: String| {
            if claims_finished {
                corrupt(at, format!("{what}, yet the file ends with the MCAP magic"))
            } else {
                cut(at, what)
            }
        };
        if n < MAGIC.len() {
            return Err(if MAGIC.starts_with(data) {
                cut(0, "the file ends inside the MCAP magic")
            } else {
                corrupt(0, "not an MCAP file (bad magic)")
            });
        }
        if &data[..8] != MAGIC {
            return Err(corrupt(0, "not an MCAP file (bad magic)"));
        }
        let mut pos = 8;
        let mut data_end: Option<usize> = None;
        loop {
            if pos == n {
                return Err(ends(pos, "the file ends before its footer".into()));
            }
            if n - pos < 9 {
                return Err(ends(pos, "the file ends inside a record header".into()));
            }
            let op = data[pos];
            let len = u64_at(data, pos + 1).expect("9 bytes are there");
            let Some(end) = (pos as u64 + 9)
                .checked_add(len)
                .filter(|&e| e <= n as u64)
                .map(|e| e as usize)
            else {
                if op == 0x06 && !claims_finished {
                    let n = self.cut_chunk(&data[pos + 9..], pos)?;
                    return Err(cut(
                        pos,
                        format!(
                            "the file ends inside the chunk at byte {pos} (the one being written); {n} messages recovered from its complete blocks"
                        ),
                    ));
                }
                return Err(ends(
                    pos,
                    format!("record {op:#04x} of {len} bytes runs past the end of the file"),
                ));
            };
            let body = &data[pos + 9..end];
            let in_summary = data_end.is_some();
            match op {
                0x01 if pos == 8 => {}
                0x01 => return Err(corrupt(pos, "a second header record")),
                _ if pos == 8 => return Err(corrupt(pos, "the first record is not the header")),
                0x05 | 0x06 if in_summary => {
                    return Err(corrupt(pos, "message data in the summary section"));
                }
                0x04 => self
                    .channel(body)
                    .ok_or_else(|| corrupt(pos, "malformed channel record"))?,
                0x05 => {
                    let (idx, t, payload) = self.message(body).map_err(|e| corrupt(pos, e))?;
                    self.last_good_ns = Some(self.last_good_ns.map_or(t, |x| x.max(t)));
                    if let Some(i) = idx {
                        self.messages[i].push(payload.to_vec());
                    }
                }
                0x06 => self.chunk(body, pos)?,
                0x03 | 0x07 | 0x08 | 0x09 | 0x0A | 0x0B | 0x0C | 0x0D | 0x0E => {}
                0x0F => {
                    if in_summary {
                        return Err(corrupt(pos, "a second data end record"));
                    }
                    let Some(stored) = u32_at(body, 0) else {
                        return Err(corrupt(pos, "data end record too short"));
                    };
                    let got = crc32fast::hash(&data[..pos]);
                    if stored == 0 || stored != got {
                        return Err(corrupt(
                            pos,
                            format!(
                                "data section CRC mismatch over bytes 0..{pos} (stored {stored:#010x}, computed {got:#010x})"
                            ),
                        ));
                    }
                    data_end = Some(end);
                }
                0x02 => {
                    let Some(summary_floor) = data_end else {
                        return Err(corrupt(pos, "footer before the data end record"));
                    };
                    let (Some(start), Some(stored)) = (u64_at(body, 0), u32_at(body, 16)) else {
                        return Err(corrupt(pos, "footer record too short"));
                    };
                    if body.len() != 20 {
                        return Err(corrupt(pos, "footer record has the wrong length"));
                    }
                    let start = if start == 0 { pos as u64 } else { start };
                    if start < summary_floor as u64 || start > pos as u64 {
                        return Err(corrupt(pos, "footer points outside the summary section"));
                    }
                    let got = crc32fast::hash(&data[start as usize..pos + 9 + 16]);
                    if stored == 0 || stored != got {
                        return Err(corrupt(
                            pos,
                            format!(
                                "summary CRC mismatch (stored {stored:#010x}, computed {got:#010x})"
                            ),
                        ));
                    }
                    let rest = &data[end..];
                    if rest.len() < MAGIC.len() {
                        return Err(if MAGIC.starts_with(rest) {
                            cut(end, "the file ends inside the closing MCAP magic")
                        } else {
                            corrupt(end, "bad closing MCAP magic")
                        });
                    }
                    if &rest[..8] != MAGIC {
                        return Err(corrupt(end, "bad closing MCAP magic"));
                    }
                    if rest.len() > 8 {
                        return Err(corrupt(end + 8, "bytes after the closing MCAP magic"));
                    }
                    return Ok(());
                }
                other => return Err(corrupt(pos, format!("unknown record opcode {other:#04x}"))),
            }
            pos = end;
        }
    }
}

/// Largest LZ4 block the frame's block-size field allows, by its id (4..=7).
fn lz4_max_block(id: u8) -> Option<usize> {
    match id {
        4 => Some(64 << 10),
        5 => Some(256 << 10),
        6 => Some(1 << 20),
        7 => Some(4 << 20),
        _ => None,
    }
}

/// The length of the prefix of an LZ4 frame that holds its header and every complete block
/// (not the end mark): `Ok(None)` if the frame header itself is not all there or the frame
/// has no block checksums, `Err` if it is malformed or a block is larger than the frame
/// allows.
fn lz4_complete_blocks(frame: &[u8]) -> Result<Option<usize>, String> {
    const LZ4_MAGIC: [u8; 4] = [0x04, 0x22, 0x4D, 0x18];
    let have = frame.len().min(4);
    if frame[..have] != LZ4_MAGIC[..have] {
        return Err("not an LZ4 frame".into());
    }
    let (Some(&flg), Some(&bd)) = (frame.get(4), frame.get(5)) else {
        return Ok(None);
    };
    if flg >> 6 != 1 || flg & 0x02 != 0 || bd & 0x8F != 0 {
        return Err("bad LZ4 frame descriptor".into());
    }
    if flg & 0x10 == 0 {
        // Nothing vouches for a block (a log from before fopd wrote block checksums).
        return Ok(None);
    }
    let max_block = lz4_max_block(bd >> 4).ok_or("bad LZ4 block size")?;
    let mut p = 6 + if flg & 0x08 != 0 { 8 } else { 0 } + if flg & 0x01 != 0 { 4 } else { 0 } + 1;
    if frame.len() < p {
        return Ok(None);
    }
    while let Some(size) = u32_at(frame, p) {
        if size == 0 {
            break; // the end mark: the frame is complete
        }
        let len = (size & 0x7FFF_FFFF) as usize;
        if len > max_block {
            return Err(format!(
                "LZ4 block of {len} bytes (the frame allows {max_block})"
            ));
        }
        let end = p + 4 + len + 4;
        if end > frame.len() {
            break;
        }
        p = end;
    }
    Ok(Some(p))
}

/// True if a live process holds the writer's lock on the file.
fn locked_by_writer(path: &Path) -> bool {
    use std::os::fd::AsRawFd;
    let Ok(f) = std::fs::File::open(path) else {
        return false;
    };
    // SAFETY: flock on a descriptor we own; the shared lock, if we get it, is released when
    // `f` is closed.
    let r = unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_SH | libc::LOCK_NB) };
    r != 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::EWOULDBLOCK)
}

/// Reads the messages of `topics` from an fopd log and says what state the file is in.
/// `Err` only if the file cannot be read at all.
pub fn read_log(path: &Path, topics: &[&str]) -> Result<LogRead, LogError> {
    let in_progress = locked_by_writer(path);
    let data = std::fs::read(path).map_err(|source| LogError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(read_bytes(&data, topics, in_progress))
}

/// [`read_log`] of a log already in memory (its state is never `in progress`: no file, no
/// lock to look at).
pub fn read_log_bytes(data: &[u8], topics: &[&str]) -> LogRead {
    read_bytes(data, topics, false)
}

fn read_bytes(data: &[u8], topics: &[&str], in_progress: bool) -> LogRead {
    let mut w = Walker {
        wanted: topics,
        channels: HashMap::new(),
        messages: vec![Vec::new(); topics.len()],
        last_good_ns: None,
        recovered: 0,
    };
    let r = w.walk(data);
    let (state, offset, problem) = match r {
        Ok(()) => (FileState::Complete, None, None),
        Err(p) if p.cut && in_progress => (FileState::InProgress, Some(p.offset), Some(p.what)),
        Err(p) if p.cut => (FileState::CutOff, Some(p.offset), Some(p.what)),
        Err(p) => (FileState::Corrupt, Some(p.offset), Some(p.what)),
    };
    LogRead {
        state,
        messages: w.messages,
        last_good_ns: w.last_good_ns,
        offset,
        problem,
        recovered: w.recovered,
    }
}

/// How much of a file [`is_fopd_log`] reads: the writer puts its channels in the first
/// chunk, well within this.
const PROBE_BYTES: u64 = 4 * 1024 * 1024;

/// True if `path` is an fopd log: an MCAP file whose first records (its first
/// [`PROBE_BYTES`], chunks decompressed and checked) define the `/fopd/request` channel. A
/// ROS 2 bag exported from a log is not one.
pub fn is_fopd_log(path: &Path) -> bool {
    use std::io::Read as _;
    let Ok(f) = std::fs::File::open(path) else {
        return false;
    };
    let mut data = Vec::new();
    if f.take(PROBE_BYTES).read_to_end(&mut data).is_err() {
        return false;
    }
    let wanted = [crate::TOPIC_REQUEST];
    let mut w = Walker {
        wanted: &wanted,
        channels: HashMap::new(),
        messages: vec![Vec::new(); 1],
        last_good_ns: None,
        recovered: 0,
    };
    // The probe usually ends inside the file: a cut, which is fine here.
    let _ = w.walk(&data);
    w.channels.values().any(|c| *c == Some(0))
}

/// Reads every message of one topic; the flag is true if the file is complete.
pub fn read_topic(path: &Path, topic: &str) -> Result<(Vec<Vec<u8>>, bool), LogError> {
    let r = read_log(path, &[topic])?;
    let complete = r.state == FileState::Complete;
    let mut m = r.messages;
    Ok((m.pop().unwrap_or_default(), complete))
}

/// `YYYY-MM-DD hh:mm:ss.nnnnnnnnn UTC` of a Unix time in nanoseconds.
pub fn format_utc(t_ns: u64) -> String {
    let secs = t_ns / 1_000_000_000;
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02}.{:09} UTC",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60,
        t_ns % 1_000_000_000
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_formatting() {
        assert_eq!(format_utc(0), "1970-01-01 00:00:00.000000000 UTC");
        assert_eq!(
            format_utc(1_709_251_200_000_000_001),
            "2024-03-01 00:00:00.000000001 UTC"
        );
    }

    fn check(bytes: &[u8]) -> (FileState, Option<u64>) {
        let dir = std::env::temp_dir().join(format!("fopd-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(format!("{}.mcap", crc32fast::hash(bytes)));
        std::fs::write(&p, bytes).unwrap();
        let r = read_log(&p, &["t"]).unwrap();
        let _ = std::fs::remove_file(&p);
        (r.state, r.offset)
    }

    fn sample() -> Vec<u8> {
        let mut buf = std::io::Cursor::new(Vec::new());
        {
            let mut w = mcap::WriteOptions::new()
                .compression(Some(mcap::Compression::Lz4))
                .create(&mut buf)
                .unwrap();
            let ch = w
                .add_channel(0, "t", "json", &std::collections::BTreeMap::new())
                .unwrap();
            for i in 0..50u64 {
                let h = mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: i as u32,
                    log_time: i,
                    publish_time: i,
                };
                w.write_to_known_channel(&h, format!("{{\"i\":{i}}}").as_bytes())
                    .unwrap();
                if i % 10 == 9 {
                    w.flush().unwrap();
                }
            }
            w.finish().unwrap();
        }
        buf.into_inner()
    }

    #[test]
    fn complete_cut_and_corrupt_are_told_apart() {
        let good = sample();
        assert_eq!(check(&good).0, FileState::Complete);
        for cut_at in [0, 5, 8, 20, good.len() / 2, good.len() - 3] {
            assert_eq!(
                check(&good[..cut_at]).0,
                FileState::CutOff,
                "cut at {cut_at}"
            );
        }
        let mut n_corrupt = 0;
        for i in 0..good.len() {
            let mut bad = good.clone();
            bad[i] ^= 0x10;
            let (state, off) = check(&bad);
            assert_eq!(state, FileState::Corrupt, "flip at byte {i}");
            assert!(off.is_some());
            n_corrupt += 1;
        }
        assert_eq!(n_corrupt, good.len());
    }
}
