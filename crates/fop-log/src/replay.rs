//! `fop replay`: re-solve every request of an fopd MCAP log with the current library.
//!
//! Requests are replayed in log order with one solver per session, exactly as the daemon
//! did: every request goes through the daemon's own validation ([`crate::check`]), a
//! register builds its solver and solves once, each solve sets the wrench and solves
//! warm-started, so the same library gives the same answers. A request the daemon rejected
//! is rejected again, and must be rejected with the same code, field and contact; answers
//! that depend on the daemon's state then (an unknown session, a full server) are counted as
//! protocol-only. Reported: every difference in protocol outcome, rejected field or solver
//! status, and every value difference beyond the tolerance, plus the distributions of Newton
//! steps and solve time, logged versus replayed.
//!
//! The report counts as the demo and the exports do: requests by kind (`register`, `solve`,
//! `unregister`); the *solves* are the `solve` requests, with their logged statuses and their
//! Newton step and solve time distributions. A register also solves its grasp once; those
//! answers are compared like the solves but counted with the registers, apart from the solve
//! statistics (a register's cold first solve would otherwise be the slowest "solve").
//!
//! Files are read with [`crate::read`], which checks every length and CRC: each file is
//! reported as complete, in progress, cut off (with the time of the last good record) or
//! corrupt (with the byte offset), and only its intact part is replayed.
//!
//! [`replay_files_with`] also feeds an [`crate::export::Exporter`] (CSV, JSON Lines or a
//! ROS 2 bag) with the logged records it reads.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::check::{Accepted, Rejection, check_request};
use crate::read::{FileState, format_utc, read_log};
use crate::record::{LogRequest, LogResponse};
use crate::stats::Percentiles;
use crate::wire::Code;
use crate::{LogError, TOPIC_REQUEST, TOPIC_RESPONSE};

/// Replay settings.
#[derive(Clone, Debug)]
pub struct ReplayOptions {
    /// Allowed relative value difference (both answers are only certified to their own
    /// tolerance, so the default is twice the solver's default `rel_tol`).
    pub rel_tol: f64,
    /// Allowed absolute value difference.
    pub abs_tol: f64,
    /// How many mismatches to list in full.
    pub max_listed: usize,
}

impl ReplayOptions {
    /// Checks the tolerances: finite and non-negative (a NaN tolerance would pass every
    /// difference).
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [("rel_tol", self.rel_tol), ("abs_tol", self.abs_tol)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{name}: must be a finite number >= 0, got {v}"));
            }
        }
        Ok(())
    }
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions {
            rel_tol: 2.0 * fop::Settings::default().rel_tol,
            abs_tol: 1e-9,
            max_listed: 20,
        }
    }
}

/// One difference between the log and the replay.
#[derive(Clone, Debug, Serialize)]
pub struct Mismatch {
    /// Request id in the log.
    pub id: u64,
    /// Session.
    pub session: u64,
    /// Request kind.
    pub kind: String,
    /// What differs.
    pub what: String,
    /// Logged outcome (`code/status value`).
    pub logged: String,
    /// Replayed outcome.
    pub replayed: String,
}

/// What one file turned out to be.
#[derive(Clone, Debug, Serialize)]
pub struct FileReport {
    /// The file.
    pub path: PathBuf,
    /// Complete, in progress, cut off or corrupt.
    pub state: FileState,
    /// Byte offset of the cut or the corruption.
    pub offset: Option<u64>,
    /// What is wrong, if anything.
    pub problem: Option<String>,
    /// Log time of the last intact record (ns since the Unix epoch).
    pub last_good_ns: Option<u64>,
    /// Requests read from the file (carried-over registrations included).
    pub requests: u64,
}

/// The replay report (also the `--json` output).
#[derive(Clone, Debug, Default, Serialize)]
pub struct ReplayReport {
    /// Files read.
    pub files: Vec<PathBuf>,
    /// What each file turned out to be, in order.
    pub file_states: Vec<FileReport>,
    /// True if every file is complete (finished by the writer, every check passed).
    pub complete: bool,
    /// True if some file is corrupt (a CRC or structure check failed).
    pub corrupt: bool,
    /// Requests in the log (carried-over registrations of rotated files not counted).
    pub requests: u64,
    /// Requests by kind (`register`, `solve`, `unregister`, or whatever unknown kind a
    /// rejected request had).
    pub kinds: BTreeMap<String, u64>,
    /// `solve` requests.
    pub solves: u64,
    /// `register` requests.
    pub registers: u64,
    /// Requests with a logged response that were re-solved and compared.
    pub compared: u64,
    /// Requests answered at protocol level (unknown session, too many contacts, server
    /// full, bad kind): nothing to re-solve, counted here.
    pub protocol_only: u64,
    /// Requests whose session was not in the log (file started mid-session) or had no
    /// logged response.
    pub unreplayable: u64,
    /// Requests whose outcome differs.
    pub mismatches: u64,
    /// The first mismatches.
    pub mismatch_list: Vec<Mismatch>,
    /// Logged outcomes of the `solve` requests: the solver's status name (`optimal`, …) when
    /// the daemon answered `ok`, else the response code (`invalid`, …), or `no response`.
    /// They add up to [`ReplayReport::solves`].
    pub statuses: BTreeMap<String, u64>,
    /// Logged outcomes of the `register` requests (the status of the first solve), as
    /// [`ReplayReport::statuses`]; they add up to [`ReplayReport::registers`].
    pub register_statuses: BTreeMap<String, u64>,
    /// Logged outcomes of the other requests, keyed `kind outcome` (`unregister ok`).
    pub other_outcomes: BTreeMap<String, u64>,
    /// Newton steps per solve (`solve` requests), as logged.
    pub newton_steps_logged: Percentiles,
    /// Newton steps per solve, replayed.
    pub newton_steps_replayed: Percentiles,
    /// Histogram of replayed Newton steps of the solves.
    pub newton_steps_histogram: BTreeMap<u32, u64>,
    /// Server solve time of the solves as logged (µs).
    pub solve_us_logged: Percentiles,
    /// Solve time of the solves in this replay (µs).
    pub solve_us_replayed: Percentiles,
}

/// Replay failure.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The options are out of range.
    #[error("replay options: {0}")]
    Options(String),
    /// Reading the file failed.
    #[error(transparent)]
    Log(#[from] LogError),
    /// A message is not a valid fopd log message.
    #[error("{file}: bad {topic} message #{index}: {message}")]
    Decode {
        /// File.
        file: PathBuf,
        /// Topic.
        topic: &'static str,
        /// Message index in the topic.
        index: usize,
        /// Parser message.
        message: String,
    },
    /// No fopd messages at all in an intact file.
    #[error("{0}: no fopd requests in this file")]
    Empty(PathBuf),
    /// Writing the export failed.
    #[error(transparent)]
    Export(#[from] crate::export::ExportError),
}

fn decode<T: serde::de::DeserializeOwned>(
    file: &Path,
    topic: &'static str,
    raw: &[Vec<u8>],
) -> Result<Vec<T>, ReplayError> {
    raw.iter()
        .enumerate()
        .map(|(index, b)| {
            serde_json::from_slice(b).map_err(|e| ReplayError::Decode {
                file: file.to_path_buf(),
                topic,
                index,
                message: e.to_string(),
            })
        })
        .collect()
}

fn outcome(code: &str, status: &str, value: f64) -> String {
    if code == "ok" {
        format!("{status} {value}")
    } else {
        code.to_string()
    }
}

struct Replayer {
    opts: ReplayOptions,
    sessions: HashMap<u64, fop::Solver>,
    report: ReplayReport,
    steps_logged: Vec<f64>,
    steps_new: Vec<f64>,
    us_logged: Vec<f64>,
    us_new: Vec<f64>,
}

impl Replayer {
    fn mismatch(&mut self, q: &LogRequest, what: &str, logged: String, replayed: String) {
        self.report.mismatches += 1;
        if self.report.mismatch_list.len() < self.opts.max_listed {
            self.report.mismatch_list.push(Mismatch {
                id: q.id,
                session: q.session,
                kind: q.kind.clone(),
                what: what.to_string(),
                logged,
                replayed,
            });
        }
    }

    /// Compares a rejection of the replay with the logged response: the same code, the same
    /// field, the same contact.
    fn compare_rejection(&mut self, q: &LogRequest, r: &LogResponse, rej: &Rejection) {
        self.report.compared += 1;
        let replayed = format!("{}: {rej}", rej.code.name());
        if r.code != rej.code.name() {
            self.mismatch(q, "code", outcome(&r.code, &r.status, r.value.0), replayed);
            return;
        }
        let (field, contact) = r
            .error
            .as_ref()
            .map_or((None, None), |e| (e.field.as_deref(), e.contact));
        let logged = || {
            format!(
                "{}: {}",
                r.code,
                r.error.as_ref().map_or("", |e| e.message.as_str())
            )
        };
        if field != rej.field_name() {
            self.mismatch(q, "error field", logged(), replayed);
        } else if contact != rej.contact.map(|c| c as i64) {
            self.mismatch(q, "error contact", logged(), replayed);
        }
    }

    /// Compares a fresh solve with the logged response; the solve statistics take the
    /// answers of `solve` requests only (a register's first solve is counted with it).
    fn compare_solution(&mut self, q: &LogRequest, r: &LogResponse, sol: &fop::Solution, us: f64) {
        self.report.compared += 1;
        if q.kind == "solve" {
            self.steps_logged.push(f64::from(r.newton_steps));
            self.steps_new.push(f64::from(sol.steps.total()));
            *self
                .report
                .newton_steps_histogram
                .entry(sol.steps.total())
                .or_default() += 1;
            self.us_logged.push(r.solve_ns as f64 / 1e3);
            self.us_new.push(us);
        }
        let new_out = outcome("ok", sol.status.name(), sol.value);
        if r.code != "ok" {
            self.mismatch(q, "code", outcome(&r.code, &r.status, r.value.0), new_out);
        } else if r.status != sol.status.name() {
            self.mismatch(q, "status", outcome(&r.code, &r.status, r.value.0), new_out);
        } else if sol.status.has_feasible_forces() || sol.value.is_finite() {
            let (a, b) = (r.value.0, sol.value);
            let tol = self.opts.rel_tol * a.abs().max(b.abs()) + self.opts.abs_tol;
            if !((a - b).abs() <= tol || (a == b)) {
                self.mismatch(q, "value", outcome(&r.code, &r.status, a), new_out);
            }
        }
    }

    /// A registration repeated at the start of a rotated file: its solver is only needed
    /// when this file is replayed on its own.
    fn carried_over(&mut self, q: &LogRequest) {
        if q.kind != "register" || self.sessions.contains_key(&q.session) {
            return;
        }
        if let Some((fields, contacts, limits)) = q.fields()
            && let Ok(Accepted::Register(s)) = check_request(&fields, &contacts, &limits)
        {
            self.sessions.insert(q.session, *s);
        }
    }

    /// Counts the request and its logged outcome under its kind.
    fn count(&mut self, q: &LogRequest, r: Option<&LogResponse>) {
        let report = &mut self.report;
        report.requests += 1;
        *report.kinds.entry(q.kind.clone()).or_default() += 1;
        // What the daemon answered: the solver's status for a register or a solve it ran,
        // else the response code (`ok` for an unregister, `invalid`, …).
        let solving = matches!(q.kind.as_str(), "solve" | "register");
        let outcome = match r {
            None => "no response".to_string(),
            Some(r) if r.code == "ok" && solving => r.status.clone(),
            Some(r) => r.code.clone(),
        };
        match q.kind.as_str() {
            "solve" => {
                report.solves += 1;
                *report.statuses.entry(outcome).or_default() += 1;
            }
            "register" => {
                report.registers += 1;
                *report.register_statuses.entry(outcome).or_default() += 1;
            }
            other => {
                *report
                    .other_outcomes
                    .entry(format!("{other} {outcome}"))
                    .or_default() += 1;
            }
        }
    }

    fn request(&mut self, q: &LogRequest, r: Option<&LogResponse>) {
        self.count(q, r);
        let Some(r) = r else {
            self.report.unreplayable += 1;
            return;
        };
        if Code::from_name(&r.code).is_none_or(Code::depends_on_state) {
            // What the daemon's sessions and slots were then: nothing to re-check.
            if q.kind == "unregister" {
                self.sessions.remove(&q.session);
            }
            self.report.protocol_only += 1;
            return;
        }
        let Some((fields, contacts, limits)) = q.fields() else {
            self.report.unreplayable += 1;
            return;
        };
        match check_request(&fields, &contacts, &limits) {
            Err(rej) => self.compare_rejection(q, r, &rej),
            Ok(Accepted::Register(mut solver)) => {
                let t = Instant::now();
                let sol = solver.solve().clone();
                let us = t.elapsed().as_secs_f64() * 1e6;
                self.compare_solution(q, r, &sol, us);
                if r.code == "ok" {
                    self.sessions.insert(r.session, *solver);
                }
            }
            Ok(Accepted::Solve) => {
                let Some(mut solver) = self.sessions.remove(&q.session) else {
                    self.report.unreplayable += 1;
                    return;
                };
                match solver.set_wrench(fields.wrench) {
                    Err(e) => self.compare_rejection(q, r, &Rejection::setup(e)),
                    Ok(()) => {
                        let t = Instant::now();
                        let sol = solver.solve().clone();
                        let us = t.elapsed().as_secs_f64() * 1e6;
                        self.compare_solution(q, r, &sol, us);
                    }
                }
                self.sessions.insert(q.session, solver);
            }
            Ok(Accepted::Unregister) => {
                self.sessions.remove(&q.session);
                if r.code == "ok" {
                    self.report.protocol_only += 1;
                } else {
                    self.report.compared += 1;
                    self.mismatch(
                        q,
                        "code",
                        outcome(&r.code, &r.status, r.value.0),
                        "ok".to_string(),
                    );
                }
            }
        }
    }
}

/// Replays the files in order (rotated files of one run: pass them oldest first).
pub fn replay_files(paths: &[PathBuf], opts: &ReplayOptions) -> Result<ReplayReport, ReplayError> {
    replay_files_with(paths, opts, None)
}

/// Like [`replay_files`], and hands every logged request with its logged response to
/// `export` in log order (the exporter picks the solves; see [`crate::export`]). The
/// options must pass [`ReplayOptions::validate`].
pub fn replay_files_with(
    paths: &[PathBuf],
    opts: &ReplayOptions,
    mut export: Option<&mut crate::export::Exporter>,
) -> Result<ReplayReport, ReplayError> {
    opts.validate().map_err(ReplayError::Options)?;
    let mut rp = Replayer {
        opts: opts.clone(),
        sessions: HashMap::new(),
        report: ReplayReport {
            complete: true,
            ..ReplayReport::default()
        },
        steps_logged: Vec::new(),
        steps_new: Vec::new(),
        us_logged: Vec::new(),
        us_new: Vec::new(),
    };
    for path in paths {
        let read = read_log(path, &[TOPIC_REQUEST, TOPIC_RESPONSE])?;
        let mut topics = read.messages.into_iter();
        let raw_q = topics.next().unwrap_or_default();
        let raw_r = topics.next().unwrap_or_default();
        rp.report.complete &= read.state == FileState::Complete;
        rp.report.corrupt |= read.state == FileState::Corrupt;
        rp.report.file_states.push(FileReport {
            path: path.clone(),
            state: read.state,
            offset: read.offset,
            problem: read.problem,
            last_good_ns: read.last_good_ns,
            requests: raw_q.len() as u64,
        });
        if raw_q.is_empty() && read.state == FileState::Complete {
            return Err(ReplayError::Empty(path.clone()));
        }
        let reqs: Vec<LogRequest> = decode(path, TOPIC_REQUEST, &raw_q)?;
        let resps: Vec<LogResponse> = decode(path, TOPIC_RESPONSE, &raw_r)?;
        let by_id: HashMap<u64, &LogResponse> = resps.iter().map(|r| (r.id, r)).collect();
        for q in &reqs {
            let r = by_id.get(&q.id).copied();
            if let Some(x) = export.as_deref_mut() {
                x.record(q, r)?;
            }
            if q.carried_over {
                rp.carried_over(q);
            } else {
                rp.request(q, r);
            }
        }
        rp.report.files.push(path.clone());
    }
    rp.report.newton_steps_logged = Percentiles::of(&mut rp.steps_logged);
    rp.report.newton_steps_replayed = Percentiles::of(&mut rp.steps_new);
    rp.report.solve_us_logged = Percentiles::of(&mut rp.us_logged);
    rp.report.solve_us_replayed = Percentiles::of(&mut rp.us_new);
    Ok(rp.report)
}

/// The human-readable report.
pub fn format_report(r: &ReplayReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    for f in &r.file_states {
        let last = f
            .last_good_ns
            .map_or_else(|| "no record".to_string(), format_utc);
        let at = f.offset.map_or(String::new(), |o| format!(" at byte {o}"));
        let why = f.problem.as_deref().unwrap_or("");
        let line = match f.state {
            FileState::Complete => "complete".to_string(),
            FileState::InProgress => format!(
                "in progress (a running fopd is writing it): read up to its last flushed chunk, last record {last}"
            ),
            FileState::CutOff => format!(
                "cut off{at} ({why}): read up to its last complete chunk, last good record {last}"
            ),
            FileState::Corrupt => format!(
                "CORRUPT{at}: {why}; replayed only the intact records before it (last {last})"
            ),
        };
        let _ = writeln!(s, "file: {} — {line}", f.path.display());
    }
    let counts = |m: &BTreeMap<String, u64>| {
        let parts: Vec<String> = m.iter().map(|(k, v)| format!("{k} {v}")).collect();
        if parts.is_empty() {
            "none".to_string()
        } else {
            parts.join(", ")
        }
    };
    // The same words as the demo's `solves N: STATUSES` line and the export's `kind` column.
    let _ = writeln!(s, "requests {}: {}", r.requests, counts(&r.kinds));
    let _ = writeln!(s, "solves {}: {}", r.solves, counts(&r.statuses));
    let _ = writeln!(
        s,
        "registers {}: {} (each solves its grasp once; not in the solve statistics)",
        r.registers,
        counts(&r.register_statuses)
    );
    if !r.other_outcomes.is_empty() {
        let _ = writeln!(s, "other requests: {}", counts(&r.other_outcomes));
    }
    let _ = writeln!(
        s,
        "compared {}  protocol-only {}  unreplayable {}  mismatches {}",
        r.compared, r.protocol_only, r.unreplayable, r.mismatches
    );
    let p = |label: &str, unit: &str, p: &Percentiles, s: &mut String| {
        let _ = writeln!(
            s,
            "{label:<24} p50 {:>8.2}  p90 {:>8.2}  p99 {:>8.2}  p99.9 {:>8.2}  max {:>8.2} {unit}",
            p.p50, p.p90, p.p99, p.p999, p.max
        );
    };
    // Of the solves alone.
    p("Newton steps (logged)", "", &r.newton_steps_logged, &mut s);
    p(
        "Newton steps (replayed)",
        "",
        &r.newton_steps_replayed,
        &mut s,
    );
    p("solve time (logged)", "µs", &r.solve_us_logged, &mut s);
    p("solve time (replayed)", "µs", &r.solve_us_replayed, &mut s);
    let h: Vec<String> = r
        .newton_steps_histogram
        .iter()
        .map(|(k, v)| format!("{k}:{v}"))
        .collect();
    let _ = writeln!(s, "Newton step histogram (steps:count): {}", h.join(" "));
    for m in &r.mismatch_list {
        let _ = writeln!(
            s,
            "MISMATCH id {} session {} {} ({}): logged {} / replayed {}",
            m.id, m.session, m.kind, m.what, m.logged, m.replayed
        );
    }
    if r.mismatches as usize > r.mismatch_list.len() {
        let _ = writeln!(
            s,
            "... {} more",
            r.mismatches as usize - r.mismatch_list.len()
        );
    }
    s
}
