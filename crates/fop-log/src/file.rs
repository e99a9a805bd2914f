//! One fopd log file being written: the MCAP layout the daemon writes and the reader
//! ([`crate::read`]) checks.
//!
//! ## Layout
//!
//! A log is an MCAP file (<https://mcap.dev/spec>): the header; the schema and the channel of
//! every [`Topic`] (the JSON Schemas of [`crate::schema`], the protobuf schemas of
//! [`crate::scene`]), outside any chunk; then LZ4-compressed chunks of about [`CHUNK_BYTES`]
//! of records, each with its CRC and followed by its message index records; at the end the
//! `fopd` metadata record, the data end record with the CRC of everything before it, and the
//! summary section (schemas, channels, statistics, chunk indexes, the metadata index and the
//! summary offsets) with its own CRC. Indexed readers (Foxglove, the `mcap` libraries) find
//! messages through the chunk and message indexes; streaming readers read it front to back.
//!
//! ## Crash safety
//!
//! The chunk being written grows in the file, not in memory: it starts with a placeholder
//! header whose length is [`OPEN_CHUNK_LEN`], followed by one LZ4 frame with linked blocks
//! (each block may refer to the 64 KiB before it, so small blocks compress about as well as
//! one large one) and a checksum on every block. [`LogFile::sync`] ends the current block
//! and hands every byte to the sink, so a process killed right after it leaves a file that
//! ends inside that chunk, and the reader recovers every complete, checksummed block of it
//! ([`crate::read`]). [`LogFile::end_chunk`] ends the frame, writes the chunk's real header
//! over the placeholder and writes its message indexes after it.
//!
//! The daemon's writer thread (`fopd::log::writer`) decides what goes in and when a file is
//! synced, chunked, rotated or abandoned; this type only knows the format, so that every tool
//! that writes a log writes exactly the daemon's.

use std::collections::BTreeMap;
use std::io::{self, Seek, SeekFrom, Write};

use crate::{TOPIC_REQUEST, TOPIC_RESPONSE, TOPIC_SCENE, TOPIC_STATS, TOPIC_TF, scene, schema};

/// Uncompressed bytes per MCAP chunk: a chunk is ended once it holds this many (the reader
/// refuses chunks above [`crate::read::MAX_CHUNK_BYTES`]).
pub const CHUNK_BYTES: u64 = 1024 * 1024;

/// The length field of a chunk that is still being written (the placeholder header). A
/// finished chunk has its real length there.
pub const OPEN_CHUNK_LEN: u64 = u64::MAX;

/// The MCAP magic, at the start and the end of a file.
pub(crate) const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// MCAP record opcodes (the specification's numbering).
pub(crate) mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
    pub const METADATA_INDEX: u8 = 0x0D;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// The compression of every chunk fopd writes.
const COMPRESSION: &str = "lz4";

/// The topics of a log (see the crate docs for their schemas).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Topic {
    /// `/fopd/request` (JSON).
    Request,
    /// `/fopd/response` (JSON).
    Response,
    /// `/fopd/tf` (`foxglove.FrameTransform`).
    Transform,
    /// `/fopd/scene` (`foxglove.SceneUpdate`).
    Scene,
    /// `/fopd/stats` (JSON).
    Stats,
}

impl Topic {
    /// The topic name.
    pub fn name(self) -> &'static str {
        match self {
            Topic::Request => TOPIC_REQUEST,
            Topic::Response => TOPIC_RESPONSE,
            Topic::Transform => TOPIC_TF,
            Topic::Scene => TOPIC_SCENE,
            Topic::Stats => TOPIC_STATS,
        }
    }

    /// Every topic, in channel order.
    pub const ALL: [Topic; 5] = [
        Topic::Request,
        Topic::Response,
        Topic::Scene,
        Topic::Transform,
        Topic::Stats,
    ];

    /// The MCAP channel id of the topic in a log (its schema has the same id).
    pub fn channel_id(self) -> u16 {
        let i = Topic::ALL
            .iter()
            .position(|&t| t == self)
            .expect("every topic is in ALL");
        i as u16 + 1
    }
}

/// The schema (name, schema encoding, data) and message encoding of a topic.
pub struct TopicSchema {
    /// Schema name, e.g. `fopd.Request`.
    pub name: String,
    /// Schema encoding (`jsonschema` or `protobuf`).
    pub encoding: String,
    /// Schema data.
    pub data: Vec<u8>,
    /// Message encoding (`json` or `protobuf`).
    pub message_encoding: String,
}

/// The schema of a topic.
pub fn topic_schema(topic: Topic) -> TopicSchema {
    let json = |name: &str, data: String| TopicSchema {
        name: name.to_string(),
        encoding: "jsonschema".to_string(),
        data: data.into_bytes(),
        message_encoding: "json".to_string(),
    };
    let proto = |s: scene::SchemaInfo| TopicSchema {
        name: s.name,
        encoding: s.encoding,
        data: s.data,
        message_encoding: s.message_encoding,
    };
    match topic {
        Topic::Request => json("fopd.Request", schema::request_schema()),
        Topic::Response => json("fopd.Response", schema::response_schema()),
        Topic::Stats => json("fopd.Stats", schema::STATS_SCHEMA.to_string()),
        Topic::Scene => proto(scene::scene_schema()),
        Topic::Transform => proto(scene::transform_schema()),
    }
}

// ---- little-endian record encoding ----

fn put_u16(b: &mut Vec<u8>, v: u16) {
    b.extend_from_slice(&v.to_le_bytes());
}

fn put_u32(b: &mut Vec<u8>, v: u32) {
    b.extend_from_slice(&v.to_le_bytes());
}

fn put_u64(b: &mut Vec<u8>, v: u64) {
    b.extend_from_slice(&v.to_le_bytes());
}

/// A string or byte array with its u32 length prefix.
fn put_bytes(b: &mut Vec<u8>, s: &[u8]) {
    put_u32(b, s.len() as u32);
    b.extend_from_slice(s);
}

/// Opcode and length of a record whose body follows.
fn put_record_head(b: &mut Vec<u8>, opcode: u8, body_len: u64) {
    b.push(opcode);
    put_u64(b, body_len);
}

/// A whole record: opcode, length, body.
fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
    let mut b = Vec::with_capacity(9 + body.len());
    put_record_head(&mut b, opcode, body.len() as u64);
    b.extend_from_slice(body);
    b
}

/// The bytes of a chunk header (opcode, length, and the fields before the records).
fn chunk_header(t: (u64, u64), size: u64, crc: u32, records_len: u64, open: bool) -> Vec<u8> {
    let fixed = 8 + 8 + 8 + 4 + 4 + COMPRESSION.len() as u64 + 8;
    let mut b = Vec::with_capacity(9 + fixed as usize);
    let len = if open {
        OPEN_CHUNK_LEN
    } else {
        fixed + records_len
    };
    put_record_head(&mut b, op::CHUNK, len);
    put_u64(&mut b, t.0);
    put_u64(&mut b, t.1);
    put_u64(&mut b, size);
    put_u32(&mut b, crc);
    put_bytes(&mut b, COMPRESSION.as_bytes());
    put_u64(&mut b, records_len);
    b
}

/// The sink as the format sees it: every byte is staged in memory and handed to the sink
/// on [`flush`](Write::flush) (or when the stage is full), counted, and hashed into a CRC
/// the file takes when a section ends.
struct Out<W> {
    sink: W,
    staged: Vec<u8>,
    /// Bytes written so far (the file position of the next byte).
    pos: u64,
    /// CRC of the bytes written since the last [`take_crc`](Out::take_crc).
    crc: crc32fast::Hasher,
}

/// Staged bytes beyond which a write goes on to the sink at once.
const STAGE_BYTES: usize = 1 << 20;

impl<W: Write + Seek> Out<W> {
    fn take_crc(&mut self) -> crc32fast::Hasher {
        std::mem::take(&mut self.crc)
    }

    fn push(&mut self) -> io::Result<()> {
        if !self.staged.is_empty() {
            self.sink.write_all(&self.staged)?;
            self.staged.clear();
        }
        Ok(())
    }

    /// Writes `bytes` over earlier bytes at `at` (not counted, not hashed), then goes back
    /// to the end.
    fn overwrite(&mut self, at: u64, bytes: &[u8]) -> io::Result<()> {
        self.push()?;
        self.sink.seek(SeekFrom::Start(at))?;
        self.sink.write_all(bytes)?;
        self.sink.seek(SeekFrom::Start(self.pos))?;
        Ok(())
    }
}

impl<W: Write + Seek> Write for Out<W> {
    fn write(&mut self, data: &[u8]) -> io::Result<usize> {
        if self.staged.len() + data.len() > STAGE_BYTES {
            self.push()?;
        }
        self.staged.extend_from_slice(data);
        self.pos += data.len() as u64;
        self.crc.update(data);
        Ok(data.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        self.push()?;
        self.sink.flush()
    }
}

/// Where the file's bytes go now: straight out, or through the open chunk's compressor.
enum Stream<W: Write + Seek> {
    Raw(Out<W>),
    Chunk(lz4::Encoder<Out<W>>),
    /// After an error, or after [`LogFile::finish`].
    Closed,
}

/// What the file knows about the chunk being written.
struct OpenChunk {
    /// File offset of the chunk record's opcode.
    start: u64,
    /// File offset of the compressed records.
    data_start: u64,
    /// Earliest and latest log time in the chunk.
    times: Option<(u64, u64)>,
    /// Uncompressed bytes of records so far.
    size: u64,
    /// CRC of the uncompressed records so far.
    crc: crc32fast::Hasher,
    /// (log time, offset in the uncompressed records) of each message, per channel id.
    index: BTreeMap<u16, Vec<(u64, u64)>>,
}

/// A finished chunk, for the summary.
struct ChunkIndex {
    times: (u64, u64),
    start: u64,
    length: u64,
    message_index_offsets: BTreeMap<u16, u64>,
    message_index_length: u64,
    compressed_size: u64,
    uncompressed_size: u64,
}

impl ChunkIndex {
    fn encode(&self) -> Vec<u8> {
        let mut b = Vec::new();
        put_u64(&mut b, self.times.0);
        put_u64(&mut b, self.times.1);
        put_u64(&mut b, self.start);
        put_u64(&mut b, self.length);
        put_u32(&mut b, self.message_index_offsets.len() as u32 * 10);
        for (&ch, &off) in &self.message_index_offsets {
            put_u16(&mut b, ch);
            put_u64(&mut b, off);
        }
        put_u64(&mut b, self.message_index_length);
        put_bytes(&mut b, COMPRESSION.as_bytes());
        put_u64(&mut b, self.compressed_size);
        put_u64(&mut b, self.uncompressed_size);
        record(op::CHUNK_INDEX, &b)
    }
}

fn closed() -> io::Error {
    io::Error::other("log file closed after an earlier error or after it was finished")
}

/// A log file being written into `W`.
pub struct LogFile<W: Write + Seek> {
    stream: Stream<W>,
    chunk: Option<OpenChunk>,
    /// CRC of the data section up to the last section boundary the file took.
    data_crc: crc32fast::Hasher,
    sequence: u32,
    scratch: Vec<u8>,
    chunks: Vec<ChunkIndex>,
    /// Messages per channel (index: channel id − 1).
    channel_counts: [u64; 5],
    times: Option<(u64, u64)>,
    /// (offset, length, name) of each metadata record.
    metadata: Vec<(u64, u64, String)>,
}

impl<W: Write + Seek> LogFile<W> {
    /// Starts a log in `sink`: magic, header, schemas, channels (staged; they reach the sink
    /// with the first [`sync`](Self::sync)).
    pub fn create(sink: W) -> io::Result<LogFile<W>> {
        let mut out = Out {
            sink,
            staged: Vec::with_capacity(64 * 1024),
            pos: 0,
            crc: crc32fast::Hasher::new(),
        };
        out.write_all(MAGIC)?;
        let mut b = Vec::new();
        put_bytes(&mut b, b"");
        put_bytes(
            &mut b,
            concat!("fop-log ", env!("CARGO_PKG_VERSION")).as_bytes(),
        );
        out.write_all(&record(op::HEADER, &b))?;
        for topic in Topic::ALL {
            out.write_all(&schema_record(topic))?;
            out.write_all(&channel_record(topic))?;
        }
        Ok(LogFile {
            stream: Stream::Raw(out),
            chunk: None,
            data_crc: crc32fast::Hasher::new(),
            sequence: 0,
            scratch: Vec::with_capacity(4096),
            chunks: Vec::new(),
            channel_counts: [0; 5],
            times: None,
            metadata: Vec::new(),
        })
    }

    /// Bytes written so far (staged ones included): the file's size once synced.
    pub fn position(&self) -> u64 {
        match &self.stream {
            Stream::Raw(out) => out.pos,
            Stream::Chunk(enc) => enc.writer().pos,
            Stream::Closed => 0,
        }
    }

    /// Writes one message (log and publish time `t_ns`) into the open chunk, opening one if
    /// needed; ends the chunk once it holds [`CHUNK_BYTES`].
    pub fn write(&mut self, topic: Topic, t_ns: u64, data: &[u8]) -> io::Result<()> {
        if self.chunk.is_none() {
            self.open_chunk()?;
        }
        self.sequence = self.sequence.wrapping_add(1);
        let ch = topic.channel_id();
        let s = &mut self.scratch;
        s.clear();
        put_record_head(s, op::MESSAGE, 2 + 4 + 8 + 8 + data.len() as u64);
        put_u16(s, ch);
        put_u32(s, self.sequence);
        put_u64(s, t_ns);
        put_u64(s, t_ns);
        s.extend_from_slice(data);
        let Stream::Chunk(enc) = &mut self.stream else {
            return Err(closed());
        };
        if let Err(e) = enc.write_all(&self.scratch) {
            self.stream = Stream::Closed;
            return Err(e);
        }
        let c = self.chunk.as_mut().expect("a chunk is open");
        c.index.entry(ch).or_default().push((t_ns, c.size));
        c.size += self.scratch.len() as u64;
        c.crc.update(&self.scratch);
        c.times = Some(
            c.times
                .map_or((t_ns, t_ns), |(a, b)| (a.min(t_ns), b.max(t_ns))),
        );
        self.times = Some(
            self.times
                .map_or((t_ns, t_ns), |(a, b)| (a.min(t_ns), b.max(t_ns))),
        );
        self.channel_counts[usize::from(ch) - 1] += 1;
        if c.size >= CHUNK_BYTES {
            self.close_chunk()?;
        }
        Ok(())
    }

    /// Hands everything written so far to the sink and flushes it, ending the current LZ4
    /// block: a file cut after this is readable up to here, the open chunk included.
    pub fn sync(&mut self) -> io::Result<()> {
        let r = match &mut self.stream {
            Stream::Raw(out) => out.flush(),
            Stream::Chunk(enc) => enc.flush(),
            Stream::Closed => Err(closed()),
        };
        if r.is_err() {
            self.stream = Stream::Closed;
        }
        r
    }

    /// Ends the open chunk (if any) and [`sync`](Self::sync)s.
    pub fn end_chunk(&mut self) -> io::Result<()> {
        if self.chunk.is_some() {
            self.close_chunk()?;
        }
        self.sync()
    }

    /// Writes the `fopd` metadata record, the data end record and the summary, and ends
    /// the file (flushed). The file takes no more writes afterwards.
    pub fn finish(&mut self, metadata: BTreeMap<String, String>) -> io::Result<()> {
        if self.chunk.is_some() {
            self.close_chunk()?;
        }
        let r = self.write_end(metadata);
        self.stream = Stream::Closed;
        r
    }

    fn raw(&mut self) -> io::Result<&mut Out<W>> {
        match &mut self.stream {
            Stream::Raw(out) => Ok(out),
            _ => Err(closed()),
        }
    }

    fn open_chunk(&mut self) -> io::Result<()> {
        let out = self.raw()?;
        let before = out.take_crc();
        let start = out.pos;
        let placeholder = chunk_header((0, 0), u64::MAX, 0, u64::MAX, true);
        out.write_all(&placeholder)?;
        // The placeholder is not what the file will hold: its CRC is replaced at the end.
        out.take_crc();
        let data_start = out.pos;
        self.data_crc.combine(&before);
        let Stream::Raw(out) = std::mem::replace(&mut self.stream, Stream::Closed) else {
            unreachable!("raw() checked the stream");
        };
        let enc = lz4::EncoderBuilder::new()
            .block_size(lz4::BlockSize::Max64KB)
            .block_mode(lz4::BlockMode::Linked)
            .block_checksum(lz4::liblz4::BlockChecksum::BlockChecksumEnabled)
            .checksum(lz4::ContentChecksum::ChecksumEnabled)
            .level(0)
            .build(out)?;
        self.stream = Stream::Chunk(enc);
        self.chunk = Some(OpenChunk {
            start,
            data_start,
            times: None,
            size: 0,
            crc: crc32fast::Hasher::new(),
            index: BTreeMap::new(),
        });
        Ok(())
    }

    fn close_chunk(&mut self) -> io::Result<()> {
        let r = self.try_close_chunk();
        if r.is_err() {
            self.stream = Stream::Closed;
        }
        r
    }

    fn try_close_chunk(&mut self) -> io::Result<()> {
        let c = self.chunk.take().expect("a chunk is open");
        let Stream::Chunk(enc) = std::mem::replace(&mut self.stream, Stream::Closed) else {
            return Err(closed());
        };
        let (mut out, r) = enc.finish();
        r?;
        let compressed_size = out.pos - c.data_start;
        let compressed_crc = out.take_crc();
        let times = c.times.unwrap_or((0, 0));
        let header = chunk_header(times, c.size, c.crc.finalize(), compressed_size, false);
        out.overwrite(c.start, &header)?;
        self.data_crc.update(&header);
        self.data_crc.combine(&compressed_crc);
        let chunk_end = out.pos;
        let mut message_index_offsets = BTreeMap::new();
        for (ch, mut entries) in c.index {
            // Indexed readers search each index by time.
            entries.sort_by_key(|&(t, _)| t);
            let mut b = Vec::with_capacity(6 + 16 * entries.len());
            put_u16(&mut b, ch);
            put_u32(&mut b, entries.len() as u32 * 16);
            for (t, off) in entries {
                put_u64(&mut b, t);
                put_u64(&mut b, off);
            }
            message_index_offsets.insert(ch, out.pos);
            out.write_all(&record(op::MESSAGE_INDEX, &b))?;
        }
        self.chunks.push(ChunkIndex {
            times,
            start: c.start,
            length: chunk_end - c.start,
            message_index_offsets,
            message_index_length: out.pos - chunk_end,
            compressed_size,
            uncompressed_size: c.size,
        });
        self.stream = Stream::Raw(out);
        Ok(())
    }

    fn write_end(&mut self, metadata: BTreeMap<String, String>) -> io::Result<()> {
        let mut data_crc = std::mem::take(&mut self.data_crc);
        let chunks = std::mem::take(&mut self.chunks);
        let mut meta_index = std::mem::take(&mut self.metadata);
        let (times, counts) = (self.times.unwrap_or((0, 0)), self.channel_counts);
        let out = self.raw()?;

        // Metadata.
        let mut b = Vec::new();
        put_bytes(&mut b, b"fopd");
        put_map(&mut b, &metadata);
        let at = out.pos;
        let rec = record(op::METADATA, &b);
        out.write_all(&rec)?;
        meta_index.push((at, rec.len() as u64, "fopd".to_string()));

        // Data end: the CRC of every byte before it.
        data_crc.combine(&out.take_crc());
        let mut b = Vec::new();
        put_u32(&mut b, data_crc.finalize());
        out.write_all(&record(op::DATA_END, &b))?;

        // Summary: each group, then the offsets of the groups.
        let summary_start = out.pos;
        out.take_crc();
        let mut groups: Vec<(u8, u64, u64)> = Vec::new();
        let mut group = |out: &mut Out<W>, opcode: u8, records: &[Vec<u8>]| -> io::Result<()> {
            let start = out.pos;
            for r in records {
                out.write_all(r)?;
            }
            groups.push((opcode, start, out.pos - start));
            Ok(())
        };
        let schemas: Vec<Vec<u8>> = Topic::ALL.into_iter().map(schema_record).collect();
        group(out, op::SCHEMA, &schemas)?;
        let channels: Vec<Vec<u8>> = Topic::ALL.into_iter().map(channel_record).collect();
        group(out, op::CHANNEL, &channels)?;
        let mut b = Vec::new();
        put_u64(&mut b, counts.iter().sum());
        put_u16(&mut b, Topic::ALL.len() as u16);
        put_u32(&mut b, Topic::ALL.len() as u32);
        put_u32(&mut b, 0); // attachments
        put_u32(&mut b, meta_index.len() as u32);
        put_u32(&mut b, chunks.len() as u32);
        put_u64(&mut b, times.0);
        put_u64(&mut b, times.1);
        let with_messages: Vec<(u16, u64)> = Topic::ALL
            .iter()
            .zip(counts)
            .filter(|(_, n)| *n > 0)
            .map(|(t, n)| (t.channel_id(), n))
            .collect();
        put_u32(&mut b, with_messages.len() as u32 * 10);
        for (ch, n) in with_messages {
            put_u16(&mut b, ch);
            put_u64(&mut b, n);
        }
        group(out, op::STATISTICS, &[record(op::STATISTICS, &b)])?;
        if !chunks.is_empty() {
            let idx: Vec<Vec<u8>> = chunks.iter().map(ChunkIndex::encode).collect();
            group(out, op::CHUNK_INDEX, &idx)?;
        }
        let meta: Vec<Vec<u8>> = meta_index
            .iter()
            .map(|(offset, length, name)| {
                let mut b = Vec::new();
                put_u64(&mut b, *offset);
                put_u64(&mut b, *length);
                put_bytes(&mut b, name.as_bytes());
                record(op::METADATA_INDEX, &b)
            })
            .collect();
        group(out, op::METADATA_INDEX, &meta)?;
        let summary_offset_start = out.pos;
        for (opcode, start, length) in groups {
            let mut b = vec![opcode];
            put_u64(&mut b, start);
            put_u64(&mut b, length);
            out.write_all(&record(op::SUMMARY_OFFSET, &b))?;
        }

        // Footer: its CRC covers the summary and the footer up to the CRC field.
        let mut b = Vec::new();
        put_record_head(&mut b, op::FOOTER, 8 + 8 + 4);
        put_u64(&mut b, summary_start);
        put_u64(&mut b, summary_offset_start);
        out.write_all(&b)?;
        let crc = out.take_crc().finalize();
        out.write_all(&crc.to_le_bytes())?;
        out.write_all(MAGIC)?;
        out.flush()
    }
}

/// A string → string map with its u32 byte-length prefix (keys in order).
fn put_map(b: &mut Vec<u8>, map: &BTreeMap<String, String>) {
    let mut m = Vec::new();
    for (k, v) in map {
        put_bytes(&mut m, k.as_bytes());
        put_bytes(&mut m, v.as_bytes());
    }
    put_bytes(b, &m);
}

fn schema_record(topic: Topic) -> Vec<u8> {
    let s = topic_schema(topic);
    let mut b = Vec::new();
    put_u16(&mut b, topic.channel_id());
    put_bytes(&mut b, s.name.as_bytes());
    put_bytes(&mut b, s.encoding.as_bytes());
    put_bytes(&mut b, &s.data);
    record(op::SCHEMA, &b)
}

fn channel_record(topic: Topic) -> Vec<u8> {
    let s = topic_schema(topic);
    let mut b = Vec::new();
    put_u16(&mut b, topic.channel_id());
    put_u16(&mut b, topic.channel_id());
    put_bytes(&mut b, topic.name().as_bytes());
    put_bytes(&mut b, s.message_encoding.as_bytes());
    put_map(&mut b, &BTreeMap::new());
    record(op::CHANNEL, &b)
}
