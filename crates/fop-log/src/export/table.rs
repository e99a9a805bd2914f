//! CSV and JSON Lines export: one row per logged solve.
//!
//! Columns, in order (the JSON Lines keys are the same names):
//!
//! | column | meaning |
//! |---|---|
//! | `t_ns` | receive time of the request, ns since the Unix epoch (exact) |
//! | `t_s` | the same in seconds since the first exported solve |
//! | `id` | daemon-wide request number |
//! | `session` | session handle |
//! | `kind` | `register` (the first solve of a grasp) or `solve` |
//! | `status` | solver status (`optimal`, `infeasible`, …) |
//! | `value`, `lower_bound` | objective value and certified lower bound |
//! | `f_max` | largest contact force norm |
//! | `newton_steps`, `phase1_steps` | Newton steps (all, and of phase I) |
//! | `warm_started` | `true` / `false` |
//! | `solve_us` | solve time on the server, µs |
//! | `wrench_fx` … `wrench_tz` | the external wrench of the request (object frame) |
//! | `c<i>_fx`, `c<i>_fy`, `c<i>_fz` | contact i's force, object frame |
//! | `c<i>_mx`, `c<i>_my`, `c<i>_mz` | contact i's moment (a soft contact's torque τ·n) |
//!
//! The CSV has contact columns for the largest grasp in the log; a row of a smaller grasp
//! leaves the rest empty, and so does a solve without forces (infeasible). Numbers are
//! written in the shortest form that reads back to the same f64; non-finite ones as `NaN`,
//! `inf`, `-inf` in CSV (what pandas and spreadsheets read) and `null` in JSON Lines.
//!
//! JSON Lines rows are written as they come; CSV rows are kept (in a compact form) until the
//! end, since the header depends on the largest grasp.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use super::{ExportError, ExportSummary, as_solve, io_error};
use crate::output::AtomicFile;
use crate::record::{LogRequest, LogResponse};

/// The fixed columns before the per-contact ones.
pub const FIXED_COLUMNS: [&str; 19] = [
    "t_ns",
    "t_s",
    "id",
    "session",
    "kind",
    "status",
    "value",
    "lower_bound",
    "f_max",
    "newton_steps",
    "phase1_steps",
    "warm_started",
    "solve_us",
    "wrench_fx",
    "wrench_fy",
    "wrench_fz",
    "wrench_tx",
    "wrench_ty",
    "wrench_tz",
];

/// The six column suffixes of a contact.
pub const CONTACT_SUFFIXES: [&str; 6] = ["fx", "fy", "fz", "mx", "my", "mz"];

/// Column name of component `k` of contact `i` (`c0_fx`).
pub fn contact_column(i: usize, k: usize) -> String {
    format!("c{i}_{}", CONTACT_SUFFIXES[k])
}

/// One solve, compactly.
struct Row {
    t_ns: u64,
    id: u64,
    session: u64,
    register: bool,
    status: String,
    value: f64,
    lower_bound: f64,
    f_max: f64,
    newton_steps: u32,
    phase1_steps: u32,
    warm_started: bool,
    solve_ns: u64,
    wrench: [f64; 6],
    forces: Vec<[f64; 6]>,
}

impl Row {
    fn of(q: &LogRequest, r: &LogResponse) -> Row {
        Row {
            t_ns: q.t_ns,
            id: q.id,
            session: r.session,
            register: q.kind == "register",
            status: r.status.clone(),
            value: r.value.0,
            lower_bound: r.lower_bound.0,
            f_max: r.f_max.0,
            newton_steps: r.newton_steps,
            phase1_steps: r.phase1_steps,
            warm_started: r.warm_started,
            solve_ns: r.solve_ns,
            wrench: q.wrench.map(|n| n.0),
            forces: super::held_forces(r),
        }
    }

    fn kind(&self) -> &'static str {
        if self.register { "register" } else { "solve" }
    }
}

/// A float as CSV: shortest round-trip form, `NaN`/`inf`/`-inf` when not finite.
fn csv_num(s: &mut String, v: f64) {
    if v.is_nan() {
        s.push_str("NaN");
    } else if v.is_infinite() {
        s.push_str(if v > 0.0 { "inf" } else { "-inf" });
    } else {
        let _ = write!(s, "{v:?}");
    }
}

fn json_num(v: f64) -> Value {
    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
}

/// A CSV or JSON Lines export in progress.
pub struct TableExport {
    path: PathBuf,
    guard: AtomicFile,
    out: BufWriter<File>,
    csv: bool,
    rows: Vec<Row>,
    first_ns: Option<u64>,
    registers: u64,
    solves: u64,
}

impl TableExport {
    /// The output file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Creates the temporary file beside `path`; `csv` selects CSV, else JSON Lines.
    pub fn create(path: &Path, csv: bool) -> Result<TableExport, ExportError> {
        let (guard, file) = AtomicFile::create(path)?;
        Ok(TableExport {
            path: path.to_path_buf(),
            guard,
            out: BufWriter::new(file),
            csv,
            rows: Vec::new(),
            first_ns: None,
            registers: 0,
            solves: 0,
        })
    }

    /// Takes one logged request/response pair; keeps it if it is a solve.
    pub fn record(&mut self, q: &LogRequest, r: Option<&LogResponse>) -> Result<(), ExportError> {
        let Some(s) = as_solve(q, r) else {
            return Ok(());
        };
        let row = Row::of(s.request, s.response);
        if row.register {
            self.registers += 1;
        } else {
            self.solves += 1;
        }
        let t0 = *self.first_ns.get_or_insert(row.t_ns);
        if self.csv {
            self.rows.push(row);
            Ok(())
        } else {
            let mut line = serde_json::to_string(&json_row(&row, t0)).expect("JSON serializes");
            line.push('\n');
            self.out
                .write_all(line.as_bytes())
                .map_err(io_error(&self.path))
        }
    }

    /// Writes the CSV (header and rows) or flushes the JSON Lines, and closes the file.
    pub fn finish(mut self) -> Result<ExportSummary, ExportError> {
        if self.csv {
            self.write_csv().map_err(io_error(&self.path))?;
        }
        self.out.flush().map_err(io_error(&self.path))?;
        self.out
            .get_ref()
            .sync_all()
            .map_err(io_error(&self.path))?;
        drop(self.out);
        self.guard.commit()?;
        Ok(ExportSummary {
            path: self.path,
            rows: self.registers + self.solves,
            registers: self.registers,
            solves: self.solves,
            messages: 0,
        })
    }

    fn write_csv(&mut self) -> std::io::Result<()> {
        let contacts = self.rows.iter().map(|r| r.forces.len()).max().unwrap_or(0);
        let mut header: Vec<String> = FIXED_COLUMNS.iter().map(|c| c.to_string()).collect();
        for i in 0..contacts {
            header.extend((0..6).map(|k| contact_column(i, k)));
        }
        writeln!(self.out, "{}", header.join(","))?;
        let t0 = self.first_ns.unwrap_or(0);
        let mut s = String::new();
        for row in &self.rows {
            s.clear();
            let _ = write!(
                s,
                "{},{},{},{},{},{},",
                row.t_ns,
                (row.t_ns - t0) as f64 / 1e9,
                row.id,
                row.session,
                row.kind(),
                row.status
            );
            for v in [row.value, row.lower_bound, row.f_max] {
                csv_num(&mut s, v);
                s.push(',');
            }
            let _ = write!(
                s,
                "{},{},{},{}",
                row.newton_steps,
                row.phase1_steps,
                row.warm_started,
                row.solve_ns as f64 / 1e3
            );
            for v in row.wrench {
                s.push(',');
                csv_num(&mut s, v);
            }
            for i in 0..contacts {
                for k in 0..6 {
                    s.push(',');
                    if let Some(f) = row.forces.get(i) {
                        csv_num(&mut s, f[k]);
                    }
                }
            }
            s.push('\n');
            self.out.write_all(s.as_bytes())?;
        }
        Ok(())
    }
}

fn json_row(row: &Row, t0: u64) -> Value {
    let mut m = Map::new();
    m.insert("t_ns".into(), row.t_ns.into());
    m.insert("t_s".into(), json_num((row.t_ns - t0) as f64 / 1e9));
    m.insert("id".into(), row.id.into());
    m.insert("session".into(), row.session.into());
    m.insert("kind".into(), row.kind().into());
    m.insert("status".into(), row.status.clone().into());
    m.insert("value".into(), json_num(row.value));
    m.insert("lower_bound".into(), json_num(row.lower_bound));
    m.insert("f_max".into(), json_num(row.f_max));
    m.insert("newton_steps".into(), row.newton_steps.into());
    m.insert("phase1_steps".into(), row.phase1_steps.into());
    m.insert("warm_started".into(), row.warm_started.into());
    m.insert("solve_us".into(), json_num(row.solve_ns as f64 / 1e3));
    for (k, v) in row.wrench.iter().enumerate() {
        m.insert(FIXED_COLUMNS[13 + k].into(), json_num(*v));
    }
    for (i, f) in row.forces.iter().enumerate() {
        for (k, v) in f.iter().enumerate() {
            m.insert(contact_column(i, k), json_num(*v));
        }
    }
    Value::Object(m)
}
