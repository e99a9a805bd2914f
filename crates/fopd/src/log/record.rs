//! The record types: what the server thread queues ([`Record`]) and the JSON forms logged
//! on `/fopd/request` and `/fopd/response` ([`LogRequest`], [`LogResponse`]), which
//! `fop replay` reads back.

use serde::{Deserialize, Serialize};

use crate::config::{Config, effective_settings};
use crate::msg::{self, Code, ContactMsg, Request, Response, kind};

/// One handled request and its response, copied by the server thread.
pub struct Record {
    /// Daemon-wide running number of the request.
    pub id: u64,
    /// Receive time, nanoseconds since the Unix epoch.
    pub t_ns: u64,
    /// Receive-to-response-sent time on the server.
    pub handle_ns: u64,
    /// iceoryx2 id of the client port.
    pub client: u128,
    /// The request (contacts only for register requests, and only if the length is valid).
    pub request: Request,
    /// The contact count as sent on the wire (may be garbage).
    pub contacts_len: u64,
    /// The response.
    pub response: Response,
}

/// A number that survives JSON: finite values are numbers, NaN and ±∞ are the strings
/// `"NaN"`, `"inf"`, `"-inf"` (JSON has no non-finite numbers; garbage requests have them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Num(pub f64);

impl Serialize for Num {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let v = self.0;
        if v.is_finite() {
            s.serialize_f64(v)
        } else if v.is_nan() {
            s.serialize_str("NaN")
        } else if v > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }
}

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Num, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            N(f64),
            S(String),
        }
        match Raw::deserialize(d)? {
            Raw::N(v) => Ok(Num(v)),
            Raw::S(s) => match s.as_str() {
                "NaN" => Ok(Num(f64::NAN)),
                "inf" => Ok(Num(f64::INFINITY)),
                "-inf" => Ok(Num(f64::NEG_INFINITY)),
                _ => Err(serde::de::Error::custom(format!("bad number {s:?}"))),
            },
        }
    }
}

pub(crate) fn nums<const N: usize>(a: &[f64; N]) -> [Num; N] {
    a.map(Num)
}

/// Solver settings as logged (after daemon defaults were applied).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LogSettings {
    /// Relative tolerance.
    pub rel_tol: Num,
    /// Absolute tolerance.
    pub abs_tol: Num,
    /// Newton step limit.
    pub max_newton_steps: u32,
    /// Warm start on.
    pub warm_start: bool,
    /// Upper target.
    pub upper_target: Option<Num>,
    /// Lower target.
    pub lower_target: Option<Num>,
}

/// A contact as logged.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LogContact {
    /// Contact point.
    pub position: [Num; 3],
    /// Inward normal.
    pub normal: [Num; 3],
    /// Tangent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tangent: Option<[Num; 3]>,
    /// Friction coefficient.
    pub mu: Num,
    /// Torsion coefficient (soft contacts).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torsion: Option<Num>,
    /// Normal force bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_normal: Option<Num>,
    /// Normal force bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_normal: Option<Num>,
}

impl LogContact {
    fn from_msg(c: &ContactMsg) -> Self {
        let f = c.to_contact();
        LogContact {
            position: nums(&f.position),
            normal: nums(&f.normal),
            tangent: f.tangent.as_ref().map(nums),
            mu: Num(f.mu),
            torsion: f.torsion.map(Num),
            max_normal: f.max_normal.map(Num),
            min_normal: f.min_normal.map(Num),
        }
    }

    /// Back to a library contact.
    pub fn to_contact(&self) -> fop::Contact {
        fop::Contact {
            position: self.position.map(|n| n.0),
            normal: self.normal.map(|n| n.0),
            tangent: self.tangent.map(|t| t.map(|n| n.0)),
            mu: self.mu.0,
            torsion: self.torsion.map(|n| n.0),
            max_normal: self.max_normal.map(|n| n.0),
            min_normal: self.min_normal.map(|n| n.0),
        }
    }
}

/// The grasp of a register request as logged.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LogGrasp {
    /// Objective name, or `code:<n>` for an unknown code.
    pub objective: String,
    /// Effective solver settings.
    pub settings: LogSettings,
    /// Contacts (at most the wire capacity).
    pub contacts: Vec<LogContact>,
    /// The contact count the client sent (may exceed `contacts.len()` for garbage).
    pub contacts_len: u64,
    /// Object box extents sent for the scene (absent if all zero).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_size: Option<[Num; 3]>,
}

/// A logged request (`/fopd/request`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LogRequest {
    /// Daemon-wide request number; the response has the same id.
    pub id: u64,
    /// Receive time, ns since the Unix epoch.
    pub t_ns: u64,
    /// Client port id (hex).
    pub client: String,
    /// `register`, `solve`, `unregister` or `kind:<n>`.
    pub kind: String,
    /// Client sequence number.
    pub seq: u64,
    /// Session handle sent.
    pub session: u64,
    /// Wrench.
    pub wrench: [Num; 6],
    /// Object pose in the world `[x, y, z, qx, qy, qz, qw]`, if the request carried one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<[Num; 7]>,
    /// Grasp (register only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp: Option<LogGrasp>,
    /// True for a registration repeated at the start of a rotated file.
    #[serde(default)]
    pub carried_over: bool,
}

/// The error part of a logged response.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LogErrorInfo {
    /// Field name (`mu`, `normal`, ...), if any.
    pub field: Option<String>,
    /// Contact index, if any.
    pub contact: Option<i64>,
    /// Message.
    pub message: String,
}

/// A logged response (`/fopd/response`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LogResponse {
    /// Same as the request's.
    pub id: u64,
    /// Receive time of the request.
    pub t_ns: u64,
    /// Client port id (hex).
    pub client: String,
    /// Echo.
    pub seq: u64,
    /// Session handle (new one for register).
    pub session: u64,
    /// Protocol code name (`ok`, `invalid`, ...).
    pub code: String,
    /// Solver status name (`optimal`, ...), `unsolved` if not solved.
    pub status: String,
    /// Objective value.
    pub value: Num,
    /// Certified lower bound.
    pub lower_bound: Num,
    /// Largest contact force norm.
    pub f_max: Num,
    /// Dual vector.
    pub dual: [Num; 6],
    /// Newton steps.
    pub newton_steps: u32,
    /// Phase I Newton steps.
    pub phase1_steps: u32,
    /// Warm started.
    pub warm_started: bool,
    /// Solve time on the server.
    pub solve_ns: u64,
    /// Receive-to-sent time on the server.
    pub handle_ns: u64,
    /// Per-contact global force (3) and moment (3).
    pub forces: Vec<[Num; 6]>,
    /// Why a request was rejected.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<LogErrorInfo>,
}

/// Name of a request kind.
pub fn kind_name(k: u32) -> String {
    match k {
        kind::REGISTER => "register".into(),
        kind::SOLVE => "solve".into(),
        kind::UNREGISTER => "unregister".into(),
        other => format!("kind:{other}"),
    }
}

/// Converts a record's request into its log form.
pub fn log_request(rec: &Record, cfg: &Config) -> LogRequest {
    let r = &rec.request;
    let grasp = (r.kind == kind::REGISTER).then(|| {
        let s = effective_settings(r, cfg);
        LogGrasp {
            objective: msg::objective_from_code(r.objective)
                .map_or_else(|| format!("code:{}", r.objective), |o| o.name().to_string()),
            settings: LogSettings {
                rel_tol: Num(s.rel_tol),
                abs_tol: Num(s.abs_tol),
                max_newton_steps: s.max_newton_steps,
                warm_start: s.warm_start,
                upper_target: s.upper_target.map(Num),
                lower_target: s.lower_target.map(Num),
            },
            contacts: r
                .contact_slice()
                .unwrap_or(&[])
                .iter()
                .map(LogContact::from_msg)
                .collect(),
            contacts_len: rec.contacts_len,
            object_size: r
                .object_size
                .iter()
                .any(|v| *v != 0.0)
                .then(|| nums(&r.object_size)),
        }
    });
    LogRequest {
        id: rec.id,
        t_ns: rec.t_ns,
        client: format!("{:032x}", rec.client),
        kind: kind_name(r.kind),
        seq: r.seq,
        session: r.session,
        wrench: nums(&r.wrench),
        pose: (r.flags & msg::FLAG_POSE != 0).then(|| nums(&r.pose)),
        grasp,
        carried_over: false,
    }
}

/// Converts a record's response into its log form.
pub fn log_response(rec: &Record) -> LogResponse {
    let r = &rec.response;
    let code = r.code();
    let error = (code != Some(Code::Ok)).then(|| LogErrorInfo {
        field: msg::field_name(r.error_field).map(str::to_string),
        contact: (r.error_contact >= 0).then_some(i64::from(r.error_contact)),
        message: r.message().to_string(),
    });
    LogResponse {
        id: rec.id,
        t_ns: rec.t_ns,
        client: format!("{:032x}", rec.client),
        seq: r.seq,
        session: r.session,
        code: code.map_or_else(|| format!("code:{}", r.code), |c| c.name().to_string()),
        status: r
            .status()
            .map_or_else(|| format!("status:{}", r.status), |s| s.name().to_string()),
        value: Num(r.value),
        lower_bound: Num(r.lower_bound),
        f_max: Num(r.f_max),
        dual: nums(&r.dual),
        newton_steps: r.newton_steps,
        phase1_steps: r.phase1_steps,
        warm_started: r.warm_started != 0,
        solve_ns: r.solve_ns,
        handle_ns: rec.handle_ns,
        forces: r.force_slice().iter().map(nums).collect(),
        error,
    }
}
