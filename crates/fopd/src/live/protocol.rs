//! The Foxglove WebSocket protocol, server side, as far as the live view needs it: the
//! server info, the advertisement of the log's four channels, the client's subscribe and
//! unsubscribe messages, and the binary message-data frame (specification:
//! `foxglove/ws-protocol`, `docs/spec.md`; subprotocols `foxglove.sdk.v1` and its older
//! name `foxglove.websocket.v1`).

use serde::Deserialize;

use fop_log::file::{Topic, topic_schema};

/// The subprotocols the view speaks, preferred first.
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];

/// The topics the view advertises, with channel ids 1..=4.
pub const LIVE_TOPICS: [Topic; 4] = [
    Topic::Request,
    Topic::Response,
    Topic::Transform,
    Topic::Scene,
];

/// The channel id of a live topic.
pub fn channel_id(topic: Topic) -> Option<u64> {
    LIVE_TOPICS
        .iter()
        .position(|&t| t == topic)
        .map(|i| i as u64 + 1)
}

/// The subprotocol to answer with, given the values of the client's
/// `Sec-WebSocket-Protocol` headers (comma-separated lists).
pub fn choose_subprotocol<'a>(offered: impl IntoIterator<Item = &'a str>) -> Option<&'static str> {
    let offered: Vec<&str> = offered
        .into_iter()
        .flat_map(|h| h.split(','))
        .map(str::trim)
        .collect();
    SUBPROTOCOLS.into_iter().find(|p| offered.contains(p))
}

/// The `serverInfo` message.
pub fn server_info(session_id: &str) -> String {
    serde_json::json!({
        "op": "serverInfo",
        "name": "fopd",
        "capabilities": [],
        "sessionId": session_id,
    })
    .to_string()
}

/// The `advertise` message of the four live channels.
pub fn advertise() -> String {
    let channels: Vec<serde_json::Value> = LIVE_TOPICS
        .iter()
        .map(|&t| {
            let s = topic_schema(t);
            let schema = if s.encoding == "protobuf" {
                base64(&s.data)
            } else {
                String::from_utf8_lossy(&s.data).into_owned()
            };
            serde_json::json!({
                "id": channel_id(t),
                "topic": t.name(),
                "encoding": s.message_encoding,
                "schemaName": s.name,
                "schemaEncoding": s.encoding,
                "schema": schema,
            })
        })
        .collect();
    serde_json::json!({"op": "advertise", "channels": channels}).to_string()
}

/// What a viewer asked for.
#[derive(Debug, PartialEq)]
pub enum ClientOp {
    /// Subscriptions (subscription id, channel id).
    Subscribe(Vec<(u32, u64)>),
    /// Subscription ids to end.
    Unsubscribe(Vec<u32>),
    /// Anything else (ignored: the view offers no other capability).
    Other,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct Subscription {
    id: u32,
    channel_id: u64,
}

#[derive(Deserialize)]
#[serde(tag = "op", rename_all = "camelCase")]
enum Incoming {
    Subscribe {
        subscriptions: Vec<Subscription>,
    },
    #[serde(rename_all = "camelCase")]
    Unsubscribe {
        subscription_ids: Vec<u32>,
    },
}

/// Parses a text message from a viewer (malformed ones are [`ClientOp::Other`]).
pub fn parse_client(text: &str) -> ClientOp {
    match serde_json::from_str::<Incoming>(text) {
        Ok(Incoming::Subscribe { subscriptions }) => ClientOp::Subscribe(
            subscriptions
                .into_iter()
                .map(|s| (s.id, s.channel_id))
                .collect(),
        ),
        Ok(Incoming::Unsubscribe { subscription_ids }) => ClientOp::Unsubscribe(subscription_ids),
        Err(_) => ClientOp::Other,
    }
}

/// A message-data frame: opcode 1, subscription id, log time, payload.
pub fn message_data(subscription: u32, log_time: u64, payload: &[u8]) -> Vec<u8> {
    let mut b = Vec::with_capacity(13 + payload.len());
    b.push(1);
    b.extend_from_slice(&subscription.to_le_bytes());
    b.extend_from_slice(&log_time.to_le_bytes());
    b.extend_from_slice(payload);
    b
}

/// Standard base64 with padding (protobuf schemas travel in JSON this way).
pub fn base64(data: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(data.len().div_ceil(3) * 4);
    for chunk in data.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = u32::from(b[0]) << 16 | u32::from(b[1]) << 8 | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                s.push(ABC[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_rfc_examples() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(raw.as_bytes()), enc);
        }
        assert_eq!(base64(&[0xde, 0xad, 0xbe, 0xef]), "3q2+7w==");
    }

    #[test]
    fn subscriptions_parse_and_garbage_is_ignored() {
        assert_eq!(
            parse_client(r#"{"op":"subscribe","subscriptions":[{"id":0,"channelId":3}]}"#),
            ClientOp::Subscribe(vec![(0, 3)])
        );
        assert_eq!(
            parse_client(r#"{"op":"unsubscribe","subscriptionIds":[0,1]}"#),
            ClientOp::Unsubscribe(vec![0, 1])
        );
        for junk in [
            "",
            "{",
            "[1]",
            r#"{"op":"setParameters"}"#,
            r#"{"op":"subscribe"}"#,
        ] {
            assert_eq!(parse_client(junk), ClientOp::Other, "{junk}");
        }
    }

    #[test]
    fn the_newest_known_subprotocol_is_chosen() {
        assert_eq!(
            choose_subprotocol(["foxglove.websocket.v1, foxglove.sdk.v1"]),
            Some("foxglove.sdk.v1")
        );
        assert_eq!(
            choose_subprotocol(["foxglove.websocket.v1"]),
            Some("foxglove.websocket.v1")
        );
        assert_eq!(choose_subprotocol(["foxglove.sdk.v2"]), None);
    }

    #[test]
    fn the_advertisement_lists_the_four_topics() {
        let v: serde_json::Value = serde_json::from_str(&advertise()).unwrap();
        let ch = v["channels"].as_array().unwrap();
        assert_eq!(ch.len(), 4);
        assert_eq!(ch[3]["topic"], "/fopd/scene");
        assert_eq!(ch[3]["schemaEncoding"], "protobuf");
        assert_eq!(ch[0]["schemaEncoding"], "jsonschema");
    }
}
