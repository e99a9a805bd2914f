//! The fopd client: connect to a daemon's service, register a grasp, then stream wrenches
//! and read the forces over iceoryx2 shared memory (`fopd::Client`).
//!
//! After `fop_client_register` returns, `fop_client_send`, `fop_client_poll`,
//! `fop_client_solve` and their `_at` forms allocate nothing and take no lock on their
//! normal path and on their errors (`timeout`, `state`, a bad wrench or pose): they can run
//! in a realtime thread. The exceptions are rare and say so: an error of the transport
//! itself (`FOP_ERROR_IPC`), a rejection by the daemon (`FOP_ERROR_REJECTED`, whose message
//! is copied), and the transparent re-register after a daemon restart, which copies the
//! registered grasp once.

use std::ffi::{CStr, c_char};
use std::time::Duration;

use fopd::{ClientError, ClientOptions, WaitMode};

use crate::error::{
    Error, FOP_ERROR_INVALID, FOP_ERROR_IPC, FOP_ERROR_NO_DAEMON, FOP_ERROR_NO_SERVICE,
    FOP_ERROR_REJECTED, FOP_ERROR_STATE, FOP_ERROR_TIMEOUT, FopCode, array, check_wrench, deref,
    deref_mut, guard, guard_value,
};
use crate::problem::FopProblem;
use crate::solver::{FopSettings, FopStatus, settings_arg};

/// Most contacts a grasp registered with fopd can have (the wire capacity).
pub const FOP_MAX_CONTACTS: usize = 32;

/// `FopClientOptions::wait`: spin on the response queue (lowest latency, burns the core).
pub const FOP_WAIT_SPIN: u32 = 0;
/// `FopClientOptions::wait`: spin, yielding the CPU between polls.
pub const FOP_WAIT_YIELD: u32 = 1;
/// `FopClientOptions::wait`: sleep on an iceoryx2 event the daemon triggers (the default).
pub const FOP_WAIT_EVENT: u32 = 2;

/// Client settings. Start from `fop_client_options_default()`.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct FopClientOptions {
    /// The daemon's service name (its `service` config key), NUL-terminated; copied by
    /// `fop_client_connect`. Default `"fopd"`.
    pub service: *const c_char,
    /// How blocking calls wait: `FOP_WAIT_SPIN`, `FOP_WAIT_YIELD` or `FOP_WAIT_EVENT`.
    pub wait: u32,
    /// Timeout of a blocking solve and of a pending `fop_client_send`, microseconds
    /// (default 100 000).
    pub timeout_us: u64,
    /// Timeout of a register, milliseconds (default 2000).
    pub register_timeout_ms: u64,
    /// How long `fop_client_connect` waits for the service to appear, ms (default 5000).
    pub connect_timeout_ms: u64,
}

/// The daemon's answer to a solve (or register), plain fixed-size data.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct FopResponse {
    /// A `FOP_STATUS_*` code.
    pub status: FopStatus,
    /// Objective value (F_max for max_force); +∞ if infeasible.
    pub value: f64,
    /// Certified lower bound on the optimum.
    pub lower_bound: f64,
    /// max_i ‖f_i‖ of the returned forces.
    pub f_max: f64,
    /// Dual vector v (∂F*/∂w, or the infeasibility certificate).
    pub dual: [f64; 6],
    /// Newton steps of the daemon's solve.
    pub newton_steps: u32,
    /// Of which phase I.
    pub phase1_steps: u32,
    /// Whether the daemon's solve started from its previous solution.
    pub warm_started: bool,
    /// The daemon's solve time, nanoseconds.
    pub solve_ns: u64,
    /// The request's sequence number.
    pub seq: u64,
    /// The session handle.
    pub session: u64,
    /// Number of contacts (rows of `forces` in use).
    pub num_contacts: usize,
    /// Per contact: the force in the problem's frame (3), then the moment τ·n̂ (3).
    pub forces: [[f64; 6]; FOP_MAX_CONTACTS],
}

/// A connection to a fopd daemon. Opaque; one thread at a time (it may move between
/// threads between calls). Free with `fop_client_free`, which releases the session.
pub struct FopClient {
    client: fopd::Client,
}

static DEFAULT_SERVICE: &[u8] = b"fopd\0";

/// Default client options: service `"fopd"`, event wait, 100 ms solve timeout, 2 s register
/// timeout, 5 s connect timeout.
#[unsafe(no_mangle)]
pub extern "C" fn fop_client_options_default() -> FopClientOptions {
    FopClientOptions {
        service: DEFAULT_SERVICE.as_ptr().cast(),
        wait: FOP_WAIT_EVENT,
        timeout_us: 100_000,
        register_timeout_ms: 2000,
        connect_timeout_ms: 5000,
    }
}

fn client_error(e: ClientError, last: &fopd::Response) -> Error {
    match e {
        ClientError::Timeout => {
            Error::new(FOP_ERROR_TIMEOUT, "", "timed out waiting for the daemon")
        }
        ClientError::NoService(s) => Error::owned(
            FOP_ERROR_NO_SERVICE,
            "service",
            format!("no fopd service {s} (is the daemon running?)"),
        ),
        ClientError::NoServer => Error::new(FOP_ERROR_NO_DAEMON, "", "no daemon connected"),
        ClientError::Usage(s) => Error::new(FOP_ERROR_STATE, "", s),
        ClientError::TooManyContacts => Error::new(
            FOP_ERROR_INVALID,
            "contacts",
            "at most 32 contacts fit in a fopd request",
        ),
        ClientError::Ipc(s) => Error::owned(FOP_ERROR_IPC, "", s),
        ClientError::Rejected { code, message } => {
            let field = fopd::msg::field_name(last.error_field).unwrap_or("");
            let mut err = Error::owned(
                FOP_ERROR_REJECTED,
                field,
                format!("rejected by fopd ({}): {message}", code.name()),
            );
            err.contact = usize::try_from(last.error_contact).ok();
            err
        }
    }
}

fn response_of(r: &fopd::Response, out: &mut FopResponse) {
    let f = r.force_slice();
    out.status = r.status;
    out.value = r.value;
    out.lower_bound = r.lower_bound;
    out.f_max = r.f_max;
    out.dual = r.dual;
    out.newton_steps = r.newton_steps;
    out.phase1_steps = r.phase1_steps;
    out.warm_started = r.warm_started == 1;
    out.solve_ns = r.solve_ns;
    out.seq = r.seq;
    out.session = r.session;
    out.num_contacts = f.len();
    out.forces[..f.len()].copy_from_slice(f);
    out.forces[f.len()..].fill([0.0; 6]);
}

/// Writes the client's last response into `out` if it is not NULL.
fn emit(c: &FopClient, out: *mut FopResponse) {
    // SAFETY: the entry point's caller passes NULL or a writable response.
    if let Some(o) = unsafe { out.as_mut() } {
        response_of(c.client.last_response(), o);
    }
}

fn map<T>(c: &FopClient, r: Result<T, ClientError>) -> Result<T, Error> {
    r.map_err(|e| client_error(e, c.client.last_response()))
}

/// Opens the daemon's service (waiting up to `connect_timeout_ms` for it to appear). On
/// success `*out` is a new client the caller owns (free it with `fop_client_free`).
/// `options` may be NULL (defaults). Allocates (the iceoryx2 node and ports).
///
/// # Safety
/// `options` NULL or valid (its `service` a NUL-terminated string); `out` writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_client_connect(
    options: *const FopClientOptions,
    out: *mut *mut FopClient,
) -> FopCode {
    guard(|| {
        if out.is_null() {
            return Err(Error::null("out"));
        }
        // SAFETY: non-NULL and writable.
        unsafe { *out = std::ptr::null_mut() };
        // SAFETY: NULL or valid.
        let o = unsafe { options.as_ref() }
            .copied()
            .unwrap_or_else(|| fop_client_options_default());
        if o.service.is_null() {
            return Err(Error::null("options.service"));
        }
        // SAFETY: the caller guarantees a NUL-terminated string.
        let service = unsafe { CStr::from_ptr(o.service) }
            .to_str()
            .map_err(|_| Error::new(FOP_ERROR_INVALID, "options.service", "is not valid UTF-8"))?;
        if service.is_empty() {
            return Err(Error::new(
                FOP_ERROR_INVALID,
                "options.service",
                "must not be empty",
            ));
        }
        let wait = match o.wait {
            FOP_WAIT_SPIN => WaitMode::Spin,
            FOP_WAIT_YIELD => WaitMode::Yield,
            FOP_WAIT_EVENT => WaitMode::Event,
            _ => {
                return Err(Error::new(
                    FOP_ERROR_INVALID,
                    "options.wait",
                    "unknown code (0 spin, 1 yield, 2 event)",
                ));
            }
        };
        if o.timeout_us == 0 {
            return Err(Error::new(
                FOP_ERROR_INVALID,
                "options.timeout_us",
                "must be positive",
            ));
        }
        let mut opts = ClientOptions::new(service);
        opts.wait = wait;
        opts.timeout = Duration::from_micros(o.timeout_us);
        opts.register_timeout = Duration::from_millis(o.register_timeout_ms);
        opts.connect_timeout = Duration::from_millis(o.connect_timeout_ms);
        let client =
            fopd::Client::connect(opts).map_err(|e| client_error(e, &fopd::Response::default()))?;
        // SAFETY: checked non-NULL above.
        unsafe { *out = Box::into_raw(Box::new(FopClient { client })) };
        Ok(())
    })
}

/// Frees a client: releases its session at once (a best-effort unregister, not waited for)
/// and closes its ports. NULL is allowed.
///
/// # Safety
/// `client` is NULL or a client from this library, not freed before.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_client_free(client: *mut FopClient) {
    if !client.is_null() {
        // SAFETY: the caller guarantees it came from Box::into_raw here and is freed once.
        unsafe { crate::error::free_box(client) };
    }
}

/// Registers a grasp (blocking, up to the register timeout): the daemon builds a solver for
/// `problem` with `settings` (NULL = defaults; every field travels, `method` and
/// `warm_start_max_steps` included) and solves it once for the problem's wrench;
/// that answer goes to `out` (if not NULL). `object_size` (NULL or 3 numbers, metres) is the
/// object's box for the daemon's Foxglove scene. Registering again replaces the grasp. This
/// call allocates, and fills the calling thread's block cache for the requests to come (run
/// the control loop on this thread, or call `fop_prepare_thread` on the loop's thread);
/// everything after it allocates nothing (see ALLOCATION AND REALTIME in the header).
///
/// # Safety
/// `client`, `problem` NULL or valid; `settings` NULL or valid; `object_size` NULL or 3
/// doubles; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_client_register(
    client: *mut FopClient,
    problem: *const FopProblem,
    settings: *const FopSettings,
    object_size: *const f64,
    out: *mut FopResponse,
) -> FopCode {
    guard(|| {
        // SAFETY: the caller guarantees NULL or valid pointers.
        let (c, p, settings) = unsafe {
            (
                deref_mut(client, "client")?,
                deref(problem, "problem")?,
                settings_arg(settings)?,
            )
        };
        let size = if object_size.is_null() {
            [0.0; 3]
        } else {
            // SAFETY: 3 doubles.
            unsafe { array::<3>(object_size, "object_size") }?
        };
        if size.iter().any(|x| !x.is_finite() || *x < 0.0) {
            return Err(Error::new(
                FOP_ERROR_INVALID,
                "object_size",
                "must be finite and not negative",
            ));
        }
        if p.problem.contacts.len() > FOP_MAX_CONTACTS {
            return Err(Error::owned(
                FOP_ERROR_INVALID,
                "contacts",
                format!(
                    "{} contacts, at most {FOP_MAX_CONTACTS} fit in a fopd request",
                    p.problem.contacts.len()
                ),
            ));
        }
        let r = c
            .client
            .register_with_object(&p.problem, &settings, size)
            .map(|_| ());
        map(c, r)?;
        emit(c, out);
        Ok(())
    })
}

/// # Safety
/// `pose` NULL or 7 doubles.
unsafe fn pose_arg(pose: *const f64) -> Result<[f64; 7], Error> {
    // SAFETY: forwarded.
    let p = unsafe { array::<7>(pose, "pose") }?;
    if p.iter().any(|x| !x.is_finite()) {
        return Err(Error::new(
            FOP_ERROR_INVALID,
            "pose",
            "must be finite (no NaN or infinity)",
        ));
    }
    if p[3..].iter().all(|&x| x == 0.0) {
        return Err(Error::new(
            FOP_ERROR_INVALID,
            "pose",
            "the quaternion (x, y, z, w) must not be zero",
        ));
    }
    Ok(p)
}

/// # Safety
/// `wrench` NULL or 6 doubles.
unsafe fn wrench_arg(wrench: *const f64) -> Result<[f64; 6], Error> {
    // SAFETY: forwarded.
    let w = unsafe { array::<6>(wrench, "wrench") }?;
    check_wrench(&w, "wrench")?;
    Ok(w)
}

/// Solves the registered grasp for `wrench` (6 numbers), blocking up to the timeout, and
/// writes the answer to `out` (if not NULL). No allocation, no lock.
///
/// # Safety
/// `client` NULL or valid; `wrench` NULL or 6 doubles; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_client_solve(
    client: *mut FopClient,
    wrench: *const f64,
    out: *mut FopResponse,
) -> FopCode {
    guard(|| {
        // SAFETY: the caller guarantees NULL or valid pointers.
        let (c, w) = unsafe { (deref_mut(client, "client")?, wrench_arg(wrench)?) };
        let r = c.client.solve(w).map(|_| ());
        map(c, r)?;
        emit(c, out);
        Ok(())
    })
}

/// Like `fop_client_solve`, also sending the object's pose in the world (7 numbers: x, y,
/// z, qx, qy, qz, qw; the daemon only draws the Foxglove scene with it).
///
/// # Safety
/// `client` NULL or valid; `wrench` NULL or 6 doubles; `pose` NULL or 7; `out` NULL or
/// writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_client_solve_at(
    client: *mut FopClient,
    wrench: *const f64,
    pose: *const f64,
    out: *mut FopResponse,
) -> FopCode {
    guard(|| {
        // SAFETY: the caller guarantees NULL or valid pointers.
        let (c, w, p) = unsafe {
            (
                deref_mut(client, "client")?,
                wrench_arg(wrench)?,
                pose_arg(pose)?,
            )
        };
        let r = c.client.solve_at(w, p).map(|_| ());
        map(c, r)?;
        emit(c, out);
        Ok(())
    })
}

/// Sends a solve request for `wrench` without waiting; pick the answer up with
/// `fop_client_poll`. `FOP_ERROR_STATE` if a request is still pending. No allocation, no
/// lock.
///
/// # Safety
/// `client` NULL or valid; `wrench` NULL or 6 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_client_send(client: *mut FopClient, wrench: *const f64) -> FopCode {
    guard(|| {
        // SAFETY: the caller guarantees NULL or valid pointers.
        let (c, w) = unsafe { (deref_mut(client, "client")?, wrench_arg(wrench)?) };
        let r = c.client.send(w);
        map(c, r)
    })
}

/// Like `fop_client_send`, also sending the object's pose (7 numbers, see
/// `fop_client_solve_at`).
///
/// # Safety
/// `client` NULL or valid; `wrench` NULL or 6 doubles; `pose` NULL or 7.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_client_send_at(
    client: *mut FopClient,
    wrench: *const f64,
    pose: *const f64,
) -> FopCode {
    guard(|| {
        // SAFETY: the caller guarantees NULL or valid pointers.
        let (c, w, p) = unsafe {
            (
                deref_mut(client, "client")?,
                wrench_arg(wrench)?,
                pose_arg(pose)?,
            )
        };
        let r = c.client.send_at(w, p);
        map(c, r)
    })
}

/// Checks once, without blocking, for the answer to `fop_client_send`. `*answered` is set to
/// whether it arrived; if it did, it goes to `out` (if not NULL). `FOP_ERROR_TIMEOUT` once
/// the request has waited longer than the timeout (it is then dropped: send afresh),
/// `FOP_ERROR_STATE` if nothing is pending. No allocation, no lock.
///
/// # Safety
/// `client` NULL or valid; `out` NULL or writable; `answered` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_client_poll(
    client: *mut FopClient,
    out: *mut FopResponse,
    answered: *mut bool,
) -> FopCode {
    guard(|| {
        // SAFETY: the caller guarantees NULL or valid pointers.
        let (c, answered) = unsafe {
            (
                deref_mut(client, "client")?,
                deref_mut(answered, "answered")?,
            )
        };
        *answered = false;
        let r = c.client.poll().map(|r| r.is_some());
        let got = map(c, r)?;
        if got {
            *answered = true;
            emit(c, out);
        }
        Ok(())
    })
}

/// Whether a request sent by `fop_client_send` is still unanswered (false if NULL).
///
/// # Safety
/// `client` NULL or valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_client_is_pending(client: *const FopClient) -> bool {
    // SAFETY: the caller guarantees NULL or valid.
    guard_value(false, || {
        Ok(unsafe { deref(client, "client") }?.client.is_pending())
    })
}

/// The session handle of the registered grasp (0 before register, or if NULL).
///
/// # Safety
/// `client` NULL or valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_client_session(client: *const FopClient) -> u64 {
    // SAFETY: the caller guarantees NULL or valid.
    guard_value(0, || {
        Ok(unsafe { deref(client, "client") }?.client.session())
    })
}

/// How many times the grasp was re-registered because the daemon had lost the session (it
/// restarted); 0 if NULL.
///
/// # Safety
/// `client` NULL or valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_client_reregistrations(client: *const FopClient) -> u64 {
    // SAFETY: the caller guarantees NULL or valid.
    guard_value(0, || {
        Ok(unsafe { deref(client, "client") }?.client.reregistrations())
    })
}

/// Releases the session now (blocking up to the timeout). `fop_client_free` does the same
/// without waiting.
///
/// # Safety
/// `client` NULL or valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_client_unregister(client: *mut FopClient) -> FopCode {
    guard(|| {
        // SAFETY: the caller guarantees NULL or valid.
        let c = unsafe { deref_mut(client, "client") }?;
        let r = c.client.unregister();
        map(c, r)
    })
}

/// The grasp of the fopd demo (`fopd demo`): the `four_finger_palm` hand of fop-models on a
/// 0.5 kg, 8 cm box (five point contacts, object frame, objective max_force), wrench at
/// t = 0. `*out` as for `fop_problem_new`. For examples and benchmarks that compare with the
/// Rust client on the same scenario.
///
/// # Safety
/// `out` writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_demo_problem(out: *mut *mut FopProblem) -> FopCode {
    guard(|| {
        // SAFETY: NULL or writable.
        let out = unsafe { deref_mut(out, "out") }?;
        *out = Box::into_raw(Box::new(FopProblem {
            problem: fopd::demo::demo_grasp(),
            name: Some(c"fopd-demo".to_owned()),
            wrench_box: None,
        }));
        Ok(())
    })
}

/// The demo's external wrench at time `t` seconds (gravity and the inertial wrench of the
/// figure-eight motion, object frame) into `out` (6 numbers). Allocates nothing.
///
/// # Safety
/// `out` NULL or writable for 6 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_demo_wrench_at(t: f64, out: *mut f64) -> FopCode {
    guard(|| {
        if out.is_null() {
            return Err(Error::null("out"));
        }
        // SAFETY: writable for 6 doubles.
        let o = unsafe { std::slice::from_raw_parts_mut(out, 6) };
        o.copy_from_slice(&fopd::demo::wrench_at(t));
        Ok(())
    })
}

/// The demo box's pose in the world at time `t` (7 numbers: x, y, z, qx, qy, qz, qw) into
/// `out`. Allocates nothing.
///
/// # Safety
/// `out` NULL or writable for 7 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_demo_pose_at(t: f64, out: *mut f64) -> FopCode {
    guard(|| {
        if out.is_null() {
            return Err(Error::null("out"));
        }
        // SAFETY: writable for 7 doubles.
        let o = unsafe { std::slice::from_raw_parts_mut(out, 7) };
        o.copy_from_slice(&fopd::demo::pose_at(t));
        Ok(())
    })
}

/// The demo box's extents (3 numbers, metres) into `out`, for `fop_client_register`.
///
/// # Safety
/// `out` NULL or writable for 3 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_demo_object_size(out: *mut f64) -> FopCode {
    guard(|| {
        if out.is_null() {
            return Err(Error::null("out"));
        }
        // SAFETY: writable for 3 doubles.
        let o = unsafe { std::slice::from_raw_parts_mut(out, 3) };
        o.copy_from_slice(&fopd::demo::DEMO_OBJECT_SIZE);
        Ok(())
    })
}
