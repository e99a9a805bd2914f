//! The typed reader: one JSON text straight into a [`ProblemLine`], no `serde_json::Value`
//! tree, for the success case.
//!
//! It accepts exactly what the full reader ([`crate::json::parse`], then
//! `problem_file_from_value`) accepts with the first key of a corpus line being `problem`
//! or `reference` (or anything but a problem field), and gives the same problem, bit for
//! bit: the numbers go through the same serde_json number parser. It does not say *why* a
//! text is rejected — it only answers "not read" — so a caller falls back to the full
//! reader for the message. Everything the full reader rejects it rejects too: duplicate
//! keys anywhere (also inside a corpus line's `reference` and its other fields, which are
//! parsed and checked without being kept), numbers out of range anywhere, `null` where a
//! number belongs, unknown fields, missing fields, wrong lengths and types, trailing
//! characters, and (through [`crate::format::check_problem`]) bad values.
//!
//! The one valid document it leaves to the full reader: a corpus line whose *first* key is
//! a problem field (`{"name": …, "problem": …}`, which no tool writes).

use std::borrow::Cow;
use std::fmt;

use serde::de::{DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_json::Value;

use crate::format::{ProblemLine, WrenchBox, check_problem};

/// The error of a text the typed reader does not read; never shown to anyone.
fn no<E: serde::de::Error>() -> E {
    E::custom("not read by the typed reader")
}

/// Reads `text` (a whole JSON text: trailing characters are refused) into `out`, and a
/// corpus line's `reference` into `reference` when asked for (it is then built as a
/// `Value`; otherwise it is only checked). True when `out` holds the problem the full
/// reader would give; false otherwise (then `out` and `reference` hold anything).
pub(crate) fn read(
    text: &str,
    out: &mut ProblemLine,
    reference: Option<&mut Option<Value>>,
) -> bool {
    let mut de = serde_json::Deserializer::from_str(text);
    let top = Top { out, reference };
    if top.deserialize(&mut de).is_err() || de.end().is_err() {
        return false;
    }
    check_problem(
        out.problem.contacts.iter().cloned(),
        &out.problem.wrench,
        out.wrench_box.as_ref(),
    )
    .is_ok()
}

/// A key of the top-level object.
enum TopKey<'de> {
    /// A problem document's field.
    Field(Field),
    /// A corpus line's `problem`.
    Problem,
    /// A corpus line's `reference`.
    Reference,
    /// Anything else (ignored on a corpus line, unknown on a problem).
    Other(Cow<'de, str>),
}

/// A field of a problem document.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Field {
    Name,
    Contacts,
    Wrench,
    Objective,
    WrenchBox,
}

impl Field {
    fn of(s: &str) -> Option<Self> {
        Some(match s {
            "name" => Self::Name,
            "contacts" => Self::Contacts,
            "wrench" => Self::Wrench,
            "objective" => Self::Objective,
            "wrench_box" => Self::WrenchBox,
            _ => return None,
        })
    }

    fn bit(self) -> u8 {
        1 << self as u8
    }
}

/// A field of a contact.
#[derive(Clone, Copy)]
enum ContactField {
    Position,
    Normal,
    Tangent,
    Mu,
    Torsion,
    MaxNormal,
    MinNormal,
}

impl ContactField {
    fn of(s: &str) -> Option<Self> {
        Some(match s {
            "position" => Self::Position,
            "normal" => Self::Normal,
            "tangent" => Self::Tangent,
            "mu" => Self::Mu,
            "torsion" => Self::Torsion,
            "max_normal" => Self::MaxNormal,
            "min_normal" => Self::MinNormal,
            _ => return None,
        })
    }
}

/// A field of a wrench box.
#[derive(Clone, Copy)]
enum BoxField {
    Lower,
    Upper,
}

impl BoxField {
    fn of(s: &str) -> Option<Self> {
        match s {
            "lower" => Some(Self::Lower),
            "upper" => Some(Self::Upper),
            _ => None,
        }
    }
}

/// A key looked up in a fixed set of names (`of`); any other key is refused.
struct Key<K>(fn(&str) -> Option<K>);

impl<'de, K> DeserializeSeed<'de> for Key<K> {
    type Value = K;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<K, D::Error> {
        d.deserialize_str(self)
    }
}

impl<K> Visitor<'_> for Key<K> {
    type Value = K;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a field name")
    }

    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<K, E> {
        (self.0)(v).ok_or_else(no)
    }
}

/// A key kept as text: borrowed from the input when it has no escapes.
struct AnyKey;

impl<'de> DeserializeSeed<'de> for AnyKey {
    type Value = Cow<'de, str>;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_str(self)
    }
}

impl<'de> Visitor<'de> for AnyKey {
    type Value = Cow<'de, str>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a key")
    }

    fn visit_borrowed_str<E>(self, v: &'de str) -> Result<Self::Value, E> {
        Ok(Cow::Borrowed(v))
    }

    fn visit_str<E>(self, v: &str) -> Result<Self::Value, E> {
        Ok(Cow::Owned(v.to_string()))
    }
}

/// The top-level key: a problem field, `problem`, `reference` or another.
struct TopKeySeed;

impl<'de> DeserializeSeed<'de> for TopKeySeed {
    type Value = TopKey<'de>;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        let k = AnyKey.deserialize(d)?;
        Ok(match &*k {
            "problem" => TopKey::Problem,
            "reference" => TopKey::Reference,
            s => match Field::of(s) {
                Some(f) => TopKey::Field(f),
                None => TopKey::Other(k),
            },
        })
    }
}

/// The whole document: a problem, or a corpus line `{"problem": …, "reference": …}`.
struct Top<'a> {
    out: &'a mut ProblemLine,
    reference: Option<&'a mut Option<Value>>,
}

impl<'de> DeserializeSeed<'de> for Top<'_> {
    type Value = ();

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for Top<'_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a problem object")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let Top { out, mut reference } = self;
        if let Some(r) = reference.as_deref_mut() {
            *r = None;
        }
        let first = map.next_key_seed(TopKeySeed)?.ok_or_else(no)?;
        if let TopKey::Field(f) = first {
            // A problem document (a corpus line has `problem` and no `contacts`; one whose
            // first key is a problem field is left to the full reader).
            let mut p = ProblemState::new(out);
            p.field(f, &mut map)?;
            while let Some(f) = map.next_key_seed(Key(Field::of))? {
                p.field(f, &mut map)?;
            }
            return p.finish();
        }
        // A corpus line: `problem` is read, `reference` kept when asked for, every other
        // value checked (duplicates, numbers in range) and dropped.
        let mut seen_problem = false;
        let mut seen_reference = false;
        let mut others: Vec<Cow<'de, str>> = Vec::new();
        let mut key = Some(first);
        while let Some(k) = key {
            match k {
                TopKey::Problem => {
                    if std::mem::replace(&mut seen_problem, true) {
                        return Err(no());
                    }
                    map.next_value_seed(ProblemSeed { out: &mut *out })?;
                }
                TopKey::Reference => {
                    if std::mem::replace(&mut seen_reference, true) {
                        return Err(no());
                    }
                    match reference.as_deref_mut() {
                        Some(r) => *r = Some(map.next_value_seed(crate::json::ValueSeed)?),
                        None => map.next_value_seed(Check)?,
                    }
                }
                // `contacts` beside `problem` makes it a problem with an unknown field.
                TopKey::Field(Field::Contacts) => return Err(no()),
                TopKey::Field(f) => {
                    other_key(&mut others, Cow::Borrowed(f.name()))?;
                    map.next_value_seed(Check)?;
                }
                TopKey::Other(s) => {
                    other_key(&mut others, s)?;
                    map.next_value_seed(Check)?;
                }
            }
            key = map.next_key_seed(TopKeySeed)?;
        }
        if seen_problem { Ok(()) } else { Err(no()) }
    }
}

impl Field {
    fn name(self) -> &'static str {
        match self {
            Self::Name => "name",
            Self::Contacts => "contacts",
            Self::Wrench => "wrench",
            Self::Objective => "objective",
            Self::WrenchBox => "wrench_box",
        }
    }
}

/// Records a key of a corpus line besides `problem` and `reference`; a repeated one is
/// refused.
fn other_key<'de, E: serde::de::Error>(
    others: &mut Vec<Cow<'de, str>>,
    k: Cow<'de, str>,
) -> Result<(), E> {
    if others.contains(&k) {
        return Err(no());
    }
    others.push(k);
    Ok(())
}

/// A problem object (the value of a corpus line's `problem`).
struct ProblemSeed<'a> {
    out: &'a mut ProblemLine,
}

impl<'de> DeserializeSeed<'de> for ProblemSeed<'_> {
    type Value = ();

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for ProblemSeed<'_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a problem object")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let mut p = ProblemState::new(self.out);
        while let Some(f) = map.next_key_seed(Key(Field::of))? {
            p.field(f, &mut map)?;
        }
        p.finish()
    }
}

/// A problem object being read: the fields seen so far.
struct ProblemState<'a> {
    out: &'a mut ProblemLine,
    seen: u8,
}

impl<'a> ProblemState<'a> {
    fn new(out: &'a mut ProblemLine) -> Self {
        out.name = None;
        out.objective = None;
        out.wrench_box = None;
        out.problem.contacts.clear();
        Self { out, seen: 0 }
    }

    fn field<'de, A: MapAccess<'de>>(&mut self, f: Field, map: &mut A) -> Result<(), A::Error> {
        if self.seen & f.bit() != 0 {
            return Err(no());
        }
        self.seen |= f.bit();
        let out = &mut *self.out;
        match f {
            Field::Name => out.name = map.next_value_seed(NameSeed)?,
            Field::Contacts => map.next_value_seed(Contacts {
                out: &mut out.problem.contacts,
            })?,
            Field::Wrench => out.problem.wrench = map.next_value()?,
            Field::Objective => out.objective = Some(map.next_value_seed(ObjectiveSeed)?),
            Field::WrenchBox => out.wrench_box = Some(map.next_value_seed(BoxSeed)?),
        }
        Ok(())
    }

    fn finish<E: serde::de::Error>(self) -> Result<(), E> {
        let required = Field::Contacts.bit() | Field::Wrench.bit();
        if self.seen & required != required {
            return Err(no());
        }
        self.out.problem.objective = self.out.objective.unwrap_or_default();
        Ok(())
    }
}

/// `name`: a string, or `null` for none.
struct NameSeed;

impl<'de> DeserializeSeed<'de> for NameSeed {
    type Value = Option<String>;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_any(self)
    }
}

impl Visitor<'_> for NameSeed {
    type Value = Option<String>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a string or null")
    }

    fn visit_str<E>(self, v: &str) -> Result<Self::Value, E> {
        Ok(Some(v.to_string()))
    }

    fn visit_string<E>(self, v: String) -> Result<Self::Value, E> {
        Ok(Some(v))
    }

    fn visit_unit<E>(self) -> Result<Self::Value, E> {
        Ok(None)
    }
}

/// `objective`: one of the objective names.
struct ObjectiveSeed;

impl<'de> DeserializeSeed<'de> for ObjectiveSeed {
    type Value = fop::Objective;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_str(self)
    }
}

impl Visitor<'_> for ObjectiveSeed {
    type Value = fop::Objective;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("an objective name")
    }

    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Self::Value, E> {
        fop::Objective::from_name(v).ok_or_else(no)
    }
}

/// `contacts`: an array of contact objects, appended to `out`.
struct Contacts<'a> {
    out: &'a mut Vec<fop::Contact>,
}

impl<'de> DeserializeSeed<'de> for Contacts<'_> {
    type Value = ();

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for Contacts<'_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("an array of contacts")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        while let Some(c) = seq.next_element_seed(ContactSeed)? {
            self.out.push(c);
        }
        Ok(())
    }
}

/// One contact object.
struct ContactSeed;

impl<'de> DeserializeSeed<'de> for ContactSeed {
    type Value = fop::Contact;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for ContactSeed {
    type Value = fop::Contact;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a contact object")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        fn once<T, E: serde::de::Error>(slot: &mut Option<T>, v: T) -> Result<(), E> {
            match slot.replace(v) {
                None => Ok(()),
                Some(_) => Err(no()),
            }
        }
        let mut position = None;
        let mut normal = None;
        let mut tangent = None;
        let mut mu = None;
        let mut torsion = None;
        let mut max_normal = None;
        let mut min_normal = None;
        while let Some(f) = map.next_key_seed(Key(ContactField::of))? {
            match f {
                ContactField::Position => once(&mut position, map.next_value()?)?,
                ContactField::Normal => once(&mut normal, map.next_value()?)?,
                ContactField::Tangent => once(&mut tangent, map.next_value()?)?,
                ContactField::Mu => once(&mut mu, map.next_value()?)?,
                ContactField::Torsion => once(&mut torsion, map.next_value()?)?,
                ContactField::MaxNormal => once(&mut max_normal, map.next_value()?)?,
                ContactField::MinNormal => once(&mut min_normal, map.next_value()?)?,
            }
        }
        Ok(fop::Contact {
            position: position.ok_or_else(no)?,
            normal: normal.ok_or_else(no)?,
            tangent,
            mu: mu.ok_or_else(no)?,
            torsion,
            max_normal,
            min_normal,
        })
    }
}

/// `wrench_box`: an object with `lower` and `upper`, 6 numbers each.
struct BoxSeed;

impl<'de> DeserializeSeed<'de> for BoxSeed {
    type Value = WrenchBox;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for BoxSeed {
    type Value = WrenchBox;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a wrench box")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        let mut lower = None;
        let mut upper = None;
        while let Some(f) = map.next_key_seed(Key(BoxField::of))? {
            let slot = match f {
                BoxField::Lower => &mut lower,
                BoxField::Upper => &mut upper,
            };
            if slot.replace(map.next_value()?).is_some() {
                return Err(no());
            }
        }
        Ok(WrenchBox {
            lower: lower.ok_or_else(no)?,
            upper: upper.ok_or_else(no)?,
        })
    }
}

/// Any JSON value, parsed and checked as the full reader checks it (no duplicate keys, every
/// number in range), and dropped.
#[derive(Clone, Copy)]
struct Check;

impl<'de> DeserializeSeed<'de> for Check {
    type Value = ();

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Check {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any JSON value")
    }

    fn visit_bool<E>(self, _: bool) -> Result<(), E> {
        Ok(())
    }

    fn visit_i64<E>(self, _: i64) -> Result<(), E> {
        Ok(())
    }

    fn visit_u64<E>(self, _: u64) -> Result<(), E> {
        Ok(())
    }

    fn visit_f64<E>(self, _: f64) -> Result<(), E> {
        Ok(())
    }

    fn visit_str<E>(self, _: &str) -> Result<(), E> {
        Ok(())
    }

    fn visit_unit<E>(self) -> Result<(), E> {
        Ok(())
    }

    fn visit_none<E>(self) -> Result<(), E> {
        Ok(())
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        while seq.next_element_seed(self)?.is_some() {}
        Ok(())
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        // Keys without escapes are compared in place (up to 8 without allocating).
        let mut inline: [&'de str; 8] = [""; 8];
        let mut n = 0;
        let mut spill: Vec<Cow<'de, str>> = Vec::new();
        while let Some(k) = map.next_key_seed(AnyKey)? {
            if inline[..n].contains(&&*k) || spill.contains(&k) {
                return Err(no());
            }
            match k {
                Cow::Borrowed(s) if n < inline.len() => {
                    inline[n] = s;
                    n += 1;
                }
                k => spill.push(k),
            }
            map.next_value_seed(self)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::format::{
        Entry, ProblemFile, read_problem_line, read_problem_line_by_value, read_problem_line_into,
        read_problems, read_problems_by_value,
    };

    /// Every number of a document as its bits, with the structure around them, so `-0.0`
    /// and `0.0` differ (`PartialEq` on f64 would not see it).
    fn bits(f: &ProblemFile) -> String {
        let b = |x: &f64| x.to_bits();
        let v = |a: &[f64]| a.iter().map(b).collect::<Vec<_>>();
        let mut s = format!("{:?} {:?} {:?}|", f.name, f.objective, v(&f.wrench));
        for c in &f.contacts {
            s += &format!(
                "{:?} {:?} {:?} {} {:?} {:?} {:?}|",
                v(&c.position),
                v(&c.normal),
                c.tangent.as_ref().map(|t| v(t)),
                b(&c.mu),
                c.torsion.as_ref().map(b),
                c.max_normal.as_ref().map(b),
                c.min_normal.as_ref().map(b)
            );
        }
        if let Some(w) = &f.wrench_box {
            s += &format!("{:?} {:?}", v(&w.lower), v(&w.upper));
        }
        s
    }

    /// Two entries are the same: line, reference, and the problem bit for bit or the same
    /// error.
    fn assert_same(fast: &Entry, slow: &Entry, what: &str) {
        assert_eq!(fast.line, slow.line, "{what}");
        assert_eq!(fast.reference, slow.reference, "{what}");
        match (&fast.problem, &slow.problem) {
            (Ok(a), Ok(b)) => assert_eq!(bits(a), bits(b), "{what}"),
            (a, b) => assert_eq!(a, b, "{what}"),
        }
    }

    /// `text` read every way there is, compared with the full reader.
    fn check_line(text: &str) {
        let slow = read_problem_line_by_value(7, text);
        assert_same(&read_problem_line(7, text), &slow, text);
        // Into a buffer holding a previous problem (a 3-contact box problem).
        let mut buf = ProblemLine::new();
        let prev = r#"{"name": "prev", "objective": "sum_force", "contacts": [{"position": [1, 2, 3], "normal": [0, 0, 1], "mu": 1, "torsion": 0.1}, {"position": [1, 2, 3], "normal": [0, 0, 1], "mu": 1}, {"position": [1, 2, 3], "normal": [0, 0, 1], "mu": 1}], "wrench": [1, 2, 3, 4, 5, 6], "wrench_box": {"lower": [0,0,0,0,0,0], "upper": [1,1,1,1,1,1]}}"#;
        read_problem_line_into(1, prev, &mut buf).unwrap();
        let into = read_problem_line_into(7, text, &mut buf);
        match (&into, &slow.problem) {
            (Ok(()), Ok(file)) => {
                assert_eq!(bits(&buf.to_file()), bits(file), "{text}");
                assert_eq!(buf.problem, file.to_problem(), "{text}");
                assert_eq!(
                    buf.problem.objective.name(),
                    file.objective().name(),
                    "{text}"
                );
            }
            (Err(a), Err(b)) => assert_eq!(a, b, "{text}"),
            (a, b) => panic!("{text}: into {a:?}, full reader {b:?}"),
        }
    }

    fn corpus_files() -> Vec<std::path::PathBuf> {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut files = Vec::new();
        for dir in ["tests/data", "examples/problems"] {
            for e in std::fs::read_dir(root.join(dir)).expect("the corpora exist") {
                let p = e.unwrap().path();
                if matches!(
                    p.extension().and_then(|e| e.to_str()),
                    Some("json" | "jsonl")
                ) {
                    files.push(p);
                }
            }
        }
        files.sort();
        assert!(files.len() >= 12, "{files:?}");
        files
    }

    #[test]
    fn every_corpus_line_is_read_by_the_typed_reader_exactly_as_by_the_full_one() {
        let mut lines = 0;
        for path in corpus_files() {
            let text = std::fs::read_to_string(&path).unwrap();
            let name = path.display().to_string();
            // Whole files: JSON Lines line by line, pretty-printed documents whole.
            let fast = read_problems(&text);
            let slow = read_problems_by_value(&text);
            assert_eq!(fast.len(), slow.len(), "{name}");
            assert!(!fast.is_empty(), "{name}");
            for (a, b) in fast.iter().zip(&slow) {
                assert!(b.problem.is_ok(), "{name}: {:?}", b.problem);
                assert_same(a, b, &name);
            }
            if name.ends_with(".json") {
                // A single document: the typed reader reads it whole, without falling back.
                let mut buf = ProblemLine::new();
                let mut reference = None;
                assert!(read(&text, &mut buf, Some(&mut reference)), "{name}");
                assert_eq!(
                    bits(&buf.to_file()),
                    bits(slow[0].problem.as_ref().unwrap())
                );
                continue;
            }
            for (i, line) in text.lines().enumerate() {
                if line.trim().is_empty() {
                    continue;
                }
                lines += 1;
                let tag = format!("{name}:{}", i + 1);
                // The typed reader accepts every line itself (the full reader is only for
                // errors), with and without the reference.
                let mut buf = ProblemLine::new();
                let mut reference = None;
                assert!(read(line, &mut buf, Some(&mut reference)), "{tag}");
                assert!(reference.is_some(), "{tag}");
                assert!(read(line, &mut buf, None), "{tag}");
                check_line(line);
            }
        }
        assert!(lines >= 600, "{lines}");
    }

    /// A valid contact and wrench to build documents from.
    const C: &str = r#"{"position": [0.05, 0, 0], "normal": [-1, 0, 0], "mu": 0.5}"#;
    const W: &str = r#"[0, 0, -9.81, 0, 0, 0]"#;

    /// Documents the full reader rejects or accepts for one reason or another: the
    /// malformed cases of the CLI's tests and more (each is checked to be read alike).
    fn cases() -> Vec<String> {
        let doc = |contacts: &str, rest: &str| {
            format!(r#"{{"contacts": [{contacts}], "wrench": {W}{rest}}}"#)
        };
        let contact = |fields: &str| {
            format!(r#"{{"position": [0.05, 0, 0], "normal": [-1, 0, 0], "mu": 0.5{fields}}}"#)
        };
        let c2 = |f: &str| format!("{C}, {}", contact(f));
        let good = doc(C, "");
        let corpus = |rest: &str| format!(r#"{{"problem": {good}{rest}}}"#);
        let mut v = vec![
            // The CLI's malformed cases (crates/fop-cli/tests/cli_malformed.rs).
            format!(r#"{{"contacts": [], "wrench": {W}}}"#),
            format!(r#"{{"wrench": {W}}}"#),
            format!(r#"{{"contacts": 3, "wrench": {W}}}"#),
            doc("7", ""),
            doc(r#"{"normal": [1, 0, 0], "mu": 0.5}"#, ""),
            doc(
                r#"{"position": [0, 0], "normal": [1, 0, 0], "mu": 0.5}"#,
                "",
            ),
            doc(
                r#"{"position": [0, "a", 0], "normal": [1, 0, 0], "mu": 0.5}"#,
                "",
            ),
            doc(r#"{"position": [0, 0, 0], "mu": 0.5}"#, ""),
            doc(
                &format!("{C}, {{\"position\": [0,0,0], \"normal\": [0, 0, 0], \"mu\": 0.5}}"),
                "",
            ),
            doc(
                r#"{"position": [0, 0, 0], "normal": [1, 0, null], "mu": 0.5}"#,
                "",
            ),
            doc(
                r#"{"position": [0, 0, 0], "normal": [1e999, 0, 0], "mu": 0.5}"#,
                "",
            ),
            doc(
                r#"{"position": [0, 0, 0], "normal": [1, 0, 0], "mu": 0.5, "normal": [0, 1, 0]}"#,
                "",
            ),
            doc(r#"{"position": [0, 0, 0], "normal": [1, 0, 0]}"#, ""),
            doc(&c2(", \"mu\": 0"), ""),
            doc(
                r#"{"position": [0, 0, 0], "normal": [1, 0, 0], "mu": 0}"#,
                "",
            ),
            doc(
                r#"{"position": [0, 0, 0], "normal": [1, 0, 0], "mu": -0.5}"#,
                "",
            ),
            doc(
                r#"{"position": [0, 0, 0], "normal": [1, 0, 0], "mu": "high"}"#,
                "",
            ),
            doc(
                r#"{"position": [0, 0, 0], "normal": [1, 0, 0], "mu": 1e400}"#,
                "",
            ),
            doc(&c2(", \"torsion\": 0"), ""),
            doc(&contact(", \"torsion\": -0.01"), ""),
            doc(&contact(", \"max_normal\": 2, \"min_normal\": 3"), ""),
            doc(&contact(", \"max_normal\": -1"), ""),
            doc(&contact(", \"min_normal\": -1"), ""),
            doc(&contact(", \"tangent\": [-2, 0, 0]"), ""),
            doc(&contact(", \"tangent\": [0, 0, 0]"), ""),
            doc(&contact(", \"tangent\": [0, 1, 0, 0]"), ""),
            doc(&contact(", \"muu\": 0.5"), ""),
            format!(r#"{{"contacts": [{C}]}}"#),
            format!(r#"{{"contacts": [{C}], "wrench": [0, 0, 1, 0, 0]}}"#),
            format!(r#"{{"contacts": [{C}], "wrench": [0, 0, 1, null, 0, 0]}}"#),
            format!(r#"{{"contacts": [{C}], "wrench": "down"}}"#),
            doc(C, r#", "objective": "min_force""#),
            doc(C, r#", "objective": 3"#),
            doc(C, r#", "frobnicate": true"#),
            doc(C, r#", "name": 5"#),
            doc(
                C,
                r#", "wrench_box": {"lower": [0,0,0,0,0,0], "upper": [1,1,-1,1,1,1]}"#,
            ),
            doc(C, r#", "wrench_box": {"lower": [0,0,0,0,0,0]}"#),
            r#"{"contacts": [{"position": [0, 0"#.to_string(),
            r#"[1, 2, 3]"#.to_string(),
            r#"{"contacts": [} "#.to_string(),
            // More: valid variants.
            good.clone(),
            doc(C, r#", "name": null"#),
            doc(C, r#", "name": "a \"quoted\" \u00e9 name""#),
            doc(C, r#", "objective": "sum_squares", "name": "x""#),
            doc(
                &contact(
                    ", \"tangent\": [0, 1, 0], \"torsion\": 0.01, \"max_normal\": 4, \"min_normal\": 1",
                ),
                r#", "wrench_box": {"upper": [1,1,1,1,1,1], "lower": [0,0,0,0,0,0]}"#,
            ),
            doc(&contact(", \"max_normal\": 2, \"min_normal\": 2"), ""),
            doc(
                r#"{"position": [-0, -0.0, 0e5], "normal": [18446744073709551616, -9223372036854775809, 1e-400], "mu": 12345678901234567890123}"#,
                "",
            ),
            format!(r#"{{"contacts": [{C}], "wrench": [-0.0, 0, -0, 1e-400, -1e-400, 5]}}"#),
            doc(
                r#"{"\u006du": 0.5, "position": [0, 0, 0], "normal": [1, 0, 0]}"#,
                "",
            ),
            format!(" \t{good}\t "),
            format!("\u{feff}{good}"),
            format!(r#"{{"wrench": {W}, "contacts": [{C}, {C}]}}"#),
            corpus(""),
            corpus(r#", "reference": {"status": "optimal", "value": 1.5}"#),
            format!(r#"{{"reference": {{"status": "infeasible"}}, "problem": {good}}}"#),
            corpus(r#", "reference": {"a": [1, {"b": null, "c": [true, false]}], "d": "e"}"#),
            corpus(r#", "reference": {"s": 1, "\u0073": 2}"#),
            corpus(
                r#", "reference": {"a": 1, "b": 2, "c": 3, "d": 4, "e": 5, "f": 6, "g": 7, "h": 8, "i": 9, "a": 10}"#,
            ),
            corpus(
                r#", "reference": {"a": 1, "b": 2, "c": 3, "d": 4, "e": 5, "f": 6, "g": 7, "h": 8, "i": 9, "j": 10}"#,
            ),
            corpus(r#", "extra": 1, "name": "ignored", "wrench": 3"#),
            format!(r#"{{"x": 1, "problem": {good}, "reference": {{}}}}"#),
            format!(r#"{{"name": "first", "problem": {good}}}"#),
            format!(r#"{{"wrench": 1, "problem": {good}}}"#),
            // Invalid variants.
            corpus(r#", "reference": {"s": 1, "s": 2}"#),
            corpus(r#", "reference": {"v": 1e999}"#),
            corpus(r#", "reference": {"v": [1, 2, -1e400]}"#),
            corpus(r#", "reference": {"status": "optimal"}, "reference": {}"#),
            corpus(r#", "extra": 1, "extra": 2"#),
            corpus(r#", "extra": 1, "\u0065xtra": 2"#),
            corpus(r#", "problem": {}"#),
            corpus(r#", "contacts": []"#),
            corpus(r#", "reference": {"#),
            corpus(r#", "reference": "x" trailing"#),
            format!(r#"{{"problem": {good}, "contacts": [{C}], "wrench": {W}}}"#),
            format!(r#"{{"problem": 5}}"#),
            format!(r#"{{"problem": {{"problem": {good}}}}}"#),
            format!(r#"{{"reference": {{}}}}"#),
            format!(r#"{{"contacts": [{C}], "wrench": {W}, "problem": {good}}}"#),
            format!("{good} x"),
            format!("{good}{good}"),
            format!("{good},"),
            "{}".to_string(),
            "".to_string(),
            "null".to_string(),
            "\"text\"".to_string(),
            doc(C, r#", "name": "a", "name": "b""#),
            doc(C, r#", "wrench": [0, 0, 0, 0, 0, 0]"#),
            doc(C, r#", "objective": null"#),
            doc(C, r#", "objective": "max_force", "objective": "max_force""#),
            doc(C, r#", "wrench_box": null"#),
            doc(
                C,
                r#", "wrench_box": {"lower": [0,0,0,0,0,0], "upper": [1,1,1,1,1,1], "lower": [0,0,0,0,0,0]}"#,
            ),
            doc(
                C,
                r#", "wrench_box": {"lower": [0,0,0,0,0,0], "upper": [1,1,1,1,1,1], "mid": 0}"#,
            ),
            doc(
                C,
                r#", "wrench_box": {"lower": [0,0,0,0,0], "upper": [1,1,1,1,1,1]}"#,
            ),
            doc(
                C,
                r#", "wrench_box": {"lower": [0,0,0,0,0,1e999], "upper": [1,1,1,1,1,1]}"#,
            ),
            doc(&contact(", \"tangent\": null"), ""),
            doc(&contact(", \"torsion\": null"), ""),
            doc(&contact(", \"max_normal\": \"4\""), ""),
            doc(&contact(", \"min_normal\": [1]"), ""),
            doc(
                &contact(", \"tangent\": [1, 0, 0], \"tangent\": [0, 1, 0]"),
                "",
            ),
            doc(&contact(", \"torsion\": 1, \"torsion\": 1"), ""),
            doc(&contact(", \"max_normal\": 1, \"max_normal\": 1"), ""),
            doc(&contact(", \"min_normal\": 1, \"min_normal\": 1"), ""),
            doc(
                r#"{"position": [0, 0, 0], "position": [0, 0, 0], "normal": [1, 0, 0], "mu": 1}"#,
                "",
            ),
            doc(
                r#"{"position": [0, 0, 0], "normal": [1, 0, 0], "mu": 1, "mu": 1}"#,
                "",
            ),
            doc(&contact(""), r#", "contacts": []"#),
            doc(&format!("{C},"), ""),
            doc(C, r#", "name": "\ud800""#),
            doc(C, r#", "name": "bad \x escape""#),
            format!(r#"{{"contacts": [{C}], "wrench": {W}, "objective": "sum_force" "#),
            format!(
                r#"{{"problem": {good}, "reference": {}{}}}"#,
                "[".repeat(200),
                "]".repeat(200)
            ),
        ];
        v.push(v[0].replace(": ", ":"));
        v
    }

    #[test]
    fn malformed_and_unusual_documents_are_read_as_the_full_reader_reads_them() {
        let cases = cases();
        assert!(cases.len() > 100);
        let good = format!(r#"{{"contacts": [{C}], "wrench": {W}}}"#);
        let mut errors = 0;
        for c in &cases {
            check_line(c);
            errors += read_problem_line_by_value(1, c).problem.is_err() as usize;
            // Inside a JSON Lines text, after a good line, and as a whole document.
            let text = format!("{good}\n\n{c}\n");
            let (fast, slow) = (read_problems(&text), read_problems_by_value(&text));
            assert_eq!(fast.len(), slow.len(), "{c}");
            for (a, b) in fast.iter().zip(&slow) {
                assert_same(a, b, c);
            }
            let (fast, slow) = (read_problems(c), read_problems_by_value(c));
            assert_eq!(fast.len(), slow.len(), "{c}");
            for (a, b) in fast.iter().zip(&slow) {
                assert_same(a, b, c);
            }
        }
        assert!(errors > 60, "{errors}");
    }

    /// Random edits of corpus lines (a character dropped, inserted or doubled, a span
    /// repeated): whatever the full reader makes of one, the typed reader makes the same.
    #[test]
    fn damaged_lines_are_read_as_the_full_reader_reads_them() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut lines = Vec::new();
        for f in [
            "grasp-soft.jsonl",
            "objectives-bounds.jsonl",
            "wrench-box.jsonl",
        ] {
            let text = std::fs::read_to_string(root.join("tests/data").join(f)).unwrap();
            lines.extend(text.lines().take(12).map(str::to_string));
        }
        let alphabet: Vec<char> = "{}[],:\"0123456789-+.eE nulltrue\\ux".chars().collect();
        let mut rng = ChaCha8Rng::seed_from_u64(18);
        let (mut ok, mut bad) = (0, 0);
        for line in &lines {
            for _ in 0..40 {
                let mut s: Vec<char> = line.chars().collect();
                for _ in 0..rng.random_range(1..3) {
                    let i = rng.random_range(0..s.len());
                    match rng.random_range(0..4) {
                        0 => {
                            s.remove(i);
                        }
                        1 => s.insert(i, alphabet[rng.random_range(0..alphabet.len())]),
                        2 => s.insert(i, s[i]),
                        _ => {
                            let j = (i + rng.random_range(1..40)).min(s.len());
                            let span: Vec<char> = s[i..j].to_vec();
                            s.splice(j..j, span);
                        }
                    }
                }
                let s: String = s.into_iter().collect();
                check_line(&s);
                match read_problem_line_by_value(1, &s).problem {
                    Ok(_) => ok += 1,
                    Err(_) => bad += 1,
                }
            }
        }
        // Both kinds are exercised.
        assert!(ok > 50 && bad > 500, "{ok} read, {bad} rejected");
    }
}
