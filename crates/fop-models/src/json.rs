//! JSON text to `serde_json::Value`, remembering *where* a failure happened.
//!
//! serde_json reports a number that overflows f64 (`1e999`, the only way plain JSON can
//! spell a non-finite number) or a syntax error with a line and column only. Users need the
//! field: `contacts[2].mu`. This builds the `Value` through a visitor that, only on the
//! error path, collects the keys and indices it was inside of — no cost when parsing
//! succeeds. It also rejects duplicate keys, which serde_json would silently resolve to the
//! last one (`{"mu": 0.5, "mu": -1}` should not quietly mean something).

use std::cell::RefCell;
use std::fmt;

use serde::de::{DeserializeSeed, Deserializer, Error as _, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Value};

/// One step of a path into a JSON document.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Seg {
    Key(String),
    Index(usize),
}

/// Renders a path as `contacts[2].mu` (empty for the root).
pub(crate) fn render_path(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Seg::Index(i) => {
                s.push_str(&format!("[{i}]"));
            }
        }
    }
    s
}

/// A JSON parse failure: where in the document (path, outermost first), and serde_json's
/// message without its position suffix, plus the 1-based line and column in the text.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ParseFailure {
    pub path: Vec<Seg>,
    pub message: String,
    pub line: usize,
    pub column: usize,
}

/// Parses one JSON text into a `Value`, rejecting duplicate keys and trailing characters.
pub(crate) fn parse(text: &str) -> Result<Value, ParseFailure> {
    let failed_at = RefCell::new(Vec::new());
    let mut de = serde_json::Deserializer::from_str(text);
    let result = Tracked { path: &failed_at }
        .deserialize(&mut de)
        .and_then(|v| de.end().map(|()| v));
    result.map_err(|e| {
        let mut path = failed_at.into_inner();
        path.reverse();
        let full = e.to_string();
        let suffix = format!(" at line {} column {}", e.line(), e.column());
        let message = full.strip_suffix(&suffix).unwrap_or(&full).to_string();
        ParseFailure {
            path,
            message,
            line: e.line(),
            column: e.column(),
        }
    })
}

/// A seed building a `Value` with duplicate keys rejected, as [`parse`] does (for a value
/// inside a document read by the typed reader; where the failure was is not kept).
pub(crate) struct ValueSeed;

impl<'de> DeserializeSeed<'de> for ValueSeed {
    type Value = Value;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        let path = RefCell::new(Vec::new());
        Tracked { path: &path }.deserialize(d)
    }
}

/// The seed/visitor building a `Value`. On an error inside an array element or object
/// value it appends that element's index or key to `path` (innermost first).
#[derive(Clone, Copy)]
struct Tracked<'a> {
    path: &'a RefCell<Vec<Seg>>,
}

impl<'de> DeserializeSeed<'de> for Tracked<'_> {
    type Value = Value;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Tracked<'_> {
    type Value = Value;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any JSON value")
    }

    fn visit_bool<E>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }

    fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
        Ok(Value::from(v))
    }

    fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
        Ok(Value::from(v))
    }

    fn visit_f64<E>(self, v: f64) -> Result<Value, E> {
        // serde_json never hands over a non-finite f64; Null keeps that invariant anyway.
        Ok(serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number))
    }

    fn visit_str<E>(self, v: &str) -> Result<Value, E> {
        Ok(Value::String(v.to_string()))
    }

    fn visit_string<E>(self, v: String) -> Result<Value, E> {
        Ok(Value::String(v))
    }

    fn visit_unit<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }

    fn visit_none<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut out = Vec::new();
        loop {
            match seq.next_element_seed(self) {
                Ok(Some(v)) => out.push(v),
                Ok(None) => return Ok(Value::Array(out)),
                Err(e) => {
                    self.path.borrow_mut().push(Seg::Index(out.len()));
                    return Err(e);
                }
            }
        }
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut out = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            match map.next_value_seed(self) {
                Ok(v) => {
                    if out.contains_key(&key) {
                        self.path.borrow_mut().push(Seg::Key(key));
                        return Err(A::Error::custom("duplicate key"));
                    }
                    out.insert(key, v);
                }
                Err(e) => {
                    self.path.borrow_mut().push(Seg::Key(key));
                    return Err(e);
                }
            }
        }
        Ok(Value::Object(out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overflowing_number_is_located() {
        let f = parse(r#"{"contacts": [{"mu": 0.5}, {"mu": 1e999}]}"#).unwrap_err();
        assert_eq!(render_path(&f.path), "contacts[1].mu");
        assert!(f.message.contains("number out of range"), "{}", f.message);
    }

    #[test]
    fn duplicate_keys_are_rejected() {
        let f = parse(r#"{"wrench": [1], "wrench": [2]}"#).unwrap_err();
        assert_eq!(render_path(&f.path), "wrench");
        assert!(f.message.contains("duplicate"));
    }

    #[test]
    fn good_text_parses_like_serde_json() {
        let t = r#"{"a": [1, -2, 3.5e-3, true, null, "x"], "b": {"c": []}}"#;
        assert_eq!(parse(t).unwrap(), serde_json::from_str::<Value>(t).unwrap());
        assert!(parse("{} x").is_err());
    }
}
