//! fopd's request validation on any request a client can put into shared memory: the raw
//! bytes of an `fopd::Request` (a garbage contact count included) are decoded as the server
//! thread decodes them (`fields`, `wire_contacts`) and checked by `fop_log::check`, the
//! daemon's validation; an accepted register builds its solver and solves once, an accepted
//! solve sets the wrench on a registered solver and solves. The record the daemon would log
//! goes through its log form (JSON) and back, and `fop replay`'s check of it must give the
//! daemon's verdict: the same acceptance, or the same code, field, contact and message.
#![no_main]

use std::mem::size_of;

use fop_log::check::{Accepted, Limits, Rejection, check_request};
use fop_log::record::LogRequest;
use fop_log::wire::{WireContact, kind};
use fopd::log::{Record, log_request};
use fopd::{MAX_CONTACTS, Request, Response};
use libfuzzer_sys::fuzz_target;

/// Byte offset of the contact count in `fopd::Request` (see the layout in `fopd::msg`).
const CONTACTS_LEN_OFFSET: usize = 3792;

/// The verdict as the daemon answers it: accepted (and what), or code, field, contact, text.
fn verdict(r: &Result<Accepted, Rejection>) -> String {
    match r {
        Ok(Accepted::Register(_)) => "register".into(),
        Ok(Accepted::Solve) => "solve".into(),
        Ok(Accepted::Unregister) => "unregister".into(),
        Err(e) => format!("{:?} {} {:?} {e}", e.code, e.field, e.contact),
    }
}

/// An answer the daemon would send: where it claims forces that hold the object, they are
/// finite numbers (`what` says which grasp, for the message).
fn check_solution(sol: &fop::Solution, what: &dyn Fn() -> String) {
    if sol.status.has_feasible_forces() {
        let finite =
            (0..sol.num_contacts()).all(|i| sol.force_global(i).iter().all(|x| x.is_finite()));
        assert!(
            finite && sol.value.is_finite(),
            "{:?} claims holding forces, value {}, forces {:?}: {}",
            sol.status,
            sol.value,
            (0..sol.num_contacts())
                .map(|i| *sol.force_global(i))
                .collect::<Vec<_>>(),
            what()
        );
    }
}

/// The grasp and settings of an accepted register, as a problem document and settings.
fn describe(
    fields: &fop_log::wire::RequestFields,
    contacts: &[WireContact],
    limits: &Limits,
) -> String {
    let problem = fop::Problem {
        contacts: contacts.iter().map(WireContact::to_contact).collect(),
        wrench: fields.wrench,
        objective: fop_log::wire::objective_from_code(fields.objective).unwrap_or_default(),
    };
    format!(
        "{} with {:?}",
        fop_models::format::ProblemFile::from_problem(None, &problem).to_json_line(),
        fop_log::check::effective_settings(fields, limits)
    )
}

fuzz_target!(|data: &[u8]| {
    let Some((&first, bytes)) = data.split_first() else {
        return;
    };
    let limits = Limits {
        max_contacts: 1 + usize::from(first) % MAX_CONTACTS,
        ..Limits::default()
    };
    let mut req = Box::new(Request::default());
    assert_eq!(size_of::<Request>(), 3800);
    let n = bytes.len().min(size_of::<Request>());
    // SAFETY: `Request` is `repr(C)` plain numbers and fixed arrays with no padding (its
    // layout is in fopd::msg); every byte pattern is a value a client can write into shared
    // memory. The contact count may be garbage: only `contact_slice` (which checks it)
    // reads the contacts, and it is zeroed again before the request is dropped.
    unsafe {
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), (&raw mut *req).cast::<u8>(), n);
    }

    // As the server thread does (server.rs, `respond`).
    let mut buf = [WireContact::default(); MAX_CONTACTS];
    let contacts = req.wire_contacts(&mut buf).unwrap_or(&[]);
    let fields = req.fields();
    let checked = check_request(&fields, contacts, &limits);

    // The record it would log, and its log form (as the writer thread makes it).
    let request = if req.kind == kind::REGISTER {
        (*req).clone()
    } else {
        req.header_only()
    };
    let rec = Record {
        id: 1,
        t_ns: 1_700_000_000_000_000_000,
        handle_ns: 1000,
        client: 0x1234,
        request,
        // As sent (garbage included); read through `fields`, which reads the count field
        // itself (a slice of the contacts would trust it).
        contacts_len: fields.contacts_len,
        response: Response::default(),
    };
    let logged = log_request(&rec, &limits);
    let json = serde_json::to_vec(&logged).expect("a log request serializes");
    let back: LogRequest = serde_json::from_slice(&json).expect("a logged request reads back");
    let (f2, c2, l2) = back.fields().expect("a logged request has its fields");
    let replayed = check_request(&f2, &c2, &l2);
    assert_eq!(
        verdict(&checked),
        verdict(&replayed),
        "replay of the log disagrees"
    );

    match checked {
        Ok(Accepted::Register(mut solver)) => {
            check_solution(solver.solve(), &|| describe(&fields, contacts, &limits));
        }
        Ok(Accepted::Solve) => {
            // A registered session (the demo grasp, built once) solving the request's wrench.
            thread_local! {
                static DEMO: std::cell::RefCell<fop::Solver> = std::cell::RefCell::new(
                    fop::Solver::new(&fopd::demo::demo_grasp(), fop::Settings::default()).unwrap(),
                );
            }
            DEMO.with_borrow_mut(|solver| match solver.set_wrench(fields.wrench) {
                Ok(()) => check_solution(solver.solve(), &|| {
                    format!("the demo grasp with wrench {:?}", fields.wrench)
                }),
                Err(e) => assert_eq!(e.field, fop::Field::Wrench, "{e}"),
            });
        }
        _ => {}
    }

    // SAFETY: the count field is at this offset (fopd::msg layout, checked by its tests);
    // zero it so that the request's drop does not trust a garbage length.
    unsafe {
        std::ptr::write_bytes((&raw mut *req).cast::<u8>().add(CONTACTS_LEN_OFFSET), 0, 8);
    }
    drop(req);
});
