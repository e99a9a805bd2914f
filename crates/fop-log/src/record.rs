//! The JSON forms of a logged request and response (`/fopd/request`, `/fopd/response`),
//! which `fop replay`, the exports and notebooks read back.
//!
//! A logged request keeps what the client sent as well as what the daemon made of it: the
//! raw wire values (flag bits, each contact's model and flags, the tolerances and step budget
//! as requested, `warm_start` as sent) and the daemon's [`LogLimits`], so that
//! [`LogRequest::fields`] gives back exactly the [`RequestFields`] the daemon checked and the
//! replay can check them again with the daemon's own function ([`crate::check`]). Logs
//! written before these were added still replay: the missing values are derived from the
//! effective settings, and the limits are then not checked.

use serde::{Deserialize, Serialize};

use crate::check::{Limits, effective_settings};
use crate::wire::{self, RequestFields, WireContact, kind};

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

/// Every element wrapped in [`Num`].
pub fn nums<const N: usize>(a: &[f64; N]) -> [Num; N] {
    a.map(Num)
}

fn raw<const N: usize>(a: &[Num; N]) -> [f64; N] {
    a.map(|n| n.0)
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
    /// Newton steps a warm start may take (absent in logs of daemons before it was sent:
    /// the library's default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_start_max_steps: Option<u32>,
    /// The interior-point method's name (`fop::Method::name`; absent in older logs: auto).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// Upper target.
    pub upper_target: Option<Num>,
    /// Lower target.
    pub lower_target: Option<Num>,
}

/// The register fields as the client sent them (0 = the daemon's default).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct LogRequested {
    /// Relative tolerance sent.
    pub rel_tol: Num,
    /// Absolute tolerance sent.
    pub abs_tol: Num,
    /// Newton step budget sent.
    pub max_newton_steps: u32,
    /// `warm_start` sent (0 or 1 are valid).
    pub warm_start: u32,
    /// The objective code sent.
    pub objective: u32,
    /// `warm_start_max_steps` sent (0 in older logs: the default).
    #[serde(default)]
    pub warm_start_max_steps: u32,
    /// The method code sent (0 in older logs: auto).
    #[serde(default)]
    pub method: u32,
}

/// The daemon limits a register was checked against (see [`Limits`]).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct LogLimits {
    /// Most contacts per grasp.
    pub max_contacts: usize,
    /// Most Newton steps per solve a client may ask for.
    pub newton_step_cap: u32,
    /// Default relative tolerance.
    pub rel_tol: Num,
    /// Default absolute tolerance.
    pub abs_tol: Num,
    /// Default Newton step limit.
    pub max_newton_steps: u32,
}

impl LogLimits {
    /// The logged form of `l`.
    pub fn of(l: &Limits) -> LogLimits {
        LogLimits {
            max_contacts: l.max_contacts,
            newton_step_cap: l.newton_step_cap,
            rel_tol: Num(l.rel_tol),
            abs_tol: Num(l.abs_tol),
            max_newton_steps: l.max_newton_steps,
        }
    }

    /// Back to [`Limits`].
    pub fn limits(&self) -> Limits {
        Limits {
            max_contacts: self.max_contacts,
            newton_step_cap: self.newton_step_cap,
            rel_tol: self.rel_tol.0,
            abs_tol: self.abs_tol.0,
            max_newton_steps: self.max_newton_steps,
        }
    }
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
    /// The contact model code sent (0 point, 1 soft; others were rejected).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<u32>,
    /// The contact flag bits sent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flags: Option<u32>,
}

impl LogContact {
    /// The logged form of a contact as sent.
    pub fn of(c: &WireContact) -> Self {
        let f = c.to_contact();
        LogContact {
            position: nums(&f.position),
            normal: nums(&f.normal),
            tangent: f.tangent.as_ref().map(nums),
            mu: Num(f.mu),
            torsion: f.torsion.map(Num),
            max_normal: f.max_normal.map(Num),
            min_normal: f.min_normal.map(Num),
            model: Some(c.model),
            flags: Some(c.flags),
        }
    }

    /// The contact as it was sent (model and flags derived from the optional fields in logs
    /// that predate them).
    pub fn wire(&self) -> WireContact {
        let flag = |set: bool, bit: u32| if set { bit } else { 0 };
        let derived_flags = flag(self.tangent.is_some(), wire::CONTACT_HAS_TANGENT)
            | flag(self.max_normal.is_some(), wire::CONTACT_HAS_MAX_NORMAL)
            | flag(self.min_normal.is_some(), wire::CONTACT_HAS_MIN_NORMAL);
        WireContact {
            position: raw(&self.position),
            normal: raw(&self.normal),
            tangent: self.tangent.as_ref().map_or([0.0; 3], raw),
            mu: self.mu.0,
            torsion: self.torsion.map_or(0.0, |n| n.0),
            max_normal: self.max_normal.map_or(0.0, |n| n.0),
            min_normal: self.min_normal.map_or(0.0, |n| n.0),
            model: self.model.unwrap_or(if self.torsion.is_some() {
                wire::MODEL_SOFT
            } else {
                wire::MODEL_POINT
            }),
            flags: self.flags.unwrap_or(derived_flags),
        }
    }

    /// Back to a library contact.
    pub fn to_contact(&self) -> fop::Contact {
        fop::Contact {
            position: raw(&self.position),
            normal: raw(&self.normal),
            tangent: self.tangent.as_ref().map(raw),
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
    /// The register fields as sent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub requested: Option<LogRequested>,
    /// The daemon's limits when it checked the request.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limits: Option<LogLimits>,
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
    /// The request flag bits sent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flags: Option<u32>,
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

/// The kind code of a logged kind name (`None` for a name this crate never writes).
pub fn kind_code(name: &str) -> Option<u32> {
    match name {
        "register" => Some(kind::REGISTER),
        "solve" => Some(kind::SOLVE),
        "unregister" => Some(kind::UNREGISTER),
        other => other.strip_prefix("kind:")?.parse().ok(),
    }
}

impl LogRequest {
    /// The logged form of a request the daemon received: `client` is its iceoryx2 port id,
    /// `contacts` the contacts sent with a register (within the capacity), `limits` the
    /// daemon's.
    pub fn new(
        id: u64,
        t_ns: u64,
        client: u128,
        req: &RequestFields,
        contacts: &[WireContact],
        limits: &Limits,
    ) -> LogRequest {
        let grasp = (req.kind == kind::REGISTER).then(|| {
            let s = effective_settings(req, limits);
            LogGrasp {
                objective: wire::objective_from_code(req.objective).map_or_else(
                    || format!("code:{}", req.objective),
                    |o| o.name().to_string(),
                ),
                settings: LogSettings {
                    rel_tol: Num(s.rel_tol),
                    abs_tol: Num(s.abs_tol),
                    max_newton_steps: s.max_newton_steps,
                    warm_start: s.warm_start,
                    warm_start_max_steps: Some(s.warm_start_max_steps),
                    method: Some(s.method.name().to_string()),
                    upper_target: s.upper_target.map(Num),
                    lower_target: s.lower_target.map(Num),
                },
                contacts: contacts.iter().map(LogContact::of).collect(),
                contacts_len: req.contacts_len,
                object_size: req
                    .object_size
                    .iter()
                    .any(|v| *v != 0.0)
                    .then(|| nums(&req.object_size)),
                requested: Some(LogRequested {
                    rel_tol: Num(req.rel_tol),
                    abs_tol: Num(req.abs_tol),
                    max_newton_steps: req.max_newton_steps,
                    warm_start: req.warm_start,
                    objective: req.objective,
                    warm_start_max_steps: req.warm_start_max_steps,
                    method: req.method,
                }),
                limits: Some(LogLimits::of(limits)),
            }
        });
        LogRequest {
            id,
            t_ns,
            client: format!("{client:032x}"),
            kind: kind_name(req.kind),
            seq: req.seq,
            session: req.session,
            flags: Some(req.flags),
            wrench: nums(&req.wrench),
            pose: (req.flags & wire::FLAG_POSE != 0).then(|| nums(&req.pose)),
            grasp,
            carried_over: false,
        }
    }

    /// The request as the daemon checked it: its fields, the contacts sent and the daemon's
    /// limits. `None` if the kind name is not one this crate writes. For logs without the raw
    /// values the effective ones stand in, and the limits are wide open (not checked).
    pub fn fields(&self) -> Option<(RequestFields, Vec<WireContact>, Limits)> {
        let kind = kind_code(&self.kind)?;
        let mut f = RequestFields {
            kind,
            seq: self.seq,
            session: self.session,
            flags: self.flags.unwrap_or(if self.pose.is_some() {
                wire::FLAG_POSE
            } else {
                0
            }),
            wrench: raw(&self.wrench),
            pose: self.pose.as_ref().map_or(wire::IDENTITY_POSE, raw),
            ..RequestFields::default()
        };
        let unchecked = Limits {
            max_contacts: wire::MAX_CONTACTS,
            newton_step_cap: u32::MAX,
            ..Limits::default()
        };
        let Some(g) = &self.grasp else {
            return Some((f, Vec::new(), unchecked));
        };
        let s = &g.settings;
        match &g.requested {
            Some(r) => {
                f.rel_tol = r.rel_tol.0;
                f.abs_tol = r.abs_tol.0;
                f.max_newton_steps = r.max_newton_steps;
                f.warm_start = r.warm_start;
                f.objective = r.objective;
                f.warm_start_max_steps = r.warm_start_max_steps;
                f.method = r.method;
            }
            None => {
                f.rel_tol = s.rel_tol.0;
                f.abs_tol = s.abs_tol.0;
                f.max_newton_steps = s.max_newton_steps;
                f.warm_start = u32::from(s.warm_start);
                f.warm_start_max_steps = s.warm_start_max_steps.unwrap_or(0);
                f.method = s
                    .method
                    .as_deref()
                    .and_then(fop::Method::from_name)
                    .map_or(0, wire::method_code);
                f.objective = fop::Objective::from_name(&g.objective)
                    .map(wire::objective_code)
                    .or_else(|| g.objective.strip_prefix("code:")?.parse().ok())
                    .unwrap_or(u32::MAX);
            }
        }
        f.upper_target = s.upper_target.map_or(f64::NAN, |n| n.0);
        f.lower_target = s.lower_target.map_or(f64::NAN, |n| n.0);
        f.object_size = g.object_size.as_ref().map_or([0.0; 3], raw);
        f.contacts_len = g.contacts_len;
        let limits = g.limits.as_ref().map_or(unchecked, LogLimits::limits);
        Some((f, g.contacts.iter().map(LogContact::wire).collect(), limits))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_logged_request_gives_back_what_was_sent() {
        let contacts = [
            WireContact {
                model: 7,
                flags: 0x9,
                ..WireContact::from_contact(&fop::Contact::point(
                    [0.1, 0.0, 0.0],
                    [-1.0, 0.0, 0.0],
                    0.5,
                ))
            },
            WireContact::from_contact(&fop::Contact::soft(
                [-0.1, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                0.5,
                0.01,
            )),
        ];
        let req = RequestFields {
            kind: kind::REGISTER,
            flags: 0xFFFF_FFFF,
            wrench: [0.0, 0.0, f64::NAN, 0.0, 0.0, 1.0],
            objective: 9,
            max_newton_steps: 12345,
            rel_tol: 0.0,
            abs_tol: 1e308,
            warm_start: 12345,
            warm_start_max_steps: 54321,
            method: 77,
            pose: [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0],
            object_size: [0.1, -1.0, 0.0],
            contacts_len: 2,
            ..RequestFields::default()
        };
        let limits = Limits {
            max_contacts: 20,
            newton_step_cap: 500,
            ..Limits::default()
        };
        let q = LogRequest::new(3, 4, 5, &req, &contacts, &limits);
        let text = serde_json::to_string(&q).unwrap();
        let back: LogRequest = serde_json::from_str(&text).unwrap();
        let (f, c, l) = back.fields().unwrap();
        assert_eq!(f.flags, req.flags);
        assert_eq!(f.objective, 9);
        assert_eq!(f.warm_start, 12345);
        assert_eq!((f.warm_start_max_steps, f.method), (54321, 77));
        assert_eq!(
            (f.rel_tol, f.abs_tol, f.max_newton_steps),
            (0.0, 1e308, 12345)
        );
        assert!(f.wrench[2].is_nan());
        assert_eq!(f.pose, req.pose);
        assert_eq!(f.object_size, req.object_size);
        assert_eq!(c[0].model, 7);
        assert_eq!(c[0].flags, 0x9);
        assert_eq!(c[1], contacts[1]);
        assert_eq!(l, limits);
    }
}
