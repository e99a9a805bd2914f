//! The vocabulary of the fopd wire protocol that the log, the replay and the daemon share:
//! request kinds, flag bits, contact models, protocol codes, `error_field` codes and the plain
//! field values of a request ([`RequestFields`], [`WireContact`]).
//!
//! The shared-memory structs themselves (`fopd::Request`, `fopd::Response`) live in `fopd`,
//! because they are iceoryx2 types; this module holds everything about them that needs no
//! iceoryx2, so that [`crate::check`] (the daemon's request validation) can run on a live
//! request in the daemon and on a logged one in `fop replay`. The byte layout is documented
//! in `fopd::msg`.

/// Compile-time capacity of contacts per grasp (the daemon's limit can be lower).
pub const MAX_CONTACTS: usize = 32;
/// Length of the error text buffer in a response.
pub const MESSAGE_LEN: usize = 92;

/// Request kinds.
pub mod kind {
    /// Register a grasp; the response carries the new session handle.
    pub const REGISTER: u32 = 1;
    /// Solve the registered grasp for a new wrench.
    pub const SOLVE: u32 = 2;
    /// Release the session.
    pub const UNREGISTER: u32 = 3;
}

/// Request flag: the client wants an iceoryx2 event after each response.
pub const FLAG_NOTIFY: u32 = 1;
/// Request flag: `pose` holds the object's pose in the world (drawn in the Foxglove scene).
pub const FLAG_POSE: u32 = 2;
/// Every request flag bit the daemon knows; others are rejected.
pub const REQUEST_FLAGS: u32 = FLAG_NOTIFY | FLAG_POSE;
/// Contact flag: `tangent` is given.
pub const CONTACT_HAS_TANGENT: u32 = 1;
/// Contact flag: `max_normal` is given.
pub const CONTACT_HAS_MAX_NORMAL: u32 = 2;
/// Contact flag: `min_normal` is given.
pub const CONTACT_HAS_MIN_NORMAL: u32 = 4;
/// Every contact flag bit the daemon knows; others are rejected.
pub const CONTACT_FLAGS: u32 =
    CONTACT_HAS_TANGENT | CONTACT_HAS_MAX_NORMAL | CONTACT_HAS_MIN_NORMAL;
/// Contact model: point contact with Coulomb friction.
pub const MODEL_POINT: u32 = 0;
/// Contact model: soft contact (elliptic, torsion coefficient `torsion`).
pub const MODEL_SOFT: u32 = 1;

/// `error_field` of a contact's unknown `model`.
pub const FIELD_MODEL: u32 = 11;
/// `error_field` of unknown request or contact flag bits (`error_contact` says which contact).
pub const FIELD_FLAGS: u32 = 12;
/// `error_field` of a non-finite or zero-quaternion `pose`.
pub const FIELD_POSE: u32 = 13;
/// `error_field` of a negative or non-finite `object_size`.
pub const FIELD_OBJECT_SIZE: u32 = 14;

/// The identity pose `[0, 0, 0, 0, 0, 0, 1]`.
pub const IDENTITY_POSE: [f64; 7] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];

/// Outcome of a request at the protocol level (the solver outcome is in `status`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Code {
    /// Accepted and solved (see `status`).
    Ok = 0,
    /// The grasp or wrench is invalid; `error_field`, `error_contact`, `message` say why.
    Invalid = 1,
    /// The session is unknown (daemon restarted, or the session was released): re-register.
    UnknownSession = 2,
    /// More contacts than the daemon's limit.
    TooManyContacts = 3,
    /// All client slots are taken.
    ServerFull = 4,
    /// The request kind is not one of [`kind`].
    BadKind = 5,
    /// The request was valid but the daemon could not set up what it needs to serve it (an
    /// iceoryx2 resource, e.g. the client's wake-up event); try again.
    Unavailable = 6,
}

impl Code {
    /// Decodes a wire code.
    pub fn from_u32(v: u32) -> Option<Code> {
        Some(match v {
            0 => Code::Ok,
            1 => Code::Invalid,
            2 => Code::UnknownSession,
            3 => Code::TooManyContacts,
            4 => Code::ServerFull,
            5 => Code::BadKind,
            6 => Code::Unavailable,
            _ => return None,
        })
    }

    /// Stable lower-case name, used in logs.
    pub fn name(self) -> &'static str {
        match self {
            Code::Ok => "ok",
            Code::Invalid => "invalid",
            Code::UnknownSession => "unknown_session",
            Code::TooManyContacts => "too_many_contacts",
            Code::ServerFull => "server_full",
            Code::BadKind => "bad_kind",
            Code::Unavailable => "unavailable",
        }
    }

    /// The code of a name (see [`Code::name`]).
    pub fn from_name(name: &str) -> Option<Code> {
        (0..=6)
            .filter_map(Code::from_u32)
            .find(|c| c.name() == name)
    }

    /// True for outcomes that depend on the daemon's state at that moment (its sessions,
    /// its free slots, its resources) rather than on the request: a replay cannot reproduce
    /// them, and counts them as protocol-only.
    pub fn depends_on_state(self) -> bool {
        matches!(
            self,
            Code::UnknownSession | Code::ServerFull | Code::Unavailable
        )
    }
}

/// Wire code of an objective.
pub fn objective_code(o: fop::Objective) -> u32 {
    match o {
        fop::Objective::MaxForce => 0,
        fop::Objective::SumForce => 1,
        fop::Objective::SumSquares => 2,
        fop::Objective::MaxNormal => 3,
    }
}

/// Objective of a wire code.
pub fn objective_from_code(c: u32) -> Option<fop::Objective> {
    fop::Objective::ALL.get(c as usize).copied()
}

/// Wire code of an interior-point method: 0 auto, 1 primal–dual, 2 barrier.
pub fn method_code(m: fop::Method) -> u32 {
    match m {
        fop::Method::Auto => 0,
        fop::Method::PrimalDual => 1,
        fop::Method::Barrier => 2,
    }
}

/// Method of a wire code.
pub fn method_from_code(c: u32) -> Option<fop::Method> {
    match c {
        0 => Some(fop::Method::Auto),
        1 => Some(fop::Method::PrimalDual),
        2 => Some(fop::Method::Barrier),
        _ => None,
    }
}

/// All `fop::Field` values in wire order (`error_field` = index + 1).
pub const FIELDS: [fop::Field; 10] = [
    fop::Field::Contacts,
    fop::Field::Position,
    fop::Field::Normal,
    fop::Field::Tangent,
    fop::Field::Mu,
    fop::Field::Torsion,
    fop::Field::MaxNormal,
    fop::Field::MinNormal,
    fop::Field::Wrench,
    fop::Field::Setting,
];

/// Name of an `error_field` code (`None` for 0 and unknown codes).
pub fn field_name(code: u32) -> Option<&'static str> {
    match code {
        FIELD_MODEL => Some("model"),
        FIELD_FLAGS => Some("flags"),
        FIELD_POSE => Some("pose"),
        FIELD_OBJECT_SIZE => Some("object_size"),
        _ => code
            .checked_sub(1)
            .and_then(|i| FIELDS.get(i as usize))
            .map(|f| f.name()),
    }
}

/// Wire code of a field.
pub fn field_code(f: fop::Field) -> u32 {
    FIELDS
        .iter()
        .position(|&x| x == f)
        .map_or(0, |i| i as u32 + 1)
}

/// One contact of a grasp as sent: the fields of `fopd::ContactMsg`, raw (unknown `model`
/// codes and flag bits included, so that validation sees what the client sent).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WireContact {
    /// Contact point.
    pub position: [f64; 3],
    /// Inward normal.
    pub normal: [f64; 3],
    /// Tangent direction (if `flags & CONTACT_HAS_TANGENT`).
    pub tangent: [f64; 3],
    /// Friction coefficient.
    pub mu: f64,
    /// Torsional coefficient γ (soft contacts).
    pub torsion: f64,
    /// Upper bound on the normal force (if flagged).
    pub max_normal: f64,
    /// Lower bound on the normal force (if flagged).
    pub min_normal: f64,
    /// 0 point contact, 1 soft contact; anything else is rejected.
    pub model: u32,
    /// `CONTACT_HAS_*` bits; others are rejected.
    pub flags: u32,
}

impl WireContact {
    /// Encodes a library contact.
    pub fn from_contact(c: &fop::Contact) -> Self {
        let mut flags = 0;
        if c.tangent.is_some() {
            flags |= CONTACT_HAS_TANGENT;
        }
        if c.max_normal.is_some() {
            flags |= CONTACT_HAS_MAX_NORMAL;
        }
        if c.min_normal.is_some() {
            flags |= CONTACT_HAS_MIN_NORMAL;
        }
        WireContact {
            position: c.position,
            normal: c.normal,
            tangent: c.tangent.unwrap_or([0.0; 3]),
            mu: c.mu,
            torsion: c.torsion.unwrap_or(0.0),
            max_normal: c.max_normal.unwrap_or(0.0),
            min_normal: c.min_normal.unwrap_or(0.0),
            model: if c.torsion.is_some() {
                MODEL_SOFT
            } else {
                MODEL_POINT
            },
            flags,
        }
    }

    /// Decodes into a library contact (its values are validated by `fop::Solver::new`; the
    /// model and flags by [`crate::check`]).
    pub fn to_contact(&self) -> fop::Contact {
        fop::Contact {
            position: self.position,
            normal: self.normal,
            tangent: (self.flags & CONTACT_HAS_TANGENT != 0).then_some(self.tangent),
            mu: self.mu,
            torsion: (self.model == MODEL_SOFT).then_some(self.torsion),
            max_normal: (self.flags & CONTACT_HAS_MAX_NORMAL != 0).then_some(self.max_normal),
            min_normal: (self.flags & CONTACT_HAS_MIN_NORMAL != 0).then_some(self.min_normal),
        }
    }
}

/// The scalar fields of a request as sent (the contacts travel beside it as
/// [`WireContact`]s): what [`crate::check::check_request`] validates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RequestFields {
    /// One of [`kind`] (anything else is rejected).
    pub kind: u32,
    /// `FLAG_*` bits.
    pub flags: u32,
    /// Client sequence number (echoed, not checked).
    pub seq: u64,
    /// Session handle (solve and unregister; looked up by the daemon, not checked here).
    pub session: u64,
    /// External wrench.
    pub wrench: [f64; 6],
    /// Objective code (register).
    pub objective: u32,
    /// Newton step limit, 0 = the daemon's default (register).
    pub max_newton_steps: u32,
    /// Relative tolerance, 0 = the daemon's default (register).
    pub rel_tol: f64,
    /// Absolute tolerance, 0 = the daemon's default (register).
    pub abs_tol: f64,
    /// Upper target, NaN = none (register).
    pub upper_target: f64,
    /// Lower target, NaN = none (register).
    pub lower_target: f64,
    /// 1 = warm start, 0 = cold (register).
    pub warm_start: u32,
    /// Newton steps a warm start may take before a cold start, 0 = the library's default
    /// (register).
    pub warm_start_max_steps: u32,
    /// Interior-point method code ([`method_code`]; register).
    pub method: u32,
    /// Object pose in the world (if `flags & FLAG_POSE`).
    pub pose: [f64; 7],
    /// Object box extents for the scene, zeros = unknown (register).
    pub object_size: [f64; 3],
    /// The contact count as sent (may exceed [`MAX_CONTACTS`] in a garbage request).
    pub contacts_len: u64,
}

impl Default for RequestFields {
    fn default() -> Self {
        RequestFields {
            kind: 0,
            flags: 0,
            seq: 0,
            session: 0,
            wrench: [0.0; 6],
            objective: 0,
            max_newton_steps: 0,
            rel_tol: 0.0,
            abs_tol: 0.0,
            upper_target: f64::NAN,
            lower_target: f64::NAN,
            warm_start: 1,
            warm_start_max_steps: 0,
            method: 0,
            pose: IDENTITY_POSE,
            object_size: [0.0; 3],
            contacts_len: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_round_trips() {
        let mut c = fop::Contact::soft([1.0, 2.0, 3.0], [0.0, 0.0, 1.0], 0.5, 0.1);
        c.max_normal = Some(10.0);
        c.tangent = Some([1.0, 0.0, 0.0]);
        assert_eq!(WireContact::from_contact(&c).to_contact(), c);
        let p = fop::Contact::point([0.0; 3], [1.0, 0.0, 0.0], 0.3);
        assert_eq!(WireContact::from_contact(&p).to_contact(), p);
    }

    #[test]
    fn codes_and_fields_round_trip_by_name() {
        for v in 0..=6 {
            let c = Code::from_u32(v).unwrap();
            assert_eq!(Code::from_name(c.name()), Some(c));
        }
        assert_eq!(Code::from_u32(7), None);
        for f in FIELDS {
            assert_eq!(field_name(field_code(f)), Some(f.name()));
        }
        assert_eq!(field_name(0), None);
        assert_eq!(field_name(FIELD_POSE), Some("pose"));
    }
}
