//! Wire types of the `fopd` request-response service.
//!
//! Both types are `#[repr(C)]`, contain only plain numbers and fixed-capacity arrays, and are
//! sent zero-copy through iceoryx2 shared memory. Their `type_name`s are part of the service
//! contract: a client whose types differ in name, size or alignment cannot open the service.
//! Any language can talk to the daemon by mirroring the byte layout below (the Python client
//! in `examples/python/fopd_client.py` does it with `ctypes`); the offsets are checked by the
//! tests at the bottom of this file.
//!
//! ## `fopd::Request` (size 3800, align 8)
//!
//! | offset | type | field | meaning |
//! |---|---|---|---|
//! | 0 | u32 | `kind` | 1 = register, 2 = solve, 3 = unregister |
//! | 4 | u32 | `flags` | bit 0: wake me with an iceoryx2 event on `<service>/client/<client id>`; bit 1: `pose` is set |
//! | 8 | u64 | `seq` | client sequence number, echoed in the response |
//! | 16 | u64 | `session` | session handle returned by register (ignored by register) |
//! | 24 | u32 | `warm_start_max_steps` | Newton steps a warm start may take before a cold start; 0 = the library's default (8); at most `newton_step_cap` (register) |
//! | 28 | u32 | `reserved` | 0 |
//! | 32 | f64×6 | `wrench` | external wrench (force, torque) to be balanced |
//! | 80 | u32 | `objective` | 0 max_force, 1 sum_force, 2 sum_squares, 3 max_normal (register) |
//! | 84 | u32 | `max_newton_steps` | 0 = default; at most the daemon's `newton_step_cap` (register) |
//! | 88 | f64 | `rel_tol` | 0 = server default (register) |
//! | 96 | f64 | `abs_tol` | 0 = server default (register) |
//! | 104 | f64 | `upper_target` | early exit once value < target; NaN = none (register) |
//! | 112 | f64 | `lower_target` | early exit once bound > target; NaN = none (register) |
//! | 120 | u32 | `warm_start` | 1 = warm-start consecutive solves, 0 = cold (register) |
//! | 124 | u32 | `method` | 0 auto, 1 primal–dual, 2 barrier (`fop::Method`; register) |
//! | 128 | f64×7 | `pose` | object pose in the world: position x y z, quaternion x y z w (if `flags` bit 1) |
//! | 184 | f64×3 | `object_size` | object box extents for the Foxglove scene, 0 = unknown (register) |
//! | 208 | ContactMsg×32 | `contacts.data` | contacts (register) |
//! | 3792 | u64 | `contacts.len` | number of contacts |
//!
//! `contacts` is an iceoryx2 `StaticVec<ContactMsg, 32>`: the element array followed by a
//! `u64` length.
//!
//! ## `ContactMsg` (size 112, align 8)
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0 | f64×3 | `position` |
//! | 24 | f64×3 | `normal` (inward, need not be unit) |
//! | 48 | f64×3 | `tangent` (used if `flags` bit 0) |
//! | 72 | f64 | `mu` |
//! | 80 | f64 | `torsion` (γ of a soft contact, used if `model` = 1) |
//! | 88 | f64 | `max_normal` (used if `flags` bit 1) |
//! | 96 | f64 | `min_normal` (used if `flags` bit 2) |
//! | 104 | u32 | `model`: 0 point contact, 1 soft contact |
//! | 108 | u32 | `flags`: bit 0 tangent, bit 1 max_normal, bit 2 min_normal |
//!
//! The daemon checks every request with `fop_log::check::check_request` (the function
//! `fop replay` uses on logged requests) before it looks at its sessions. It rejects (code 1,
//! `invalid`) any value it does not know: a request flag bit other than bits 0–1, a contact
//! `model` other than 0 or 1, a contact flag bit other than bits 0–2, `warm_start` other
//! than 0 or 1, an objective code above 3, and a `max_newton_steps` above its cap; and any
//! value the library rejects (tolerances out of range, NaN inputs). `error_field` and
//! `message` name the field.
//!
//! ## `fopd::Response` (size 1768, align 8)
//!
//! | offset | type | field | meaning |
//! |---|---|---|---|
//! | 0 | u32 | `kind` | echo of the request kind |
//! | 4 | u32 | `code` | [`Code`]: 0 ok, 1 invalid, 2 unknown session, 3 too many contacts, 4 server full, 5 bad kind, 6 unavailable |
//! | 8 | u64 | `seq` | echo |
//! | 16 | u64 | `session` | the session (new one after register) |
//! | 24 | u32 | `status` | `fop::Status` as u8 (1 optimal, 2 infeasible, ...) |
//! | 28 | u32 | `server_mode` | 0 busy-poll, 1 event-driven |
//! | 32 | f64 | `value` | objective value (F_max for max_force); +∞ if infeasible |
//! | 40 | f64 | `lower_bound` | certified lower bound on the optimum |
//! | 48 | f64 | `f_max` | max_i ‖f_i‖ of the returned forces |
//! | 56 | f64×6 | `dual` | dual vector v (∂F*/∂w, or the infeasibility certificate) |
//! | 104 | u32 | `newton_steps` | total Newton steps |
//! | 108 | u32 | `phase1_steps` | of which phase I |
//! | 112 | u32 | `warm_started` | 1 if the solve started from the previous solution |
//! | 116 | i32 | `error_contact` | contact index named by an error, −1 if none |
//! | 120 | u64 | `solve_ns` | server-side solve time in nanoseconds |
//! | 128 | u32 | `error_field` | rejected field: 1–10 a [`fop::Field`] (index in [`FIELDS`] + 1), 11 `model`, 12 `flags`, 13 `pose`, 14 `object_size`; 0 none |
//! | 132 | u8×92 | `message` | NUL-padded UTF-8 error text |
//! | 224 | f64×6×32 | `forces.data` | per contact: global force (3), then moment τ·n̂ (3) |
//! | 1760 | u64 | `forces.len` | number of contacts |

use iceoryx2::prelude::*;
use iceoryx2_bb_container::vector::{StaticVec, Vector};

pub use fop_log::wire::{
    CONTACT_FLAGS, CONTACT_HAS_MAX_NORMAL, CONTACT_HAS_MIN_NORMAL, CONTACT_HAS_TANGENT, Code,
    FIELD_FLAGS, FIELD_MODEL, FIELD_OBJECT_SIZE, FIELD_POSE, FIELDS, FLAG_NOTIFY, FLAG_POSE,
    IDENTITY_POSE, MAX_CONTACTS, MESSAGE_LEN, MODEL_POINT, MODEL_SOFT, REQUEST_FLAGS,
    RequestFields, WireContact, field_code, field_name, kind, method_code, objective_code,
    objective_from_code,
};

/// Byte offset of the `u64` contact count inside a [`Request`].
pub const CONTACTS_LEN_OFFSET: usize = 208 + MAX_CONTACTS * 112;

/// One contact of a grasp on the wire.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("fopd::ContactMsg")]
pub struct ContactMsg {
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
    /// 0 point contact, 1 soft contact.
    pub model: u32,
    /// `CONTACT_HAS_*` bits.
    pub flags: u32,
}

impl ContactMsg {
    /// Encodes a library contact.
    pub fn from_contact(c: &fop::Contact) -> Self {
        ContactMsg::from_wire(&WireContact::from_contact(c))
    }

    /// The message of a plain contact.
    pub fn from_wire(w: &WireContact) -> Self {
        ContactMsg {
            position: w.position,
            normal: w.normal,
            tangent: w.tangent,
            mu: w.mu,
            torsion: w.torsion,
            max_normal: w.max_normal,
            min_normal: w.min_normal,
            model: w.model,
            flags: w.flags,
        }
    }

    /// The contact as plain values (what validation and the log see).
    pub fn wire(&self) -> WireContact {
        WireContact {
            position: self.position,
            normal: self.normal,
            tangent: self.tangent,
            mu: self.mu,
            torsion: self.torsion,
            max_normal: self.max_normal,
            min_normal: self.min_normal,
            model: self.model,
            flags: self.flags,
        }
    }

    /// Decodes into a library contact (validation happens in `fop_log::check`).
    pub fn to_contact(&self) -> fop::Contact {
        self.wire().to_contact()
    }
}

/// A request from a controller to the daemon. See the module docs for the layout.
#[derive(Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("fopd::Request")]
pub struct Request {
    /// One of [`kind`].
    pub kind: u32,
    /// `FLAG_*` bits.
    pub flags: u32,
    /// Client sequence number.
    pub seq: u64,
    /// Session handle from register.
    pub session: u64,
    /// Newton steps a warm start may take, 0 = the library's default (register).
    pub warm_start_max_steps: u32,
    /// Zero.
    pub reserved: u32,
    /// External wrench.
    pub wrench: [f64; 6],
    /// Objective code (register).
    pub objective: u32,
    /// Newton step limit, 0 = default (register).
    pub max_newton_steps: u32,
    /// Relative tolerance, 0 = server default (register).
    pub rel_tol: f64,
    /// Absolute tolerance, 0 = server default (register).
    pub abs_tol: f64,
    /// Upper target, NaN = none (register).
    pub upper_target: f64,
    /// Lower target, NaN = none (register).
    pub lower_target: f64,
    /// 1 = warm start (register).
    pub warm_start: u32,
    /// Interior-point method code: 0 auto, 1 primal–dual, 2 barrier (register).
    pub method: u32,
    /// Object pose in the world, `[x, y, z, qx, qy, qz, qw]` (if `flags & FLAG_POSE`).
    pub pose: [f64; 7],
    /// Object box extents for the scene, zeros = unknown (register).
    pub object_size: [f64; 3],
    /// The grasp (register).
    pub contacts: StaticVec<ContactMsg, MAX_CONTACTS>,
}

impl Default for Request {
    fn default() -> Self {
        Request {
            kind: 0,
            flags: 0,
            seq: 0,
            session: 0,
            warm_start_max_steps: 0,
            reserved: 0,
            wrench: [0.0; 6],
            objective: 0,
            max_newton_steps: 0,
            rel_tol: 0.0,
            abs_tol: 0.0,
            upper_target: f64::NAN,
            lower_target: f64::NAN,
            warm_start: 1,
            method: 0,
            pose: IDENTITY_POSE,
            object_size: [0.0; 3],
            contacts: StaticVec::new(),
        }
    }
}

impl Clone for Request {
    fn clone(&self) -> Self {
        // Never trust the length field: a garbage length would make StaticVec::clone (and
        // its Drop) index past the capacity.
        let mut r = self.header_only();
        if let Some(c) = self.contact_slice() {
            let _ = r.contacts.extend_from_slice(c);
        }
        r
    }
}

impl Request {
    /// A copy of the scalar part (no contacts): cheap, used on the solve path.
    pub fn header_only(&self) -> Request {
        Request {
            kind: self.kind,
            flags: self.flags,
            seq: self.seq,
            session: self.session,
            warm_start_max_steps: self.warm_start_max_steps,
            reserved: self.reserved,
            wrench: self.wrench,
            objective: self.objective,
            max_newton_steps: self.max_newton_steps,
            rel_tol: self.rel_tol,
            abs_tol: self.abs_tol,
            upper_target: self.upper_target,
            lower_target: self.lower_target,
            warm_start: self.warm_start,
            method: self.method,
            pose: self.pose,
            object_size: self.object_size,
            contacts: StaticVec::new(),
        }
    }

    /// A register request for `problem` with `settings`.
    pub fn register(
        problem: &fop::Problem,
        settings: &fop::Settings,
    ) -> Result<Box<Request>, Code> {
        if problem.contacts.len() > MAX_CONTACTS {
            return Err(Code::TooManyContacts);
        }
        let mut r = Box::<Request>::default();
        r.kind = kind::REGISTER;
        r.wrench = problem.wrench;
        r.objective = objective_code(problem.objective);
        r.max_newton_steps = settings.max_newton_steps;
        r.rel_tol = settings.rel_tol;
        r.abs_tol = settings.abs_tol;
        r.upper_target = settings.upper_target.unwrap_or(f64::NAN);
        r.lower_target = settings.lower_target.unwrap_or(f64::NAN);
        r.warm_start = u32::from(settings.warm_start);
        r.warm_start_max_steps = settings.warm_start_max_steps;
        r.method = method_code(settings.method);
        for c in &problem.contacts {
            // Capacity checked above.
            let _ = r.contacts.push(ContactMsg::from_contact(c));
        }
        Ok(r)
    }

    /// The contacts, or `None` if the length field exceeds the capacity (garbage input).
    pub fn contact_slice(&self) -> Option<&[ContactMsg]> {
        (self.contacts.len() <= MAX_CONTACTS).then(|| self.contacts.as_slice())
    }

    /// The scalar fields as plain values (what `fop_log::check` validates and the log keeps).
    pub fn fields(&self) -> RequestFields {
        RequestFields {
            kind: self.kind,
            flags: self.flags,
            seq: self.seq,
            session: self.session,
            wrench: self.wrench,
            objective: self.objective,
            max_newton_steps: self.max_newton_steps,
            rel_tol: self.rel_tol,
            abs_tol: self.abs_tol,
            upper_target: self.upper_target,
            lower_target: self.lower_target,
            warm_start: self.warm_start,
            warm_start_max_steps: self.warm_start_max_steps,
            method: self.method,
            pose: self.pose,
            object_size: self.object_size,
            contacts_len: self.contacts.len() as u64,
        }
    }

    /// The contacts as plain values, copied into `buf` (no allocation); `None` if the length
    /// field exceeds the capacity.
    pub fn wire_contacts<'a>(
        &self,
        buf: &'a mut [WireContact; MAX_CONTACTS],
    ) -> Option<&'a [WireContact]> {
        let c = self.contact_slice()?;
        for (b, m) in buf.iter_mut().zip(c) {
            *b = m.wire();
        }
        Some(&buf[..c.len()])
    }
}

/// The daemon's answer. See the module docs for the layout.
#[derive(Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("fopd::Response")]
pub struct Response {
    /// Echo of the request kind.
    pub kind: u32,
    /// [`Code`] as u32.
    pub code: u32,
    /// Echo of the request sequence number.
    pub seq: u64,
    /// Session handle.
    pub session: u64,
    /// `fop::Status` code.
    pub status: u32,
    /// 0 busy-poll, 1 event-driven.
    pub server_mode: u32,
    /// Objective value.
    pub value: f64,
    /// Certified lower bound.
    pub lower_bound: f64,
    /// max_i ‖f_i‖.
    pub f_max: f64,
    /// Dual vector.
    pub dual: [f64; 6],
    /// Total Newton steps.
    pub newton_steps: u32,
    /// Phase I Newton steps.
    pub phase1_steps: u32,
    /// 1 if warm started.
    pub warm_started: u32,
    /// Contact named by an error, −1 if none.
    pub error_contact: i32,
    /// Server-side solve time.
    pub solve_ns: u64,
    /// `fop::Field` index + 1 of an error, 0 if none.
    pub error_field: u32,
    /// NUL-padded UTF-8 error text.
    pub message: [u8; MESSAGE_LEN],
    /// Per-contact global force and moment.
    pub forces: StaticVec<[f64; 6], MAX_CONTACTS>,
}

impl Default for Response {
    fn default() -> Self {
        Response {
            kind: 0,
            code: 0,
            seq: 0,
            session: 0,
            status: 0,
            server_mode: 0,
            value: f64::NAN,
            lower_bound: f64::NAN,
            f_max: f64::NAN,
            dual: [0.0; 6],
            newton_steps: 0,
            phase1_steps: 0,
            warm_started: 0,
            error_contact: -1,
            solve_ns: 0,
            error_field: 0,
            message: [0; MESSAGE_LEN],
            forces: StaticVec::new(),
        }
    }
}

impl Clone for Response {
    fn clone(&self) -> Self {
        Response {
            kind: self.kind,
            code: self.code,
            seq: self.seq,
            session: self.session,
            status: self.status,
            server_mode: self.server_mode,
            value: self.value,
            lower_bound: self.lower_bound,
            f_max: self.f_max,
            dual: self.dual,
            newton_steps: self.newton_steps,
            phase1_steps: self.phase1_steps,
            warm_started: self.warm_started,
            error_contact: self.error_contact,
            solve_ns: self.solve_ns,
            error_field: self.error_field,
            message: self.message,
            forces: self.forces.clone(),
        }
    }
}

impl Response {
    /// The protocol code.
    pub fn code(&self) -> Option<Code> {
        Code::from_u32(self.code)
    }

    /// The solver status (meaningful when `code` is ok).
    pub fn status(&self) -> Option<fop::Status> {
        u8::try_from(self.status)
            .ok()
            .and_then(fop::Status::from_u8)
    }

    /// The error text.
    pub fn message(&self) -> &str {
        let end = self
            .message
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(MESSAGE_LEN);
        core::str::from_utf8(&self.message[..end]).unwrap_or("<invalid utf-8>")
    }

    /// The forces, or an empty slice if the length field is corrupt.
    pub fn force_slice(&self) -> &[[f64; 6]] {
        if self.forces.len() <= MAX_CONTACTS {
            self.forces.as_slice()
        } else {
            &[]
        }
    }
}

impl Response {
    /// Copies `other` into `self` without allocating (forces up to their length).
    pub fn copy_from(&mut self, other: &Response) {
        self.kind = other.kind;
        self.code = other.code;
        self.seq = other.seq;
        self.session = other.session;
        self.status = other.status;
        self.server_mode = other.server_mode;
        self.value = other.value;
        self.lower_bound = other.lower_bound;
        self.f_max = other.f_max;
        self.dual = other.dual;
        self.newton_steps = other.newton_steps;
        self.phase1_steps = other.phase1_steps;
        self.warm_started = other.warm_started;
        self.error_contact = other.error_contact;
        self.solve_ns = other.solve_ns;
        self.error_field = other.error_field;
        self.message = other.message;
        self.forces.clear();
        let _ = self.forces.extend_from_slice(other.force_slice());
    }
}

/// Writes a solve/unregister request into uninitialised shared memory without touching the
/// contact array (only its length is set to zero), so a solve request costs ~210 bytes.
/// `pose` is written as given; pass [`IDENTITY_POSE`] and no [`FLAG_POSE`] if there is none.
///
/// # Safety
/// `p` must be valid for writes of a `Request`.
pub unsafe fn write_small_request(
    p: *mut Request,
    kind: u32,
    flags: u32,
    seq: u64,
    session: u64,
    wrench: [f64; 6],
    pose: [f64; 7],
) {
    use core::ptr::addr_of_mut;
    // SAFETY: the caller guarantees `p` is valid for writes; every scalar field is written and
    // the StaticVec is initialised in place to length 0 (its elements may stay uninitialised).
    unsafe {
        addr_of_mut!((*p).kind).write(kind);
        addr_of_mut!((*p).flags).write(flags);
        addr_of_mut!((*p).seq).write(seq);
        addr_of_mut!((*p).session).write(session);
        addr_of_mut!((*p).warm_start_max_steps).write(0);
        addr_of_mut!((*p).reserved).write(0);
        addr_of_mut!((*p).wrench).write(wrench);
        addr_of_mut!((*p).objective).write(0);
        addr_of_mut!((*p).max_newton_steps).write(0);
        addr_of_mut!((*p).rel_tol).write(0.0);
        addr_of_mut!((*p).abs_tol).write(0.0);
        addr_of_mut!((*p).upper_target).write(f64::NAN);
        addr_of_mut!((*p).lower_target).write(f64::NAN);
        addr_of_mut!((*p).warm_start).write(1);
        addr_of_mut!((*p).method).write(0);
        addr_of_mut!((*p).pose).write(pose);
        addr_of_mut!((*p).object_size).write([0.0; 3]);
        PlacementDefault::placement_default(addr_of_mut!((*p).contacts));
    }
}

/// Writes `text` NUL-padded (truncated at a char boundary) into a message buffer.
pub fn write_message(buf: &mut [u8; MESSAGE_LEN], text: &str) {
    let mut n = text.len().min(MESSAGE_LEN - 1);
    while !text.is_char_boundary(n) {
        n -= 1;
    }
    buf[..n].copy_from_slice(&text.as_bytes()[..n]);
    buf[n..].fill(0);
}

/// A `core::fmt::Write` into a fixed message buffer, so error text needs no allocation.
pub struct MessageWriter<'a> {
    buf: &'a mut [u8; MESSAGE_LEN],
    len: usize,
}

impl<'a> MessageWriter<'a> {
    /// Starts writing at the beginning of `buf`, which is cleared.
    pub fn new(buf: &'a mut [u8; MESSAGE_LEN]) -> Self {
        buf.fill(0);
        MessageWriter { buf, len: 0 }
    }
}

impl core::fmt::Write for MessageWriter<'_> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for ch in s.chars() {
            let mut tmp = [0u8; 4];
            let bytes = ch.encode_utf8(&mut tmp).as_bytes();
            if self.len + bytes.len() >= MESSAGE_LEN {
                return Ok(());
            }
            self.buf[self.len..self.len + bytes.len()].copy_from_slice(bytes);
            self.len += bytes.len();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, offset_of, size_of};

    #[test]
    fn request_layout_matches_docs() {
        assert_eq!(size_of::<ContactMsg>(), 112);
        assert_eq!(offset_of!(ContactMsg, tangent), 48);
        assert_eq!(offset_of!(ContactMsg, model), 104);
        assert_eq!(offset_of!(ContactMsg, flags), 108);
        assert_eq!(offset_of!(Request, wrench), 32);
        assert_eq!(offset_of!(Request, objective), 80);
        assert_eq!(offset_of!(Request, rel_tol), 88);
        assert_eq!(offset_of!(Request, warm_start_max_steps), 24);
        assert_eq!(offset_of!(Request, reserved), 28);
        assert_eq!(offset_of!(Request, warm_start), 120);
        assert_eq!(offset_of!(Request, method), 124);
        assert_eq!(offset_of!(Request, pose), 128);
        assert_eq!(offset_of!(Request, object_size), 184);
        assert_eq!(offset_of!(Request, contacts), 208);
        assert_eq!(size_of::<Request>(), 3800);
        assert_eq!(align_of::<Request>(), 8);
        let r = Request::default();
        let base = &r as *const Request as usize;
        let len_ptr = (&r.contacts as *const _ as usize) + MAX_CONTACTS * 112;
        assert_eq!(len_ptr - base, CONTACTS_LEN_OFFSET);
    }

    #[test]
    fn response_layout_matches_docs() {
        assert_eq!(offset_of!(Response, value), 32);
        assert_eq!(offset_of!(Response, dual), 56);
        assert_eq!(offset_of!(Response, newton_steps), 104);
        assert_eq!(offset_of!(Response, error_contact), 116);
        assert_eq!(offset_of!(Response, solve_ns), 120);
        assert_eq!(offset_of!(Response, error_field), 128);
        assert_eq!(offset_of!(Response, message), 132);
        assert_eq!(offset_of!(Response, forces), 224);
        assert_eq!(size_of::<Response>(), 1768);
        assert_eq!(align_of::<Response>(), 8);
    }

    #[test]
    fn contact_round_trips() {
        let mut c = fop::Contact::soft([1.0, 2.0, 3.0], [0.0, 0.0, 1.0], 0.5, 0.1);
        c.max_normal = Some(10.0);
        c.tangent = Some([1.0, 0.0, 0.0]);
        assert_eq!(ContactMsg::from_contact(&c).to_contact(), c);
        let p = fop::Contact::point([0.0; 3], [1.0, 0.0, 0.0], 0.3);
        assert_eq!(ContactMsg::from_contact(&p).to_contact(), p);
    }

    #[test]
    fn message_writer_truncates_on_char_boundary() {
        use core::fmt::Write;
        let mut buf = [0u8; MESSAGE_LEN];
        let long = "é".repeat(100);
        write!(MessageWriter::new(&mut buf), "{long}").unwrap();
        let end = buf.iter().position(|&b| b == 0).unwrap();
        assert!(end < MESSAGE_LEN);
        assert!(core::str::from_utf8(&buf[..end]).is_ok());
    }
}
