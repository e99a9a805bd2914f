//! The problem file format of `docs/problem-format.md`: serde types, a reader with
//! validation that names the line, the contact and the field, and conversions to and from
//! [`fop::Problem`].
//!
//! Reading goes text → [`read_documents`] (one JSON object, possibly pretty-printed, or JSON
//! Lines) → [`problem_file_from_value`] (structure: types, lengths, unknown or missing
//! fields) → [`ProblemFile::validate`] (values: finite numbers, non-zero normals, μ > 0, …)
//! → [`ProblemFile::to_problem`]. The serde derives accept the same documents and exist for
//! writing and for callers embedding problems in their own messages; call
//! [`ProblemFile::validate`] after deserializing that way.
//!
//! JSON has no NaN or infinity. A number too large for f64 (`1e999`) is rejected with its
//! field named; `null` where a number belongs is rejected too (result files write non-finite
//! numbers as `null`, so a `null` here means the value was not finite).

use std::fmt;

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::json::{self, Seg, render_path};
use crate::typed;

/// A problem document: one grasp force optimization problem, exactly the fields of the spec.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemFile {
    /// Optional label, echoed in results.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// The contacts; at least one.
    pub contacts: Vec<ContactFile>,
    /// External wrench on the object (f_x, f_y, f_z, τ_x, τ_y, τ_z), torque about the
    /// global origin.
    pub wrench: [f64; 6],
    /// What to minimise; absent means `max_force`.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        with = "objective_name"
    )]
    pub objective: Option<fop::Objective>,
    /// Optional box of external wrenches for worst-case analysis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wrench_box: Option<WrenchBox>,
}

/// One contact of a problem document.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactFile {
    /// Contact point, global frame.
    pub position: [f64; 3],
    /// Surface normal pointing into the object; any non-zero length.
    pub normal: [f64; 3],
    /// Optional local x axis (projected onto the contact plane and normalised).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tangent: Option<[f64; 3]>,
    /// Coulomb friction coefficient, > 0.
    pub mu: f64,
    /// Soft contact: torsional coefficient γ > 0 (metres).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torsion: Option<f64>,
    /// Upper bound on the normal force.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_normal: Option<f64>,
    /// Lower bound on the normal force.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_normal: Option<f64>,
}

/// A box of external wrenches, component-wise `lower ≤ w ≤ upper`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WrenchBox {
    /// Lower corner.
    pub lower: [f64; 6],
    /// Upper corner.
    pub upper: [f64; 6],
}

/// A rejected document: where (line, contact, field) and why.
#[derive(Clone, Debug, PartialEq)]
pub struct FormatError {
    /// 1-based line of the input where the document (or the syntax error) is, if known.
    pub line: Option<usize>,
    /// Index of the offending contact, if the error is inside `contacts[i]`.
    pub contact: Option<usize>,
    /// Path of the offending field, e.g. `contacts[2].mu` or `wrench`; empty for the
    /// document as a whole.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(l) = self.line {
            write!(f, "line {l}: ")?;
        }
        if self.field.is_empty() {
            write!(f, "{}", self.reason)
        } else {
            write!(f, "{}: {}", self.field, self.reason)
        }
    }
}

impl std::error::Error for FormatError {}

impl FormatError {
    fn at(path: &[Seg], reason: impl Into<String>) -> Self {
        let contact = match path {
            [Seg::Key(k), Seg::Index(i), ..] if k == "contacts" => Some(*i),
            _ => None,
        };
        Self {
            line: None,
            contact,
            field: render_path(path),
            reason: reason.into(),
        }
    }

    /// The same error attributed to input line `line`.
    pub fn on_line(mut self, line: usize) -> Self {
        self.line = Some(line);
        self
    }
}

/// Top-level fields of a problem document, in spec order.
const PROBLEM_FIELDS: [&str; 5] = ["name", "contacts", "wrench", "objective", "wrench_box"];
/// Fields of a contact, in spec order.
const CONTACT_FIELDS: [&str; 7] = [
    "position",
    "normal",
    "tangent",
    "mu",
    "torsion",
    "max_normal",
    "min_normal",
];

/// Builds a validated [`fop::Problem`] from a JSON problem object (kept for the corpus
/// reader of the workspace tests).
pub fn problem_from_value(v: &Value) -> Result<fop::Problem, FormatError> {
    Ok(problem_file_from_value(v)?.to_problem())
}

/// Reads and validates a problem document from a JSON value.
pub fn problem_file_from_value(v: &Value) -> Result<ProblemFile, FormatError> {
    let mut path = Vec::new();
    let obj = object(v, &path, &PROBLEM_FIELDS)?;
    let name = match obj.get("name") {
        None | Some(Value::Null) => None,
        Some(Value::String(s)) => Some(s.clone()),
        Some(other) => {
            return Err(FormatError::at(
                &[key("name")],
                format!("must be a string, got {}", kind(other)),
            ));
        }
    };
    path.push(key("contacts"));
    let contacts_value = obj
        .get("contacts")
        .ok_or_else(|| FormatError::at(&path, "missing (a problem needs at least one contact)"))?;
    let list = contacts_value.as_array().ok_or_else(|| {
        FormatError::at(
            &path,
            format!("must be an array of contacts, got {}", kind(contacts_value)),
        )
    })?;
    let mut contacts = Vec::with_capacity(list.len());
    for (i, c) in list.iter().enumerate() {
        path.push(Seg::Index(i));
        contacts.push(contact_from_value(c, &mut path)?);
        path.pop();
    }
    path.pop();
    let wrench = numbers::<6>(required(obj, "wrench", &path)?, &[key("wrench")])?;
    let objective = match obj.get("objective") {
        None => None,
        Some(Value::String(s)) => Some(objective_from_name(s, &[key("objective")])?),
        Some(other) => {
            return Err(FormatError::at(
                &[key("objective")],
                format!("must be a string, got {}", kind(other)),
            ));
        }
    };
    let wrench_box = match obj.get("wrench_box") {
        None => None,
        Some(b) => {
            let p = [key("wrench_box")];
            let bo = object(b, &p, &["lower", "upper"])?;
            let lower = numbers::<6>(
                required(bo, "lower", &p)?,
                &[key("wrench_box"), key("lower")],
            )?;
            let upper = numbers::<6>(
                required(bo, "upper", &p)?,
                &[key("wrench_box"), key("upper")],
            )?;
            Some(WrenchBox { lower, upper })
        }
    };
    let file = ProblemFile {
        name,
        contacts,
        wrench,
        objective,
        wrench_box,
    };
    file.validate()?;
    Ok(file)
}

fn contact_from_value(v: &Value, path: &mut Vec<Seg>) -> Result<ContactFile, FormatError> {
    let obj = object(v, path, &CONTACT_FIELDS)?;
    let vec3 = |name: &str, path: &mut Vec<Seg>| -> Result<Option<[f64; 3]>, FormatError> {
        match obj.get(name) {
            None => Ok(None),
            Some(x) => {
                path.push(key(name));
                let r = numbers::<3>(x, path);
                path.pop();
                r.map(Some)
            }
        }
    };
    let scalar = |name: &str, path: &mut Vec<Seg>| -> Result<Option<f64>, FormatError> {
        match obj.get(name) {
            None => Ok(None),
            Some(x) => {
                path.push(key(name));
                let r = number(x, path);
                path.pop();
                r.map(Some)
            }
        }
    };
    let missing = |name: &str, path: &mut Vec<Seg>, what: &str| {
        path.push(key(name));
        let e = FormatError::at(path, format!("missing ({what})"));
        path.pop();
        e
    };
    let position = vec3("position", path)?
        .ok_or_else(|| missing("position", path, "the contact point, 3 numbers"))?;
    let normal = vec3("normal", path)?
        .ok_or_else(|| missing("normal", path, "the inward surface normal, 3 numbers"))?;
    let tangent = vec3("tangent", path)?;
    let mu = scalar("mu", path)?
        .ok_or_else(|| missing("mu", path, "the friction coefficient, a number > 0"))?;
    Ok(ContactFile {
        position,
        normal,
        tangent,
        mu,
        torsion: scalar("torsion", path)?,
        max_normal: scalar("max_normal", path)?,
        min_normal: scalar("min_normal", path)?,
    })
}

impl ProblemFile {
    /// Checks every value against the spec: at least one contact; all numbers finite;
    /// normals non-zero; tangents non-zero and not parallel to their normal; μ > 0;
    /// torsion > 0; max_normal > 0; min_normal ≥ 0 and ≤ max_normal; wrench box
    /// lower ≤ upper.
    pub fn validate(&self) -> Result<(), FormatError> {
        check_problem(
            self.contacts.iter().map(ContactFile::to_contact),
            &self.wrench,
            self.wrench_box.as_ref(),
        )
    }

    /// The objective, `max_force` when absent.
    pub fn objective(&self) -> fop::Objective {
        self.objective.unwrap_or_default()
    }

    /// The solver's problem. Does not validate: the solver's setup checks again, and
    /// [`ProblemFile::validate`] gives the file-level message.
    pub fn to_problem(&self) -> fop::Problem {
        fop::Problem {
            contacts: self.contacts.iter().map(ContactFile::to_contact).collect(),
            wrench: self.wrench,
            objective: self.objective(),
        }
    }

    /// The document of a solver problem (objective written out).
    pub fn from_problem(name: Option<String>, problem: &fop::Problem) -> Self {
        Self {
            name,
            contacts: problem.contacts.iter().map(ContactFile::from).collect(),
            wrench: problem.wrench,
            objective: Some(problem.objective),
            wrench_box: None,
        }
    }

    /// One JSON line (no trailing newline).
    pub fn to_json_line(&self) -> String {
        serde_json::to_string(self).expect("a problem file always serializes")
    }
}

impl ContactFile {
    /// Checks this contact's values (see [`ProblemFile::validate`]); `i` is its index.
    pub fn validate(&self, i: usize) -> Result<(), FormatError> {
        check_contact(i, &self.to_contact())
    }

    /// The solver's contact.
    pub fn to_contact(&self) -> fop::Contact {
        fop::Contact {
            position: self.position,
            normal: self.normal,
            tangent: self.tangent,
            mu: self.mu,
            torsion: self.torsion,
            max_normal: self.max_normal,
            min_normal: self.min_normal,
        }
    }
}

impl From<&fop::Contact> for ContactFile {
    fn from(c: &fop::Contact) -> Self {
        Self {
            position: c.position,
            normal: c.normal,
            tangent: c.tangent,
            mu: c.mu,
            torsion: c.torsion,
            max_normal: c.max_normal,
            min_normal: c.min_normal,
        }
    }
}

impl From<&ProblemFile> for fop::Problem {
    fn from(f: &ProblemFile) -> Self {
        f.to_problem()
    }
}

/// One document of an input text: where it starts and what it parsed to.
#[derive(Clone, Debug, PartialEq)]
pub struct Document {
    /// 1-based line where the document starts.
    pub line: usize,
    /// The JSON value, or why the text is not JSON.
    pub value: Result<Value, FormatError>,
}

/// Splits an input text into JSON documents: JSON Lines when there is more than one
/// non-blank line and the first is a complete JSON value on its own; otherwise a single
/// (possibly pretty-printed) JSON document. Blank lines are skipped; a UTF-8 byte-order
/// mark is ignored. Each JSON Lines line is parsed on its own, so one bad line does not
/// hide the others.
pub fn read_documents(text: &str) -> Vec<Document> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let lines: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| (i + 1, l))
        .collect();
    let Some(&(first_line, first)) = lines.first() else {
        return Vec::new();
    };
    let first_parsed = json::parse(first);
    if lines.len() == 1 || first_parsed.is_ok() {
        let mut docs = Vec::with_capacity(lines.len());
        docs.push(document(first_line, first_parsed));
        for &(line, l) in &lines[1..] {
            docs.push(document(line, json::parse(l)));
        }
        return docs;
    }
    // A multi-line document: parse the text from its first non-blank line.
    let start = text
        .lines()
        .take(first_line - 1)
        .map(|l| l.len() + 1)
        .sum::<usize>()
        .min(text.len());
    let parsed = json::parse(&text[start..]).map_err(|mut f| {
        f.line += first_line - 1;
        f
    });
    vec![document(first_line, parsed)]
}

fn document(line: usize, parsed: Result<Value, json::ParseFailure>) -> Document {
    Document {
        line,
        value: parsed.map_err(|f| {
            let err_line = if f.line > 0 { line + f.line - 1 } else { line };
            // Overflow and duplicates are about a value; anything else is broken syntax.
            let reason = if f.message.starts_with("number out of range") {
                format!(
                    "number out of range (not a finite f64) at column {}",
                    f.column
                )
            } else if f.message == "duplicate key" {
                "duplicate key (the value would be ambiguous)".to_string()
            } else {
                format!("invalid JSON: {} at column {}", f.message, f.column)
            };
            FormatError::at(&f.path, reason).on_line(err_line)
        }),
    }
}

/// A problem document and its position in the input.
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    /// 1-based line where the document starts.
    pub line: usize,
    /// The document, or why it was rejected (the error names this line).
    pub problem: Result<ProblemFile, FormatError>,
    /// The `reference` object when the line is a corpus line (`{"problem": …, "reference": …}`).
    pub reference: Option<Value>,
}

/// Reads every problem of an input text: as [`read_documents`] + [`problem_file_from_value`]
/// would, with each line of a JSON Lines input read straight into its problem (no
/// `serde_json::Value` tree; the full reader runs only to name what is wrong with a line).
/// A corpus line `{"problem": {...}, "reference": {...}}` is accepted too: its problem is
/// read and its reference returned alongside.
pub fn read_problems(text: &str) -> Vec<Entry> {
    let body = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = body
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| (i + 1, l));
    let Some((first_line, first)) = lines.next() else {
        return Vec::new();
    };
    let mut buf = ProblemLine::new();
    let (first_entry, complete) = line_entry(first_line, first, &mut buf);
    let mut rest = lines.peekable();
    if rest.peek().is_some() && !complete {
        // A multi-line document.
        return read_documents(text).into_iter().map(entry_of).collect();
    }
    let mut entries = vec![first_entry];
    entries.extend(rest.map(|(line, l)| line_entry(line, l, &mut buf).0));
    entries
}

/// The full reader alone: [`read_problems`] with every document through a `Value`, never
/// the typed reader. Both must give the same entries for every input (the unit tests and
/// the fuzz target `problem_reader` in `fuzz/` compare them); use [`read_problems`].
pub fn read_problems_by_value(text: &str) -> Vec<Entry> {
    read_documents(text).into_iter().map(entry_of).collect()
}

/// The full reader alone for one line: [`read_problem_line`] without the typed reader (for
/// the tests and the fuzz target that compare the two).
pub fn read_problem_line_by_value(line: usize, text: &str) -> Entry {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    entry_of(document(line, json::parse(text)))
}

/// One line of JSON Lines as an [`Entry`] (`buf` is scratch space), and whether the line is
/// a complete JSON value. The typed reader reads it; the full reader runs when the typed one
/// does not accept the line, for the message (or for the rare valid line it leaves over).
fn line_entry(line: usize, text: &str, buf: &mut ProblemLine) -> (Entry, bool) {
    let mut reference = None;
    if typed::read(text, buf, Some(&mut reference)) {
        let entry = Entry {
            line,
            problem: Ok(buf.to_file()),
            reference,
        };
        return (entry, true);
    }
    let parsed = json::parse(text);
    let complete = parsed.is_ok();
    (entry_of(document(line, parsed)), complete)
}

/// Whether `line` is a complete JSON value on its own: the first non-blank line of a JSON
/// Lines input is, that of a pretty-printed document is not (see [`read_documents`]).
pub fn is_complete_json(line: &str) -> bool {
    json::parse(line.strip_prefix('\u{feff}').unwrap_or(line)).is_ok()
}

/// Reads line `line` (1-based) of a JSON Lines input, `text`, as [`read_problems`] reads
/// each line of such an input: for reading a stream line by line.
/// [`read_problem_line_into`] reads into reused buffers instead.
pub fn read_problem_line(line: usize, text: &str) -> Entry {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    line_entry(line, text, &mut ProblemLine::new()).0
}

/// Reads line `line` (1-based) of a JSON Lines input, `text`, into `buf`, reusing its
/// buffers (the contacts' `Vec` keeps its capacity): the problem [`read_problem_line`]
/// gives, or the same error. A corpus line's `reference` is checked but not kept. On error
/// `buf` holds anything.
///
/// The text is read straight into the problem (no `serde_json::Value` tree); only when that
/// fails does the full reader run, to name the line, the contact and the field.
pub fn read_problem_line_into(
    line: usize,
    text: &str,
    buf: &mut ProblemLine,
) -> Result<(), FormatError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    if typed::read(text, buf, None) {
        return Ok(());
    }
    let file = entry_of(document(line, json::parse(text))).problem?;
    buf.set_file(&file);
    Ok(())
}

/// A problem document read into reusable buffers ([`read_problem_line_into`]): the solver's
/// problem and the rest of the document.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ProblemLine {
    /// Optional label, echoed in results.
    pub name: Option<String>,
    /// The objective as written (`None` when absent; [`ProblemLine::problem`] then has
    /// `max_force`).
    pub objective: Option<fop::Objective>,
    /// The solver's problem (what [`ProblemFile::to_problem`] gives).
    pub problem: fop::Problem,
    /// Optional box of external wrenches for worst-case analysis.
    pub wrench_box: Option<WrenchBox>,
}

impl ProblemLine {
    /// Empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// The problem document.
    pub fn to_file(&self) -> ProblemFile {
        ProblemFile {
            name: self.name.clone(),
            contacts: self
                .problem
                .contacts
                .iter()
                .map(ContactFile::from)
                .collect(),
            wrench: self.problem.wrench,
            objective: self.objective,
            wrench_box: self.wrench_box.clone(),
        }
    }

    /// Holds `file` (its contacts copied into the reused buffer).
    pub fn set_file(&mut self, file: &ProblemFile) {
        self.name.clone_from(&file.name);
        self.objective = file.objective;
        self.problem.contacts.clear();
        self.problem
            .contacts
            .extend(file.contacts.iter().map(ContactFile::to_contact));
        self.problem.wrench = file.wrench;
        self.problem.objective = file.objective();
        self.wrench_box.clone_from(&file.wrench_box);
    }
}

/// A document's problem (and reference, for a corpus line).
fn entry_of(d: Document) -> Entry {
    let line = d.line;
    match d.value {
        Err(e) => Entry {
            line,
            problem: Err(e),
            reference: None,
        },
        Ok(v) => {
            let (problem, reference) = split_corpus_line(&v);
            Entry {
                line,
                problem: problem_file_from_value(problem).map_err(|e| e.on_line(line)),
                reference: reference.cloned(),
            }
        }
    }
}

/// For a corpus line (an object with `problem` and no `contacts`), its problem and
/// reference; otherwise the value itself and no reference.
pub fn split_corpus_line(v: &Value) -> (&Value, Option<&Value>) {
    match v.as_object() {
        Some(o) if o.contains_key("problem") && !o.contains_key("contacts") => {
            (&o["problem"], o.get("reference"))
        }
        _ => (v, None),
    }
}

fn key(name: &str) -> Seg {
    Seg::Key(name.to_string())
}

/// The JSON kind of a value, for messages.
fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// `v` as an object whose keys are all in `allowed`.
fn object<'a>(
    v: &'a Value,
    path: &[Seg],
    allowed: &[&str],
) -> Result<&'a Map<String, Value>, FormatError> {
    let obj = v
        .as_object()
        .ok_or_else(|| FormatError::at(path, format!("must be a JSON object, got {}", kind(v))))?;
    for k in obj.keys() {
        if !allowed.contains(&k.as_str()) {
            let mut p = path.to_vec();
            p.push(key(k));
            return Err(FormatError::at(
                &p,
                format!("unknown field (expected one of {})", allowed.join(", ")),
            ));
        }
    }
    Ok(obj)
}

fn required<'a>(
    obj: &'a Map<String, Value>,
    name: &str,
    path: &[Seg],
) -> Result<&'a Value, FormatError> {
    obj.get(name).ok_or_else(|| {
        let mut p = path.to_vec();
        p.push(key(name));
        FormatError::at(&p, "missing")
    })
}

fn number(v: &Value, path: &[Seg]) -> Result<f64, FormatError> {
    match v {
        Value::Number(n) => n
            .as_f64()
            .ok_or_else(|| FormatError::at(path, "must be a finite number")),
        Value::Null => Err(FormatError::at(
            path,
            "must be a finite number, got null (null stands for a non-finite number)",
        )),
        other => Err(FormatError::at(
            path,
            format!("must be a number, got {}", kind(other)),
        )),
    }
}

fn numbers<const N: usize>(v: &Value, path: &[Seg]) -> Result<[f64; N], FormatError> {
    let a = v.as_array().ok_or_else(|| {
        FormatError::at(
            path,
            format!("must be an array of {N} numbers, got {}", kind(v)),
        )
    })?;
    if a.len() != N {
        return Err(FormatError::at(
            path,
            format!("must have {N} numbers, got {}", a.len()),
        ));
    }
    let mut out = [0.0; N];
    let mut p = path.to_vec();
    for (k, x) in a.iter().enumerate() {
        p.push(Seg::Index(k));
        out[k] = number(x, &p)?;
        p.pop();
    }
    Ok(out)
}

fn objective_from_name(s: &str, path: &[Seg]) -> Result<fop::Objective, FormatError> {
    fop::Objective::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = fop::Objective::ALL.iter().map(|o| o.name()).collect();
        FormatError::at(
            path,
            format!(
                "unknown objective \"{s}\" (expected one of {})",
                names.join(", ")
            ),
        )
    })
}

/// Checks a problem's values (see [`ProblemFile::validate`]) without allocating unless one is
/// wrong: the path of a field is only built for its error.
pub(crate) fn check_problem(
    contacts: impl ExactSizeIterator<Item = fop::Contact>,
    wrench: &[f64; 6],
    wrench_box: Option<&WrenchBox>,
) -> Result<(), FormatError> {
    if contacts.len() == 0 {
        return Err(FormatError::at(
            &[key("contacts")],
            "must have at least one contact",
        ));
    }
    for (i, c) in contacts.enumerate() {
        check_contact(i, &c)?;
    }
    finite_all(wrench, || vec![key("wrench")])?;
    if let Some(b) = wrench_box {
        finite_all(&b.lower, || vec![key("wrench_box"), key("lower")])?;
        finite_all(&b.upper, || vec![key("wrench_box"), key("upper")])?;
        for k in 0..6 {
            if b.upper[k] < b.lower[k] {
                return Err(FormatError::at(
                    &[key("wrench_box"), key("upper"), Seg::Index(k)],
                    format!("{} is below lower[{k}] = {}", b.upper[k], b.lower[k]),
                ));
            }
        }
    }
    Ok(())
}

/// Checks contact `i`'s values (see [`ProblemFile::validate`]); allocation-free unless one is
/// wrong.
pub(crate) fn check_contact(i: usize, c: &fop::Contact) -> Result<(), FormatError> {
    let at = |name: &'static str| move || vec![key("contacts"), Seg::Index(i), key(name)];
    finite_all(&c.position, at("position"))?;
    finite_all(&c.normal, at("normal"))?;
    let n_scale = max_abs(&c.normal);
    if n_scale == 0.0 {
        return Err(FormatError::at(
            &at("normal")(),
            "must not be zero (it gives the direction the finger pushes)",
        ));
    }
    if let Some(t) = &c.tangent {
        finite_all(t, at("tangent"))?;
        let t_scale = max_abs(t);
        if t_scale == 0.0 {
            return Err(FormatError::at(&at("tangent")(), "must not be zero"));
        }
        // Scale both to max-norm 1 so tiny or huge inputs neither underflow nor overflow.
        let n = c.normal.map(|x| x / n_scale);
        let t = t.map(|x| x / t_scale);
        let nn = dot(&n, &n);
        let tn = dot(&t, &n);
        let perp2 = dot(&t, &t) - tn * tn / nn;
        if perp2 <= 1e-18 * dot(&t, &t) {
            return Err(FormatError::at(
                &at("tangent")(),
                "must not be parallel to the normal (its projection onto the contact plane is zero)",
            ));
        }
    }
    positive(c.mu, at("mu"))?;
    if let Some(g) = c.torsion {
        positive(g, at("torsion"))?;
    }
    if let Some(m) = c.max_normal {
        positive(m, at("max_normal"))?;
    }
    if let Some(m) = c.min_normal {
        finite(m, at("min_normal"))?;
        if m < 0.0 {
            return Err(FormatError::at(
                &at("min_normal")(),
                format!("must not be negative, got {m}"),
            ));
        }
        if let Some(hi) = c.max_normal
            && m > hi
        {
            return Err(FormatError::at(
                &at("min_normal")(),
                format!("{m} is greater than max_normal = {hi}"),
            ));
        }
    }
    Ok(())
}

/// `x` is finite; `path` names the field (built only for the error).
fn finite(x: f64, path: impl FnOnce() -> Vec<Seg>) -> Result<(), FormatError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(FormatError::at(&path(), format!("must be finite, got {x}")))
    }
}

fn finite_all(v: &[f64], path: impl FnOnce() -> Vec<Seg>) -> Result<(), FormatError> {
    for (k, &x) in v.iter().enumerate() {
        if !x.is_finite() {
            let mut p = path();
            p.push(Seg::Index(k));
            return finite(x, || p);
        }
    }
    Ok(())
}

fn positive(x: f64, path: impl Fn() -> Vec<Seg>) -> Result<(), FormatError> {
    finite(x, &path)?;
    if x > 0.0 {
        Ok(())
    } else {
        Err(FormatError::at(
            &path(),
            format!("must be positive, got {x}"),
        ))
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// serde for `Option<fop::Objective>` as its file-format name.
mod objective_name {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};

    pub fn serialize<S: Serializer>(o: &Option<fop::Objective>, s: S) -> Result<S::Ok, S::Error> {
        match o {
            Some(o) => s.serialize_str(o.name()),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Option<fop::Objective>, D::Error> {
        let name = String::deserialize(d)?;
        fop::Objective::from_name(&name)
            .map(Some)
            .ok_or_else(|| D::Error::custom(format!("unknown objective \"{name}\"")))
    }
}
