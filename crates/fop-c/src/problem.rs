//! Problems: built from contact structs or plain arrays, or read from the JSON problem format
//! (`docs/problem-format.md`).

use std::ffi::{CStr, c_char};

use fop_models::format::{ProblemFile, read_problems};

use crate::error::{
    Error, FOP_ERROR_FORMAT, FOP_ERROR_INVALID, FOP_ERROR_IO, FOP_ERROR_LENGTH, FopCode, array,
    deref, deref_mut, guard, guard_value, numbers,
};

/// An objective code: one of the `FOP_OBJECTIVE_*` values.
pub type FopObjective = u32;
/// max_i ‖f_i‖ (the paper's FOP; the default).
pub const FOP_OBJECTIVE_MAX_FORCE: FopObjective = 0;
/// Σ_i ‖f_i‖.
pub const FOP_OBJECTIVE_SUM_FORCE: FopObjective = 1;
/// Σ_i ‖f_i‖².
pub const FOP_OBJECTIVE_SUM_SQUARES: FopObjective = 2;
/// max_i f_z,i.
pub const FOP_OBJECTIVE_MAX_NORMAL: FopObjective = 3;

/// `FopContact::flags` bit: `tangent` is given (else the library picks the local x axis).
pub const FOP_CONTACT_TANGENT: u32 = 1;
/// `FopContact::flags` bit: a soft contact (elliptic model) with coefficient `torsion`.
pub const FOP_CONTACT_SOFT: u32 = 2;
/// `FopContact::flags` bit: `max_normal` bounds the normal force from above.
pub const FOP_CONTACT_MAX_NORMAL: u32 = 4;
/// `FopContact::flags` bit: `min_normal` bounds the normal force from below.
pub const FOP_CONTACT_MIN_NORMAL: u32 = 8;
/// Every `FopContact::flags` bit; others are rejected.
const CONTACT_FLAGS: u32 =
    FOP_CONTACT_TANGENT | FOP_CONTACT_SOFT | FOP_CONTACT_MAX_NORMAL | FOP_CONTACT_MIN_NORMAL;

/// One contact, plain data (SI units, global frame). Optional fields are used only when their
/// bit is set in `flags`; their value is ignored otherwise.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FopContact {
    /// Contact point p.
    pub position: [f64; 3],
    /// Surface normal pointing into the object; any non-zero length.
    pub normal: [f64; 3],
    /// Local x axis (projected onto the contact plane), if `FOP_CONTACT_TANGENT`.
    pub tangent: [f64; 3],
    /// Coulomb friction coefficient μ > 0.
    pub mu: f64,
    /// Torsional coefficient γ > 0 in metres, if `FOP_CONTACT_SOFT`.
    pub torsion: f64,
    /// Upper bound on the normal force f_z, if `FOP_CONTACT_MAX_NORMAL`.
    pub max_normal: f64,
    /// Lower bound on the normal force f_z, if `FOP_CONTACT_MIN_NORMAL`.
    pub min_normal: f64,
    /// `FOP_CONTACT_*` bits.
    pub flags: u32,
}

/// A problem: contacts, external wrench, objective, and optionally a wrench box (from a
/// problem document) for `fop_worst_case`. Opaque; create with `fop_problem_new`,
/// `fop_problem_from_arrays`, `fop_problem_from_json` or `fop_problem_from_json_file`, free
/// with `fop_problem_free`.
pub struct FopProblem {
    pub(crate) problem: fop::Problem,
    pub(crate) name: Option<std::ffi::CString>,
    pub(crate) wrench_box: Option<fop::family::WrenchBox>,
}

pub(crate) fn objective_of(
    code: FopObjective,
    field: &'static str,
) -> Result<fop::Objective, Error> {
    fop::Objective::ALL
        .get(code as usize)
        .copied()
        .ok_or_else(|| Error::new(FOP_ERROR_INVALID, field, "unknown objective code (0-3)"))
}

pub(crate) fn objective_code(o: fop::Objective) -> FopObjective {
    match o {
        fop::Objective::MaxForce => FOP_OBJECTIVE_MAX_FORCE,
        fop::Objective::SumForce => FOP_OBJECTIVE_SUM_FORCE,
        fop::Objective::SumSquares => FOP_OBJECTIVE_SUM_SQUARES,
        fop::Objective::MaxNormal => FOP_OBJECTIVE_MAX_NORMAL,
    }
}

/// The library contact of a C contact (flags checked; values are checked by the caller).
pub(crate) fn contact_of(c: &FopContact, i: usize) -> Result<fop::Contact, Error> {
    if c.flags & !CONTACT_FLAGS != 0 {
        let mut e = Error::owned(
            FOP_ERROR_INVALID,
            format!("contacts[{i}].flags"),
            format!("unknown bits {:#x}", c.flags & !CONTACT_FLAGS),
        );
        e.contact = Some(i);
        return Err(e);
    }
    let has = |bit: u32| c.flags & bit != 0;
    Ok(fop::Contact {
        position: c.position,
        normal: c.normal,
        tangent: has(FOP_CONTACT_TANGENT).then_some(c.tangent),
        mu: c.mu,
        torsion: has(FOP_CONTACT_SOFT).then_some(c.torsion),
        max_normal: has(FOP_CONTACT_MAX_NORMAL).then_some(c.max_normal),
        min_normal: has(FOP_CONTACT_MIN_NORMAL).then_some(c.min_normal),
    })
}

/// The C contact of a library contact.
pub(crate) fn contact_to_c(c: &fop::Contact) -> FopContact {
    let mut flags = 0;
    let mut bit = |b: bool, f: u32| {
        if b {
            flags |= f;
        }
    };
    bit(c.tangent.is_some(), FOP_CONTACT_TANGENT);
    bit(c.torsion.is_some(), FOP_CONTACT_SOFT);
    bit(c.max_normal.is_some(), FOP_CONTACT_MAX_NORMAL);
    bit(c.min_normal.is_some(), FOP_CONTACT_MIN_NORMAL);
    FopContact {
        position: c.position,
        normal: c.normal,
        tangent: c.tangent.unwrap_or([0.0; 3]),
        mu: c.mu,
        torsion: c.torsion.unwrap_or(0.0),
        max_normal: c.max_normal.unwrap_or(0.0),
        min_normal: c.min_normal.unwrap_or(0.0),
        flags,
    }
}

/// Checks a problem's values as the problem format does (finite numbers, non-zero normals,
/// μ > 0, …), naming the contact and field. The solver checks once more when it is built
/// (magnitudes, strict bound order).
pub(crate) fn validate(problem: &fop::Problem) -> Result<(), Error> {
    ProblemFile::from_problem(None, problem)
        .validate()
        .map_err(|e| Error::format(&e, FOP_ERROR_INVALID))
}

fn boxed(problem: FopProblem, out: *mut *mut FopProblem) -> Result<(), Error> {
    // SAFETY: `out` was checked non-NULL by the caller of `boxed`.
    unsafe { *out = Box::into_raw(Box::new(problem)) };
    Ok(())
}

fn check_out(out: *mut *mut FopProblem) -> Result<(), Error> {
    if out.is_null() {
        return Err(Error::null("out"));
    }
    // SAFETY: non-NULL, and the caller promises it is writable.
    unsafe { *out = std::ptr::null_mut() };
    Ok(())
}

/// Builds a problem from `num_contacts` contacts, the external wrench (6 numbers: force,
/// then torque about the global origin) and an objective. The values are checked; on success
/// `*out` is a new problem the caller owns (free it with `fop_problem_free`), on failure
/// `*out` is NULL.
///
/// # Safety
/// `contacts` points to `num_contacts` contacts, `wrench` to 6 doubles, `out` is writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_problem_new(
    contacts: *const FopContact,
    num_contacts: usize,
    wrench: *const f64,
    objective: FopObjective,
    out: *mut *mut FopProblem,
) -> FopCode {
    guard(|| {
        check_out(out)?;
        if num_contacts == 0 {
            return Err(Error::new(
                FOP_ERROR_INVALID,
                "contacts",
                "must have at least one contact",
            ));
        }
        if contacts.is_null() {
            return Err(Error::null("contacts"));
        }
        // SAFETY: the caller guarantees `num_contacts` contacts at `contacts`.
        let cs = unsafe { std::slice::from_raw_parts(contacts, num_contacts) };
        // SAFETY: the caller guarantees 6 doubles.
        let wrench = unsafe { array::<6>(wrench, "wrench") }?;
        let problem = fop::Problem {
            contacts: cs
                .iter()
                .enumerate()
                .map(|(i, c)| contact_of(c, i))
                .collect::<Result<_, _>>()?,
            wrench,
            objective: objective_of(objective, "objective")?,
        };
        validate(&problem)?;
        boxed(
            FopProblem {
                problem,
                name: None,
                wrench_box: None,
            },
            out,
        )
    })
}

/// Builds a problem of `num_contacts` contacts from plain arrays, contact i at
/// `positions[3i..3i+3]`, `normals[3i..3i+3]`, `mu[i]`. The optional arrays are all or
/// nothing: NULL means no contact has that field (`tangents`: 3 per contact; `torsion`: γ per
/// contact, making every contact soft; `max_normal`, `min_normal`: one bound per contact).
/// Mixed grasps (some soft, some bounded) use `fop_problem_new`. `*out` as for
/// `fop_problem_new`.
///
/// # Safety
/// Each non-NULL array holds the stated number of doubles; `wrench` 6; `out` is writable.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fop_problem_from_arrays(
    num_contacts: usize,
    positions: *const f64,
    normals: *const f64,
    mu: *const f64,
    tangents: *const f64,
    torsion: *const f64,
    max_normal: *const f64,
    min_normal: *const f64,
    wrench: *const f64,
    objective: FopObjective,
    out: *mut *mut FopProblem,
) -> FopCode {
    guard(|| {
        check_out(out)?;
        let m = num_contacts;
        if m == 0 {
            return Err(Error::new(
                FOP_ERROR_INVALID,
                "contacts",
                "must have at least one contact (num_contacts is 0)",
            ));
        }
        let opt = |p: *const f64, len: usize, arg: &'static str| -> Result<Option<&[f64]>, Error> {
            if p.is_null() {
                Ok(None)
            } else {
                // SAFETY: the caller guarantees `len` doubles at a non-NULL `p`.
                unsafe { numbers(p, len, arg) }.map(Some)
            }
        };
        // SAFETY: the caller guarantees the lengths of the required arrays.
        let (pos, nor, mus) = unsafe {
            (
                numbers(positions, 3 * m, "positions")?,
                numbers(normals, 3 * m, "normals")?,
                numbers(mu, m, "mu")?,
            )
        };
        let tan = opt(tangents, 3 * m, "tangents")?;
        let tor = opt(torsion, m, "torsion")?;
        let hi = opt(max_normal, m, "max_normal")?;
        let lo = opt(min_normal, m, "min_normal")?;
        let v3 = |s: &[f64], i: usize| [s[3 * i], s[3 * i + 1], s[3 * i + 2]];
        let contacts = (0..m)
            .map(|i| fop::Contact {
                position: v3(pos, i),
                normal: v3(nor, i),
                tangent: tan.map(|t| v3(t, i)),
                mu: mus[i],
                torsion: tor.map(|t| t[i]),
                max_normal: hi.map(|t| t[i]),
                min_normal: lo.map(|t| t[i]),
            })
            .collect();
        // SAFETY: the caller guarantees 6 doubles.
        let wrench = unsafe { array::<6>(wrench, "wrench") }?;
        let problem = fop::Problem {
            contacts,
            wrench,
            objective: objective_of(objective, "objective")?,
        };
        validate(&problem)?;
        boxed(
            FopProblem {
                problem,
                name: None,
                wrench_box: None,
            },
            out,
        )
    })
}

fn from_text(text: &str, out: *mut *mut FopProblem) -> Result<(), Error> {
    let mut entries = read_problems(text);
    if entries.len() != 1 {
        return Err(Error::owned(
            FOP_ERROR_FORMAT,
            "",
            format!(
                "expected one problem document, found {} (pass JSON Lines one line at a time)",
                entries.len()
            ),
        ));
    }
    let entry = entries.remove(0);
    let file = entry
        .problem
        .map_err(|e| Error::format(&e, FOP_ERROR_FORMAT))?;
    let wrench_box = file.wrench_box.as_ref().map(|b| fop::family::WrenchBox {
        lower: b.lower,
        upper: b.upper,
    });
    let name = file
        .name
        .as_deref()
        .map(|n| std::ffi::CString::new(n.replace('\0', "")).unwrap_or_default());
    boxed(
        FopProblem {
            problem: file.to_problem(),
            name,
            wrench_box,
        },
        out,
    )
}

/// Reads one problem document (`docs/problem-format.md`) from the NUL-terminated UTF-8
/// `json`: a problem object, or a corpus line `{"problem": …, "reference": …}`. Its name and
/// `wrench_box` are kept. A syntax or structure error is `FOP_ERROR_FORMAT`, a bad value
/// `FOP_ERROR_FORMAT` too, naming the field (`contacts[1].mu`). `*out` as for
/// `fop_problem_new`.
///
/// # Safety
/// `json` is a NUL-terminated string; `out` is writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_problem_from_json(
    json: *const c_char,
    out: *mut *mut FopProblem,
) -> FopCode {
    guard(|| {
        check_out(out)?;
        if json.is_null() {
            return Err(Error::null("json"));
        }
        // SAFETY: the caller guarantees a NUL-terminated string.
        let text = unsafe { CStr::from_ptr(json) }
            .to_str()
            .map_err(|_| Error::new(FOP_ERROR_FORMAT, "json", "is not valid UTF-8"))?;
        from_text(text, out)
    })
}

/// Reads one problem document from the file at `path` (NUL-terminated), as
/// `fop_problem_from_json`. A file that cannot be read is `FOP_ERROR_IO`.
///
/// # Safety
/// `path` is a NUL-terminated string; `out` is writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_problem_from_json_file(
    path: *const c_char,
    out: *mut *mut FopProblem,
) -> FopCode {
    guard(|| {
        check_out(out)?;
        if path.is_null() {
            return Err(Error::null("path"));
        }
        // SAFETY: the caller guarantees a NUL-terminated string.
        let path = unsafe { CStr::from_ptr(path) }
            .to_string_lossy()
            .into_owned();
        let text = std::fs::read_to_string(&path)
            .map_err(|e| Error::owned(FOP_ERROR_IO, "path", format!("{path}: {e}")))?;
        from_text(&text, out)
    })
}

/// Frees a problem. NULL is allowed (nothing happens). Solvers built from it do not need it.
///
/// # Safety
/// `problem` is NULL or a problem from this library, not freed before.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_problem_free(problem: *mut FopProblem) {
    if !problem.is_null() {
        // SAFETY: the caller guarantees it came from Box::into_raw here and is freed once.
        unsafe { crate::error::free_box(problem) };
    }
}

/// Number of contacts of `problem` (0 if NULL).
///
/// # Safety
/// `problem` is NULL or a valid problem.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_problem_num_contacts(problem: *const FopProblem) -> usize {
    // SAFETY: the caller guarantees NULL or valid.
    guard_value(0, || {
        Ok(unsafe { deref(problem, "problem") }?.problem.contacts.len())
    })
}

/// The objective of `problem` (`FOP_OBJECTIVE_MAX_FORCE` if NULL).
///
/// # Safety
/// `problem` is NULL or a valid problem.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_problem_objective(problem: *const FopProblem) -> FopObjective {
    guard_value(FOP_OBJECTIVE_MAX_FORCE, || {
        // SAFETY: the caller guarantees NULL or valid.
        Ok(objective_code(
            unsafe { deref(problem, "problem") }?.problem.objective,
        ))
    })
}

/// The problem's name from its document, or NULL if it has none. The string belongs to the
/// problem (valid until it is freed).
///
/// # Safety
/// `problem` is NULL or a valid problem.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_problem_name(problem: *const FopProblem) -> *const c_char {
    guard_value(std::ptr::null(), || {
        // SAFETY: the caller guarantees NULL or valid.
        let p = unsafe { deref(problem, "problem") }?;
        Ok(p.name.as_ref().map_or(std::ptr::null(), |n| n.as_ptr()))
    })
}

/// Copies the problem's wrench into `wrench` (6 numbers).
///
/// # Safety
/// `problem` is NULL or valid; `wrench` is NULL or writable for 6 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_problem_wrench(
    problem: *const FopProblem,
    wrench: *mut f64,
) -> FopCode {
    guard(|| {
        // SAFETY: the caller guarantees NULL or valid.
        let p = unsafe { deref(problem, "problem") }?;
        if wrench.is_null() {
            return Err(Error::null("wrench"));
        }
        // SAFETY: writable for 6 doubles.
        unsafe { std::slice::from_raw_parts_mut(wrench, 6) }.copy_from_slice(&p.problem.wrench);
        Ok(())
    })
}

/// Replaces the problem's wrench (6 finite numbers).
///
/// # Safety
/// `problem` is NULL or valid; `wrench` is NULL or points to 6 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_problem_set_wrench(
    problem: *mut FopProblem,
    wrench: *const f64,
) -> FopCode {
    guard(|| {
        // SAFETY: the caller guarantees NULL or valid.
        let p = unsafe { deref_mut(problem, "problem") }?;
        // SAFETY: 6 doubles.
        let w = unsafe { array::<6>(wrench, "wrench") }?;
        crate::error::check_wrench(&w, "wrench")?;
        p.problem.wrench = w;
        Ok(())
    })
}

/// Copies contact `index` into `*contact`.
///
/// # Safety
/// `problem` is NULL or valid; `contact` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_problem_contact(
    problem: *const FopProblem,
    index: usize,
    contact: *mut FopContact,
) -> FopCode {
    guard(|| {
        // SAFETY: the caller guarantees NULL or valid.
        let p = unsafe { deref(problem, "problem") }?;
        // SAFETY: NULL or writable.
        let out = unsafe { deref_mut(contact, "contact") }?;
        let c = p.problem.contacts.get(index).ok_or_else(|| {
            Error::owned(
                FOP_ERROR_LENGTH,
                "index",
                format!(
                    "{index} is out of range ({} contacts)",
                    p.problem.contacts.len()
                ),
            )
        })?;
        *out = contact_to_c(c);
        Ok(())
    })
}

/// Whether the problem carries a wrench box (from its document's `wrench_box`); if so, and
/// `lower`/`upper` are not NULL, copies its corners (6 numbers each).
///
/// # Safety
/// `problem` is NULL or valid; `lower`, `upper` are NULL or writable for 6 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_problem_wrench_box(
    problem: *const FopProblem,
    lower: *mut f64,
    upper: *mut f64,
) -> bool {
    guard_value(false, || {
        // SAFETY: the caller guarantees NULL or valid.
        let p = unsafe { deref(problem, "problem") }?;
        let Some(b) = &p.wrench_box else {
            return Ok(false);
        };
        for (dst, src) in [(lower, &b.lower), (upper, &b.upper)] {
            if !dst.is_null() {
                // SAFETY: writable for 6 doubles.
                unsafe { std::slice::from_raw_parts_mut(dst, 6) }.copy_from_slice(src);
            }
        }
        Ok(true)
    })
}

/// Writes the problem as one JSON line of the problem format into `buf` (capacity `cap`
/// bytes, NUL included) and the length without the NUL into `*len` (if not NULL). If `cap`
/// is too small (or `buf` is NULL), nothing is written, `*len` is the length needed and the
/// code is `FOP_ERROR_LENGTH`.
///
/// # Safety
/// `problem` is NULL or valid; `buf` is NULL or writable for `cap` bytes; `len` NULL or
/// writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_problem_to_json(
    problem: *const FopProblem,
    buf: *mut c_char,
    cap: usize,
    len: *mut usize,
) -> FopCode {
    guard(|| {
        // SAFETY: the caller guarantees NULL or valid.
        let p = unsafe { deref(problem, "problem") }?;
        let mut file = ProblemFile::from_problem(
            p.name.as_ref().map(|n| n.to_string_lossy().into_owned()),
            &p.problem,
        );
        file.wrench_box = p.wrench_box.map(|b| fop_models::format::WrenchBox {
            lower: b.lower,
            upper: b.upper,
        });
        let text = file.to_json_line();
        if !len.is_null() {
            // SAFETY: writable.
            unsafe { *len = text.len() };
        }
        if buf.is_null() || cap < text.len() + 1 {
            return Err(Error::owned(
                FOP_ERROR_LENGTH,
                "cap",
                format!("needs {} bytes, got {cap}", text.len() + 1),
            ));
        }
        // SAFETY: `buf` is writable for `cap` ≥ len + 1 bytes.
        unsafe {
            std::ptr::copy_nonoverlapping(text.as_ptr(), buf.cast::<u8>(), text.len());
            *buf.add(text.len()) = 0;
        }
        Ok(())
    })
}
