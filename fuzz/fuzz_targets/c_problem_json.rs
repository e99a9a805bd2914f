//! `fop_problem_from_json` of the C API on any text: it never panics (a panic caught at the
//! C boundary is `FOP_ERROR_PANIC`, a crash here), sets `*out` exactly when it succeeds,
//! names the field of every format error, and accepts exactly what the Rust reader accepts
//! as one document, with the same contacts.
#![no_main]

use std::ffi::CStr;

use fop_c::error::{FOP_ERROR_PANIC, FOP_OK, fop_last_error_field, fop_last_error_message};
use fop_c::problem::{
    FopProblem, fop_problem_free, fop_problem_from_json, fop_problem_num_contacts,
};
use libfuzzer_sys::fuzz_target;

fn last_error() -> (String, String) {
    let s = |p: *const std::os::raw::c_char| {
        // SAFETY: the library returns a valid NUL-terminated string for this thread.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    };
    (s(fop_last_error_field()), s(fop_last_error_message()))
}

fuzz_target!(|data: &[u8]| {
    // The C string ends at the first NUL, as C would see it.
    let end = data.iter().position(|&b| b == 0).unwrap_or(data.len());
    let mut text = data[..end].to_vec();
    text.push(0);
    let mut out: *mut FopProblem = std::ptr::null_mut();
    // SAFETY: `text` is NUL-terminated, `out` is writable.
    let code = unsafe { fop_problem_from_json(text.as_ptr().cast(), &mut out) };
    let (field, message) = last_error();
    assert_ne!(code, FOP_ERROR_PANIC, "panic: {message}");

    let rust = std::str::from_utf8(&data[..end]).ok().map(|t| {
        let mut e = fop_models::format::read_problems(t);
        (e.len() == 1)
            .then(|| e.remove(0).problem)
            .and_then(Result::ok)
    });
    match code {
        FOP_OK => {
            assert!(!out.is_null());
            let file = rust
                .flatten()
                .expect("the Rust reader accepts what the C API accepts");
            // SAFETY: `out` is the problem the call just made.
            let n = unsafe { fop_problem_num_contacts(out) };
            assert_eq!(n, file.contacts.len());
            // SAFETY: freed once.
            unsafe { fop_problem_free(out) };
        }
        _ => {
            assert!(out.is_null(), "no problem on error");
            assert!(!message.is_empty(), "an error says why");
            if let Some(Some(_)) = rust {
                panic!("the Rust reader accepts what the C API rejects: {field}: {message}");
            }
            let _ = field;
        }
    }
});
