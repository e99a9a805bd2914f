//! The daemon's validation of a request, shared by the daemon and `fop replay`.
//!
//! `fopd` runs [`check_request`] on every request it receives, before it looks at its own
//! state (sessions, free slots); `fop replay` runs the same function on every logged request.
//! A request the daemon rejected is therefore rejected again by the replay, with the same
//! code, field and contact, and a request the daemon accepted is accepted again; only
//! answers that depend on the daemon's state at that moment ([`Code::depends_on_state`]:
//! an unknown session, a full server, an unavailable resource) cannot be replayed.
//!
//! The checks, in order (the first failure is the answer):
//! 1. the request kind ([`Code::BadKind`]);
//! 2. request flag bits, then the pose if the pose flag is set;
//! 3. for a register: the contact count against the wire capacity and the daemon's limit
//!    ([`Code::TooManyContacts`]), the objective code, `warm_start`, the step budget against
//!    the daemon's cap, the method code, the warm start's step budget against the same cap, the scene's `object_size`, each contact's model and flag bits;
//! 4. for a register: the grasp and the effective settings (zeros replaced by the daemon's
//!    defaults) through `fop::Solver::new`, which runs `fop::Settings::validate` and names the
//!    contact and field of bad values.
//!
//! Nothing here allocates for a solve or an unregister; a register builds its solver.

use std::fmt;

use crate::wire::{
    self, Code, FIELD_FLAGS, FIELD_MODEL, FIELD_OBJECT_SIZE, FIELD_POSE, MAX_CONTACTS,
    RequestFields, WireContact, kind,
};

/// The daemon settings a request is checked against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Most contacts per grasp (at most [`MAX_CONTACTS`]).
    pub max_contacts: usize,
    /// Most Newton steps a register may ask for per solve.
    pub newton_step_cap: u32,
    /// Relative tolerance for a register that sends 0.
    pub rel_tol: f64,
    /// Absolute tolerance for a register that sends 0.
    pub abs_tol: f64,
    /// Newton step limit for a register that sends 0.
    pub max_newton_steps: u32,
}

impl Default for Limits {
    /// The limits of a daemon with its default configuration.
    fn default() -> Self {
        let s = fop::Settings::default();
        Limits {
            max_contacts: MAX_CONTACTS,
            newton_step_cap: 200,
            rel_tol: s.rel_tol,
            abs_tol: s.abs_tol,
            max_newton_steps: s.max_newton_steps,
        }
    }
}

/// Why a request was rejected (the message text is its `Display`).
#[derive(Clone, Debug, PartialEq)]
pub enum Reason {
    /// The kind is not register, solve or unregister.
    Kind,
    /// Unknown request flag bits.
    Flags(u32),
    /// A flagged pose that is not finite or has a zero quaternion.
    Pose,
    /// The contact count exceeds the wire capacity (a garbage length).
    ContactsLen,
    /// More contacts than the daemon's limit.
    TooManyContacts {
        /// Contacts sent.
        sent: usize,
        /// The daemon's limit.
        limit: usize,
    },
    /// An unknown objective code.
    Objective(u32),
    /// `warm_start` other than 0 or 1.
    WarmStart(u32),
    /// An unknown method code.
    Method(u32),
    /// A warm start's step budget above the daemon's cap.
    WarmStepCap {
        /// Steps asked for.
        asked: u32,
        /// The daemon's cap.
        cap: u32,
    },
    /// A step budget above the daemon's cap.
    StepCap {
        /// Steps asked for.
        asked: u32,
        /// The daemon's cap.
        cap: u32,
    },
    /// A negative or non-finite `object_size`.
    ObjectSize,
    /// An unknown contact model.
    Model {
        /// Contact index.
        contact: usize,
        /// The model code sent.
        model: u32,
    },
    /// Unknown contact flag bits.
    ContactFlags {
        /// Contact index.
        contact: usize,
        /// The unknown bits.
        bits: u32,
    },
    /// The library rejected the grasp or the settings.
    Setup(fop::SetupError),
}

/// A rejected request: what the daemon answers (code, `error_field`, `error_contact`) and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Rejection {
    /// The protocol code.
    pub code: Code,
    /// The wire `error_field` code (0: none).
    pub field: u32,
    /// The contact named, if any.
    pub contact: Option<usize>,
    /// Why (its `Display` is the message).
    pub reason: Reason,
}

impl Rejection {
    fn invalid(field: u32, contact: Option<usize>, reason: Reason) -> Rejection {
        Rejection {
            code: Code::Invalid,
            field,
            contact,
            reason,
        }
    }

    /// The rejection of a library setup error (bad grasp, wrench or settings).
    pub fn setup(e: fop::SetupError) -> Rejection {
        Rejection::invalid(wire::field_code(e.field), e.contact, Reason::Setup(e))
    }

    /// The name of the rejected field, as logged (`None` if the rejection names none).
    pub fn field_name(&self) -> Option<&'static str> {
        wire::field_name(self.field)
    }
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.reason {
            Reason::Kind => write!(f, "kind: unknown request kind"),
            Reason::Flags(bits) => write!(
                f,
                "flags: unknown bits {bits:#x} (known: 0x1 notify, 0x2 pose)"
            ),
            Reason::Pose => write!(f, "pose: must be finite with a non-zero quaternion"),
            Reason::ContactsLen => {
                write!(f, "contacts: length exceeds capacity {MAX_CONTACTS}")
            }
            Reason::TooManyContacts { sent, limit } => {
                write!(f, "contacts: {sent} contacts exceed the limit {limit}")
            }
            Reason::Objective(code) => write!(
                f,
                "objective: unknown code {code} (0 max_force, 1 sum_force, 2 sum_squares, 3 max_normal)"
            ),
            Reason::WarmStart(v) => write!(f, "warm_start: must be 0 or 1, got {v}"),
            Reason::Method(code) => write!(
                f,
                "method: unknown code {code} (0 auto, 1 primal_dual, 2 barrier)"
            ),
            Reason::WarmStepCap { asked, cap } => write!(
                f,
                "warm_start_max_steps: {asked} exceeds the daemon's cap {cap}"
            ),
            Reason::StepCap { asked, cap } => write!(
                f,
                "max_newton_steps: {asked} exceeds the daemon's cap {cap}"
            ),
            Reason::ObjectSize => write!(f, "object_size: must be finite and non-negative"),
            Reason::Model { contact, model } => write!(
                f,
                "contacts[{contact}].model: unknown model {model} (0 point, 1 soft)"
            ),
            Reason::ContactFlags { contact, bits } => write!(
                f,
                "contacts[{contact}].flags: unknown bits {bits:#x} (known: 0x7)"
            ),
            Reason::Setup(e) => write!(f, "{e}"),
        }
    }
}

/// What an accepted request asks for.
pub enum Accepted {
    /// A register: the solver for its grasp, built with the effective settings (not yet
    /// solved).
    Register(Box<fop::Solver>),
    /// A solve of a registered session (the wrench is checked by `Solver::set_wrench`).
    Solve,
    /// An unregister.
    Unregister,
}

/// The solver settings of a register request: its tolerances, step limits and method, with
/// zeros replaced by the daemon's (or, for the warm start's budget, the library's) defaults
/// (not validated: `Solver::new` does that).
pub fn effective_settings(req: &RequestFields, limits: &Limits) -> fop::Settings {
    let d = fop::Settings::default();
    fop::Settings {
        rel_tol: if req.rel_tol == 0.0 {
            limits.rel_tol
        } else {
            req.rel_tol
        },
        abs_tol: if req.abs_tol == 0.0 {
            limits.abs_tol
        } else {
            req.abs_tol
        },
        max_newton_steps: if req.max_newton_steps == 0 {
            limits.max_newton_steps
        } else {
            req.max_newton_steps
        },
        warm_start: req.warm_start == 1,
        warm_start_max_steps: if req.warm_start_max_steps == 0 {
            d.warm_start_max_steps
        } else {
            req.warm_start_max_steps
        },
        method: wire::method_from_code(req.method).unwrap_or(d.method),
        upper_target: (!req.upper_target.is_nan()).then_some(req.upper_target),
        lower_target: (!req.lower_target.is_nan()).then_some(req.lower_target),
    }
}

/// Checks a request as the daemon does (see the module docs). `contacts` are the contacts
/// sent with a register (`req.contacts_len` of them when that is within the capacity; they
/// are not looked at otherwise).
pub fn check_request(
    req: &RequestFields,
    contacts: &[WireContact],
    limits: &Limits,
) -> Result<Accepted, Rejection> {
    if !matches!(req.kind, kind::REGISTER | kind::SOLVE | kind::UNREGISTER) {
        return Err(Rejection {
            code: Code::BadKind,
            field: 0,
            contact: None,
            reason: Reason::Kind,
        });
    }
    check_common(req)?;
    match req.kind {
        kind::SOLVE => Ok(Accepted::Solve),
        kind::UNREGISTER => Ok(Accepted::Unregister),
        _ => check_register(req, contacts, limits).map(Accepted::Register),
    }
}

/// The fields every request kind carries: flag bits and the pose.
fn check_common(req: &RequestFields) -> Result<(), Rejection> {
    let unknown = req.flags & !wire::REQUEST_FLAGS;
    if unknown != 0 {
        return Err(Rejection::invalid(
            FIELD_FLAGS,
            None,
            Reason::Flags(unknown),
        ));
    }
    if req.flags & wire::FLAG_POSE != 0 {
        let p = &req.pose;
        let qn = (p[3] * p[3] + p[4] * p[4] + p[5] * p[5] + p[6] * p[6]).sqrt();
        if !(p.iter().all(|v| v.is_finite()) && qn > 1e-9 && qn.is_finite()) {
            return Err(Rejection::invalid(FIELD_POSE, None, Reason::Pose));
        }
    }
    Ok(())
}

fn check_register(
    req: &RequestFields,
    contacts: &[WireContact],
    limits: &Limits,
) -> Result<Box<fop::Solver>, Rejection> {
    let too_many = |reason| Rejection {
        code: Code::TooManyContacts,
        field: 0,
        contact: None,
        reason,
    };
    if req.contacts_len > MAX_CONTACTS as u64 {
        return Err(too_many(Reason::ContactsLen));
    }
    if contacts.len() > limits.max_contacts {
        return Err(too_many(Reason::TooManyContacts {
            sent: contacts.len(),
            limit: limits.max_contacts,
        }));
    }
    let setting = wire::field_code(fop::Field::Setting);
    let Some(objective) = wire::objective_from_code(req.objective) else {
        return Err(Rejection::invalid(
            setting,
            None,
            Reason::Objective(req.objective),
        ));
    };
    if req.warm_start > 1 {
        return Err(Rejection::invalid(
            setting,
            None,
            Reason::WarmStart(req.warm_start),
        ));
    }
    if req.max_newton_steps > limits.newton_step_cap {
        return Err(Rejection::invalid(
            setting,
            None,
            Reason::StepCap {
                asked: req.max_newton_steps,
                cap: limits.newton_step_cap,
            },
        ));
    }
    if wire::method_from_code(req.method).is_none() {
        return Err(Rejection::invalid(
            setting,
            None,
            Reason::Method(req.method),
        ));
    }
    if req.warm_start_max_steps > limits.newton_step_cap {
        return Err(Rejection::invalid(
            setting,
            None,
            Reason::WarmStepCap {
                asked: req.warm_start_max_steps,
                cap: limits.newton_step_cap,
            },
        ));
    }
    if !req.object_size.iter().all(|v| v.is_finite() && *v >= 0.0) {
        return Err(Rejection::invalid(
            FIELD_OBJECT_SIZE,
            None,
            Reason::ObjectSize,
        ));
    }
    for (i, c) in contacts.iter().enumerate() {
        if !matches!(c.model, wire::MODEL_POINT | wire::MODEL_SOFT) {
            return Err(Rejection::invalid(
                FIELD_MODEL,
                Some(i),
                Reason::Model {
                    contact: i,
                    model: c.model,
                },
            ));
        }
        let unknown = c.flags & !wire::CONTACT_FLAGS;
        if unknown != 0 {
            return Err(Rejection::invalid(
                FIELD_FLAGS,
                Some(i),
                Reason::ContactFlags {
                    contact: i,
                    bits: unknown,
                },
            ));
        }
    }
    let problem = fop::Problem {
        contacts: contacts.iter().map(WireContact::to_contact).collect(),
        wrench: req.wrench,
        objective,
    };
    fop::Solver::new(&problem, effective_settings(req, limits))
        .map(Box::new)
        .map_err(Rejection::setup)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn register(contacts: &[fop::Contact]) -> (RequestFields, Vec<WireContact>) {
        let c: Vec<WireContact> = contacts.iter().map(WireContact::from_contact).collect();
        let req = RequestFields {
            kind: kind::REGISTER,
            wrench: [0.0, 0.0, -9.81, 0.0, 0.0, 0.0],
            contacts_len: c.len() as u64,
            ..RequestFields::default()
        };
        (req, c)
    }

    fn hand() -> Vec<fop::Contact> {
        vec![
            fop::Contact::point([0.05, 0.0, 0.0], [-1.0, 0.0, 0.0], 0.5),
            fop::Contact::point([-0.05, 0.0, 0.0], [1.0, 0.0, 0.0], 0.5),
            fop::Contact::point([0.0, 0.05, 0.0], [0.0, -1.0, 0.0], 0.5),
        ]
    }

    fn reject(req: &RequestFields, c: &[WireContact]) -> Rejection {
        match check_request(req, c, &Limits::default()) {
            Err(r) => r,
            Ok(_) => panic!("accepted {req:?}"),
        }
    }

    #[test]
    fn a_valid_register_builds_its_solver_with_the_defaults() {
        let (req, c) = register(&hand());
        let Ok(Accepted::Register(s)) = check_request(&req, &c, &Limits::default()) else {
            panic!("rejected");
        };
        assert_eq!(s.num_contacts(), 3);
    }

    #[test]
    fn flags_are_checked_before_the_objective_and_the_model() {
        // Issue 19 failure 6: a request with unknown flag bits, an unknown objective and a
        // contact of model 7 is rejected for its flags, as the daemon rejects it.
        let (mut req, mut c) = register(&hand());
        req.flags = 0xFFFF_FFFF;
        req.objective = 9;
        c[1].model = 7;
        let r = reject(&req, &c);
        assert_eq!(
            (r.code, r.field, r.contact),
            (Code::Invalid, FIELD_FLAGS, None)
        );
        assert!(
            r.to_string().starts_with("flags: unknown bits 0xfffffffc"),
            "{r}"
        );
        req.flags = 0;
        let r = reject(&req, &c);
        assert_eq!(r.field_name(), Some("settings"));
        assert!(r.to_string().starts_with("objective"), "{r}");
        req.objective = 0;
        let r = reject(&req, &c);
        assert_eq!((r.field, r.contact), (FIELD_MODEL, Some(1)));
        assert!(
            r.to_string().contains("contacts[1].model: unknown model 7"),
            "{r}"
        );
    }

    #[test]
    fn every_rejection_names_its_field() {
        let (req, c) = register(&hand());
        let bad = |f: &dyn Fn(&mut RequestFields, &mut Vec<WireContact>)| {
            let (mut r, mut cc) = (req, c.clone());
            f(&mut r, &mut cc);
            reject(&r, &cc)
        };
        let r = bad(&|r, _| r.warm_start = 12345);
        assert!(
            r.to_string()
                .contains("warm_start: must be 0 or 1, got 12345"),
            "{r}"
        );
        let r = bad(&|r, _| r.max_newton_steps = 201);
        assert!(
            r.to_string().contains("exceeds the daemon's cap 200"),
            "{r}"
        );
        let r = bad(&|r, _| r.method = 3);
        assert_eq!(
            (r.code, r.reason.clone()),
            (Code::Invalid, Reason::Method(3))
        );
        assert!(r.to_string().starts_with("method: unknown code 3"), "{r}");
        let r = bad(&|r, _| r.warm_start_max_steps = 201);
        assert!(
            r.to_string()
                .contains("warm_start_max_steps: 201 exceeds the daemon's cap 200"),
            "{r}"
        );
        let r = bad(&|r, _| r.object_size = [f64::NAN, 0.0, 0.0]);
        assert_eq!(r.field_name(), Some("object_size"));
        let r = bad(&|_, c| c[2].flags = 8);
        assert_eq!((r.field_name(), r.contact), (Some("flags"), Some(2)));
        let r = bad(&|r, _| r.contacts_len = 1 << 40);
        assert_eq!(
            (r.code, r.reason),
            (Code::TooManyContacts, Reason::ContactsLen)
        );
        let r = bad(&|r, _| r.kind = 9);
        assert_eq!(r.code, Code::BadKind);
        let r = bad(&|r, _| {
            r.flags = wire::FLAG_POSE;
            r.pose = [0.0; 7];
        });
        assert_eq!(r.field_name(), Some("pose"));
        let r = bad(&|_, c| c[1].mu = f64::NAN);
        assert_eq!((r.field_name(), r.contact), (Some("mu"), Some(1)));
        let r = bad(&|r, _| r.rel_tol = 0.9);
        assert!(
            r.to_string().contains("rel_tol must lie in [1e-10, 0.5]"),
            "{r}"
        );
        let r = bad(&|r, _| r.abs_tol = 1e308);
        assert!(r.to_string().contains("abs_tol"), "{r}");
        let limits = Limits {
            max_contacts: 2,
            ..Limits::default()
        };
        let r = check_request(&req, &c, &limits).err().unwrap();
        assert_eq!(r.code, Code::TooManyContacts);
        assert_eq!(r.to_string(), "contacts: 3 contacts exceed the limit 2");
    }

    #[test]
    fn zeros_take_the_daemon_defaults() {
        let (req, _) = register(&hand());
        let limits = Limits {
            rel_tol: 1e-6,
            abs_tol: 1e-8,
            max_newton_steps: 50,
            ..Limits::default()
        };
        let s = effective_settings(&req, &limits);
        assert_eq!((s.rel_tol, s.abs_tol, s.max_newton_steps), (1e-6, 1e-8, 50));
        assert!(s.warm_start && s.upper_target.is_none());
        let d = fop::Settings::default();
        assert_eq!(
            (s.method, s.warm_start_max_steps),
            (d.method, d.warm_start_max_steps)
        );
        let sent = RequestFields {
            method: 2,
            warm_start_max_steps: 3,
            ..req
        };
        let s = effective_settings(&sent, &limits);
        assert_eq!(
            (s.method, s.warm_start_max_steps),
            (fop::Method::Barrier, 3)
        );
    }

    #[test]
    fn a_solve_is_checked_for_flags_and_pose_only() {
        let req = RequestFields {
            kind: kind::SOLVE,
            objective: 99,
            contacts_len: u64::MAX,
            ..RequestFields::default()
        };
        assert!(matches!(
            check_request(&req, &[], &Limits::default()),
            Ok(Accepted::Solve)
        ));
        let r = reject(&RequestFields { flags: 4, ..req }, &[]);
        assert_eq!(r.field, FIELD_FLAGS);
    }
}
