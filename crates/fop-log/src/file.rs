//! One fopd log file being written: the MCAP layout the daemon writes and the reader
//! ([`crate::read`]) checks.
//!
//! A log is an MCAP file with LZ4-compressed chunks of about [`CHUNK_BYTES`] (every chunk
//! with its CRC), the JSON Schemas of [`crate::schema`] and the protobuf schemas of
//! [`crate::scene`], and one channel per [`Topic`]. The daemon's writer thread
//! (`fopd::log::writer`) decides what goes in and when a file is flushed, rotated or
//! abandoned; this type only knows the format, so that every tool that writes a log writes
//! exactly the daemon's.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use crate::{TOPIC_REQUEST, TOPIC_RESPONSE, TOPIC_SCENE, TOPIC_STATS, TOPIC_TF, scene, schema};

/// Uncompressed bytes per MCAP chunk (the reader refuses chunks above
/// [`crate::read::MAX_CHUNK_BYTES`]).
pub const CHUNK_BYTES: u64 = 1024 * 1024;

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

/// A log file being written into `W`.
pub struct LogFile<W: Write + Seek> {
    writer: mcap::Writer<W>,
    /// Channel id of each topic, in [`Topic::ALL`] order.
    channels: [u16; 5],
    sequence: u32,
}

impl<W: Write + Seek> LogFile<W> {
    /// Starts a log in `sink`: header, schemas, channels.
    pub fn create(sink: W) -> Result<LogFile<W>, mcap::McapError> {
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Lz4))
            .chunk_size(Some(CHUNK_BYTES))
            .profile("")
            .create(sink)?;
        let none = BTreeMap::new();
        let mut channels = [0u16; 5];
        for (i, topic) in Topic::ALL.into_iter().enumerate() {
            let s = topic_schema(topic);
            let id = writer.add_schema(&s.name, &s.encoding, &s.data)?;
            channels[i] = writer.add_channel(id, topic.name(), &s.message_encoding, &none)?;
        }
        Ok(LogFile {
            writer,
            channels,
            sequence: 0,
        })
    }

    /// Writes one message (log and publish time `t_ns`).
    pub fn write(&mut self, topic: Topic, t_ns: u64, data: &[u8]) -> Result<(), mcap::McapError> {
        self.sequence = self.sequence.wrapping_add(1);
        let i = Topic::ALL
            .iter()
            .position(|&t| t == topic)
            .expect("every topic has a channel");
        self.writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: self.channels[i],
                sequence: self.sequence,
                log_time: t_ns,
                publish_time: t_ns,
            },
            data,
        )
    }

    /// Finishes the current chunk and hands everything to the sink (a file cut after this is
    /// readable up to here).
    pub fn flush(&mut self) -> Result<(), mcap::McapError> {
        self.writer.flush()
    }

    /// Writes the `fopd` metadata record and the summary, and ends the file.
    pub fn finish(&mut self, metadata: BTreeMap<String, String>) -> Result<(), mcap::McapError> {
        self.writer.write_metadata(&mcap::records::Metadata {
            name: "fopd".to_string(),
            metadata,
        })?;
        self.writer.finish()?;
        Ok(())
    }
}
