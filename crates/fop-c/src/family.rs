//! Families of FOPs: force closure (with the closure measure G and the eq. (19) certificate)
//! and the worst case over a box of external wrenches (`fop::family`).

use fop::family::{BoxOptions, ClosureOptions, Origin, UnitWrenches, Verdict, VertexOrder};

use crate::error::{Error, FOP_ERROR_INVALID, FopCode, deref, deref_mut, guard};
use crate::problem::FopProblem;
use crate::solver::{FopSettings, FopStatus, settings_arg, status_code};

/// A force-closure verdict: one of the `FOP_VERDICT_*` values.
pub type FopVerdict = u32;
/// Every unit wrench is resisted: the grasp is in force closure.
pub const FOP_VERDICT_CLOSURE: FopVerdict = 0;
/// Some unit wrench cannot be resisted (`has_failure`, the wrench and its certificate).
pub const FOP_VERDICT_NO_CLOSURE: FopVerdict = 1;
/// A unit FOP ended without holding forces or a certificate.
pub const FOP_VERDICT_UNDECIDED: FopVerdict = 2;

/// `FopClosureOptions::wrenches`: the 12 unit wrenches ±e_k (G bounds F* by G·‖w‖₁).
pub const FOP_UNIT_AXES: u32 = 0;
/// `FopClosureOptions::wrenches`: the 7 simplex vertices (fewer FOPs).
pub const FOP_UNIT_SIMPLEX: u32 = 1;

/// `FopClosureOptions::origin`: unit torques about the global origin (the corpus's G).
pub const FOP_ORIGIN_GLOBAL: u32 = 0;
/// `FopClosureOptions::origin`: about the centroid of the contact positions.
pub const FOP_ORIGIN_CENTROID: u32 = 1;
/// `FopClosureOptions::origin`: about `origin_point`.
pub const FOP_ORIGIN_POINT: u32 = 2;

/// `FopBoxOptions::order`: vertices 0, 1, …, 63.
pub const FOP_ORDER_NATURAL: u32 = 0;
/// `FopBoxOptions::order`: Gray code (neighbouring vertices differ in one component).
pub const FOP_ORDER_GRAY: u32 = 1;
/// `FopBoxOptions::order`: decreasing value predicted from the centre's dual (the default).
pub const FOP_ORDER_GRADIENT: u32 = 2;

/// How a force-closure test runs. Start from `fop_closure_options_default()`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FopClosureOptions {
    /// `FOP_UNIT_AXES` (default) or `FOP_UNIT_SIMPLEX`.
    pub wrenches: u32,
    /// `FOP_ORIGIN_GLOBAL` (default), `FOP_ORIGIN_CENTROID` or `FOP_ORIGIN_POINT`.
    pub origin: u32,
    /// The torque origin when `origin` is `FOP_ORIGIN_POINT`.
    pub origin_point: [f64; 3],
    /// 1: warm-start each unit FOP from the previous one; default 0.
    pub warm_start: u32,
    /// 1: stop each unit FOP once provably below the current largest optimum; default 0.
    pub short_circuit: u32,
    /// 1: stop at the first unit wrench that cannot be resisted (default); 0: solve all.
    pub stop_at_failure: u32,
    /// Threads, ≥ 1; default 1.
    pub threads: u32,
}

/// The result of a force-closure test.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FopClosure {
    /// A `FOP_VERDICT_*` value.
    pub verdict: FopVerdict,
    /// G = max_j F*(u_j), the value of the worst unit FOP (+∞ without closure).
    pub measure: f64,
    /// Certified lower end of G.
    pub measure_lower: f64,
    /// The torque origin used (global coordinates).
    pub origin: [f64; 3],
    /// Whether a unit wrench that cannot be resisted was found.
    pub has_failure: bool,
    /// Which unit wrench (2k for +e_k, 2k+1 for −e_k with the axes).
    pub failure_unit: u32,
    /// That wrench (torque about the global origin).
    pub failure_wrench: [f64; 6],
    /// Whether `certificate` holds a strict proof (absent when the failing FOP was only
    /// practically infeasible).
    pub has_certificate: bool,
    /// v of eq. (19): A_iᵀv in every dual cone, vᵀ(failure_wrench) > 0; unit length.
    pub certificate: [f64; 6],
    /// FOPs solved.
    pub fops: u64,
    /// Newton steps over all of them.
    pub newton_steps: u64,
}

/// How the wrench-box worst case runs. Start from `fop_box_options_default()`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FopBoxOptions {
    /// 1: warm-start each FOP from the previous (default).
    pub warm_start: u32,
    /// 1: stop each vertex once it provably cannot be the worst (default).
    pub short_circuit: u32,
    /// `FOP_ORDER_*`; default `FOP_ORDER_GRADIENT`.
    pub order: u32,
    /// Threads, ≥ 1; default 1.
    pub threads: u32,
}

/// The result of a worst-case analysis over a wrench box (64 vertices and the centre).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FopWorstCase {
    /// `FOP_STATUS_OPTIMAL` (certified), `FOP_STATUS_INFEASIBLE` or
    /// `FOP_STATUS_PRACTICALLY_INFEASIBLE` (some wrench of the box cannot be held; value +∞),
    /// or a failure status.
    pub status: FopStatus,
    /// The largest optimum over the box.
    pub value: f64,
    /// Certified lower end: the worst case lies in [lower_bound, value].
    pub lower_bound: f64,
    /// The worst wrench (or the one that cannot be held).
    pub vertex: [f64; 6],
    /// Its number 0..63 (bit k set: component k at the upper corner), 64 for the centre, −1
    /// if the family failed before any vertex.
    pub vertex_index: i32,
    /// FOPs solved.
    pub fops: u64,
    /// Newton steps over all of them.
    pub newton_steps: u64,
    /// Members stopped early by the short-circuit.
    pub short_circuited: u64,
}

fn flag(x: u32, field: &'static str) -> Result<bool, Error> {
    match x {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err(Error::new(FOP_ERROR_INVALID, field, "must be 0 or 1")),
    }
}

fn threads(x: u32, field: &'static str) -> Result<usize, Error> {
    if x == 0 {
        return Err(Error::new(FOP_ERROR_INVALID, field, "must be at least 1"));
    }
    Ok(x as usize)
}

/// The default force-closure options (12 axes, global origin, no warm start, no
/// short-circuit, stop at the first failure, one thread).
#[unsafe(no_mangle)]
pub extern "C" fn fop_closure_options_default() -> FopClosureOptions {
    let d = ClosureOptions::default();
    FopClosureOptions {
        wrenches: FOP_UNIT_AXES,
        origin: FOP_ORIGIN_GLOBAL,
        origin_point: [0.0; 3],
        warm_start: u32::from(d.warm_start),
        short_circuit: u32::from(d.short_circuit),
        stop_at_failure: u32::from(d.stop_at_failure),
        threads: 1,
    }
}

/// The default worst-case options (warm start, short-circuit, gradient order, one thread).
#[unsafe(no_mangle)]
pub extern "C" fn fop_box_options_default() -> FopBoxOptions {
    let d = BoxOptions::default();
    FopBoxOptions {
        warm_start: u32::from(d.warm_start),
        short_circuit: u32::from(d.short_circuit),
        order: FOP_ORDER_GRADIENT,
        threads: 1,
    }
}

fn closure_options(o: &FopClosureOptions) -> Result<ClosureOptions, Error> {
    let wrenches = match o.wrenches {
        FOP_UNIT_AXES => UnitWrenches::Axes,
        FOP_UNIT_SIMPLEX => UnitWrenches::Simplex,
        _ => {
            return Err(Error::new(
                FOP_ERROR_INVALID,
                "options.wrenches",
                "unknown code (0 axes, 1 simplex)",
            ));
        }
    };
    let origin = match o.origin {
        FOP_ORIGIN_GLOBAL => Origin::Global,
        FOP_ORIGIN_CENTROID => Origin::Centroid,
        FOP_ORIGIN_POINT => {
            if o.origin_point.iter().any(|x| !x.is_finite()) {
                return Err(Error::new(
                    FOP_ERROR_INVALID,
                    "options.origin_point",
                    "must be finite (no NaN or infinity)",
                ));
            }
            Origin::Point(o.origin_point)
        }
        _ => {
            return Err(Error::new(
                FOP_ERROR_INVALID,
                "options.origin",
                "unknown code (0 global, 1 centroid, 2 point)",
            ));
        }
    };
    Ok(ClosureOptions {
        wrenches,
        origin,
        warm_start: flag(o.warm_start, "options.warm_start")?,
        short_circuit: flag(o.short_circuit, "options.short_circuit")?,
        stop_at_failure: flag(o.stop_at_failure, "options.stop_at_failure")?,
        threads: threads(o.threads, "options.threads")?,
    })
}

fn box_options(o: &FopBoxOptions) -> Result<BoxOptions, Error> {
    let order = match o.order {
        FOP_ORDER_NATURAL => VertexOrder::Natural,
        FOP_ORDER_GRAY => VertexOrder::Gray,
        FOP_ORDER_GRADIENT => VertexOrder::Gradient,
        _ => {
            return Err(Error::new(
                FOP_ERROR_INVALID,
                "options.order",
                "unknown code (0 natural, 1 gray, 2 gradient)",
            ));
        }
    };
    Ok(BoxOptions {
        warm_start: flag(o.warm_start, "options.warm_start")?,
        short_circuit: flag(o.short_circuit, "options.short_circuit")?,
        order,
        threads: threads(o.threads, "options.threads")?,
    })
}

/// Tests force closure of the problem's contacts with its objective (its wrench is ignored)
/// and computes the closure measure G. `settings` and `options` may be NULL (defaults).
///
/// # Safety
/// `problem` NULL or valid; `settings`, `options` NULL or valid; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_force_closure(
    problem: *const FopProblem,
    settings: *const FopSettings,
    options: *const FopClosureOptions,
    out: *mut FopClosure,
) -> FopCode {
    guard(|| {
        // SAFETY: the caller guarantees NULL or valid pointers.
        let (p, settings, out) = unsafe {
            (
                deref(problem, "problem")?,
                settings_arg(settings)?,
                deref_mut(out, "out")?,
            )
        };
        // SAFETY: as above.
        let opts = match unsafe { options.as_ref() } {
            None => ClosureOptions::default(),
            Some(o) => closure_options(o)?,
        };
        let c = fop::family::force_closure(&p.problem, settings, &opts)
            .map_err(|e| crate::error::Error::setup(&e))?;
        let failure = c.failure.as_ref();
        let cert = failure.and_then(|f| f.certificate);
        *out = FopClosure {
            verdict: match c.verdict {
                Verdict::Closure => FOP_VERDICT_CLOSURE,
                Verdict::NoClosure => FOP_VERDICT_NO_CLOSURE,
                Verdict::Undecided => FOP_VERDICT_UNDECIDED,
            },
            measure: c.measure,
            measure_lower: c.measure_lower,
            origin: c.origin,
            has_failure: failure.is_some(),
            failure_unit: failure.map_or(0, |f| f.unit as u32),
            failure_wrench: failure.map_or([0.0; 6], |f| f.wrench),
            has_certificate: cert.is_some(),
            certificate: cert.unwrap_or([0.0; 6]),
            fops: c.stats.fops as u64,
            newton_steps: c.stats.newton_steps,
        };
        Ok(())
    })
}

/// The worst case of the problem over a box of external wrenches `lower ≤ w ≤ upper` (6
/// numbers each; both NULL: the problem's own `wrench_box` from its document), certified in
/// [lower_bound, value]. `settings` and `options` may be NULL (defaults).
///
/// # Safety
/// `problem` NULL or valid; `lower`, `upper` NULL or 6 doubles each; `settings`, `options`
/// NULL or valid; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fop_worst_case(
    problem: *const FopProblem,
    lower: *const f64,
    upper: *const f64,
    settings: *const FopSettings,
    options: *const FopBoxOptions,
    out: *mut FopWorstCase,
) -> FopCode {
    guard(|| {
        // SAFETY: the caller guarantees NULL or valid pointers.
        let (p, settings, out) = unsafe {
            (
                deref(problem, "problem")?,
                settings_arg(settings)?,
                deref_mut(out, "out")?,
            )
        };
        let bx = match (lower.is_null(), upper.is_null()) {
            (true, true) => p.wrench_box.ok_or_else(|| {
                Error::new(
                    FOP_ERROR_INVALID,
                    "wrench_box",
                    "the problem has no wrench_box; pass lower and upper",
                )
            })?,
            // SAFETY: the caller guarantees 6 doubles each (NULL is reported).
            _ => unsafe {
                fop::family::WrenchBox {
                    lower: crate::error::array::<6>(lower, "lower")?,
                    upper: crate::error::array::<6>(upper, "upper")?,
                }
            },
        };
        // SAFETY: as above.
        let opts = match unsafe { options.as_ref() } {
            None => BoxOptions::default(),
            Some(o) => box_options(o)?,
        };
        let mut solver = fop::Solver::new(&p.problem, settings).map_err(|e| Error::setup(&e))?;
        let w = fop::family::worst_case(&mut solver, &bx, &opts).map_err(|e| {
            let mut err = Error::setup(&e);
            if e.field == fop::Field::Wrench && e.reason.starts_with("wrench_box") {
                err.field = "wrench_box".into();
            }
            err
        })?;
        *out = FopWorstCase {
            status: status_code(w.status),
            value: w.value,
            lower_bound: w.lower_bound,
            vertex: w.vertex,
            vertex_index: w.vertex_index.map_or(-1, |i| i as i32),
            fops: w.stats.fops as u64,
            newton_steps: w.stats.newton_steps,
            short_circuited: w.stats.short_circuited as u64,
        };
        Ok(())
    })
}
