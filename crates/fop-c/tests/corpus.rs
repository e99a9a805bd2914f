//! Every line of every reference corpus (`tests/data/*.jsonl`), read through the C interface
//! from its JSON text, agrees bit for bit with the Rust library on the same problem: status,
//! value, lower bound, dual vector, Newton steps, warm-start flag, local and global forces
//! and the certificate, for a cold solve, a warm re-solve after a new wrench and one after a
//! contact change, at 1e-3 and 1e-8; force closure (closure corpus) and the wrench-box worst
//! case (wrench-box corpus) likewise.

use std::ffi::CString;
use std::ptr;

use fop::family::{BoxOptions, ClosureOptions, Verdict, force_closure, worst_case};
use fop::{Settings, Solver};
use fop_c::error::FOP_OK;
use fop_c::family::*;
use fop_c::problem::*;
use fop_c::solver::*;
use fop_workspace::corpus;

const FILES: [&str; 6] = [
    "grasp-point.jsonl",
    "grasp-soft.jsonl",
    "many-contacts.jsonl",
    "objectives-bounds.jsonl",
    "closure.jsonl",
    "wrench-box.jsonl",
];

fn lines(file: &str) -> Vec<String> {
    std::fs::read_to_string(corpus::case_file(file))
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(str::to_string)
        .collect()
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// A C problem from a corpus line's text.
fn c_problem(line: &str) -> *mut FopProblem {
    let text = CString::new(line).unwrap();
    let mut p = ptr::null_mut();
    // SAFETY: a NUL-terminated string and a writable out pointer.
    let code = unsafe { fop_problem_from_json(text.as_ptr(), &mut p) };
    assert_eq!(code, FOP_OK, "{line}");
    p
}

fn c_settings(rel_tol: f64) -> FopSettings {
    let mut s = fop_settings_default();
    s.rel_tol = rel_tol;
    s
}

/// Everything the C interface reports about the solver's last solve, compared with Rust's.
fn same(what: &str, c: *mut FopSolver, sol: &fop::Solution, c_sol: &FopSolution) {
    assert_eq!(c_sol.status, sol.status as u8 as u32, "{what}: status");
    assert_eq!(c_sol.value.to_bits(), sol.value.to_bits(), "{what}: value");
    assert_eq!(
        c_sol.lower_bound.to_bits(),
        sol.lower_bound.to_bits(),
        "{what}: lower_bound"
    );
    assert_eq!(bits(&c_sol.dual), bits(&sol.dual), "{what}: dual");
    assert_eq!(c_sol.steps.phase1, sol.steps.phase1, "{what}: phase1");
    assert_eq!(c_sol.steps.phase2, sol.steps.phase2, "{what}: phase2");
    assert_eq!(c_sol.steps.primal_dual, sol.steps.primal_dual, "{what}: pd");
    assert_eq!(c_sol.steps.discarded_warm, sol.steps.discarded_warm);
    assert_eq!(c_sol.steps.total, sol.steps.total());
    assert_eq!(c_sol.warm_started, sol.warm_started, "{what}: warm_started");
    assert_eq!(c_sol.has_forces, sol.status.has_feasible_forces());
    assert_eq!(c_sol.has_certificate, sol.certificate().is_some());
    let m = sol.num_contacts();
    assert_eq!(c_sol.num_contacts, m);
    let mut local = vec![f64::NAN; 4 * m];
    let mut global = vec![f64::NAN; 6 * m];
    // SAFETY: valid solver, arrays of the stated lengths.
    unsafe {
        assert_eq!(
            fop_solver_forces_local(c, local.as_mut_ptr(), local.len()),
            FOP_OK
        );
        assert_eq!(
            fop_solver_forces_global(c, global.as_mut_ptr(), global.len()),
            FOP_OK
        );
    }
    for i in 0..m {
        let f = sol.force(i);
        let mut want = [0.0; 4];
        want[..f.len()].copy_from_slice(f);
        assert_eq!(
            bits(&local[4 * i..4 * i + 4]),
            bits(&want),
            "{what}: force {i}"
        );
        assert_eq!(
            bits(&global[6 * i..6 * i + 6]),
            bits(sol.force_global(i)),
            "{what}: global force {i}"
        );
    }
    if let Some(cert) = sol.certificate() {
        let (mut v, mut up, mut lo) = ([0.0; 6], vec![0.0; m], vec![0.0; m]);
        // SAFETY: as above.
        let code = unsafe {
            fop_solver_certificate(c, v.as_mut_ptr(), up.as_mut_ptr(), lo.as_mut_ptr(), m)
        };
        assert_eq!(code, FOP_OK);
        assert_eq!(bits(&v), bits(&cert.v), "{what}: certificate");
        assert_eq!(bits(&up), bits(&cert.upper_multipliers));
        assert_eq!(bits(&lo), bits(&cert.lower_multipliers));
    }
}

fn solves_agree(file: &str, rel_tol: f64) -> usize {
    let cases = corpus::load(file);
    let texts = lines(file);
    assert_eq!(cases.len(), texts.len());
    for (case, text) in cases.iter().zip(&texts) {
        let what = format!("{file} {} at {rel_tol:e}", case.name);
        let p = c_problem(text);
        let settings = c_settings(rel_tol);
        let mut c = ptr::null_mut();
        // SAFETY: valid problem, settings and out pointer.
        assert_eq!(unsafe { fop_solver_new(p, &settings, &mut c) }, FOP_OK);
        // SAFETY: the problem is not used again.
        unsafe { fop_problem_free(p) };
        let mut r = Solver::new(&case.problem, Settings::with_rel_tol(rel_tol)).unwrap();
        let mut out = FopSolution {
            status: 99,
            ..fop_solution_zero()
        };

        // Cold.
        // SAFETY: valid solver and out.
        assert_eq!(unsafe { fop_solver_solve(c, &mut out) }, FOP_OK);
        let sol = r.solve().clone();
        same(&format!("{what} cold"), c, &sol, &out);

        // Warm after a new wrench.
        let mut w = case.problem.wrench;
        w[2] *= 1.02;
        w[4] += 1e-3;
        // SAFETY: 6 doubles.
        assert_eq!(unsafe { fop_solver_set_wrench(c, w.as_ptr()) }, FOP_OK);
        r.set_wrench(w).unwrap();
        // SAFETY: as above.
        assert_eq!(unsafe { fop_solver_solve(c, &mut out) }, FOP_OK);
        let sol = r.solve().clone();
        same(&format!("{what} new wrench"), c, &sol, &out);

        // Warm after a contact change: contact 0 moves by 1 mm and loses 5% friction.
        let mut c0 = case.problem.contacts[0].clone();
        c0.position[0] += 1e-3;
        c0.mu *= 0.95;
        let cc = contact_c(&c0);
        // SAFETY: valid solver and contact.
        assert_eq!(unsafe { fop_solver_set_contact(c, 0, &cc) }, FOP_OK);
        r.set_contact(0, &c0).unwrap();
        // SAFETY: as above.
        assert_eq!(unsafe { fop_solver_solve(c, &mut out) }, FOP_OK);
        let sol = r.solve().clone();
        same(&format!("{what} moved contact"), c, &sol, &out);

        // Cold again, explicitly.
        // SAFETY: as above.
        assert_eq!(unsafe { fop_solver_solve_cold(c, &mut out) }, FOP_OK);
        let sol = r.solve_cold().clone();
        same(&format!("{what} solve_cold"), c, &sol, &out);
        // SAFETY: freed once.
        unsafe { fop_solver_free(c) };
    }
    cases.len()
}

fn fop_solution_zero() -> FopSolution {
    FopSolution {
        status: 0,
        value: 0.0,
        lower_bound: 0.0,
        dual: [0.0; 6],
        steps: FopSteps::default(),
        warm_started: false,
        has_forces: false,
        has_certificate: false,
        num_contacts: 0,
        solve_time_ns: 0,
    }
}

fn contact_c(c: &fop::Contact) -> FopContact {
    let mut flags = 0;
    if c.tangent.is_some() {
        flags |= FOP_CONTACT_TANGENT;
    }
    if c.torsion.is_some() {
        flags |= FOP_CONTACT_SOFT;
    }
    if c.max_normal.is_some() {
        flags |= FOP_CONTACT_MAX_NORMAL;
    }
    if c.min_normal.is_some() {
        flags |= FOP_CONTACT_MIN_NORMAL;
    }
    FopContact {
        position: c.position,
        normal: c.normal,
        tangent: c.tangent.unwrap_or_default(),
        mu: c.mu,
        torsion: c.torsion.unwrap_or_default(),
        max_normal: c.max_normal.unwrap_or_default(),
        min_normal: c.min_normal.unwrap_or_default(),
        flags,
    }
}

#[test]
fn every_corpus_line_solves_bit_for_bit_as_in_rust() {
    let mut total = 0;
    for file in FILES {
        for rel_tol in [1e-3, 1e-8] {
            total += solves_agree(file, rel_tol);
        }
    }
    // 695 corpus lines, each at two tolerances.
    assert_eq!(total, 2 * 695);
}

#[test]
fn problems_read_through_c_equal_the_rust_reader() {
    for file in FILES {
        for (case, text) in corpus::load(file).iter().zip(lines(file)) {
            let p = c_problem(&text);
            // SAFETY: valid problem.
            let m = unsafe { fop_problem_num_contacts(p) };
            assert_eq!(m, case.problem.contacts.len());
            for (i, want) in case.problem.contacts.iter().enumerate() {
                let mut got = FopContact::default();
                // SAFETY: valid problem and out.
                assert_eq!(unsafe { fop_problem_contact(p, i, &mut got) }, FOP_OK);
                assert_eq!(got, contact_c(want), "{file} {}: contact {i}", case.name);
            }
            let mut w = [0.0; 6];
            // SAFETY: 6 writable doubles.
            assert_eq!(unsafe { fop_problem_wrench(p, w.as_mut_ptr()) }, FOP_OK);
            assert_eq!(bits(&w), bits(&case.problem.wrench));
            // SAFETY: valid problem.
            let obj = unsafe { fop_problem_objective(p) };
            assert_eq!(
                obj,
                fop::Objective::ALL
                    .iter()
                    .position(|&o| o == case.problem.objective)
                    .unwrap() as u32
            );
            // SAFETY: freed once.
            unsafe { fop_problem_free(p) };
        }
    }
}

#[test]
fn closure_corpus_agrees_bit_for_bit() {
    let file = "closure.jsonl";
    for (case, text) in corpus::load(file).iter().zip(lines(file)) {
        for rel_tol in [1e-3, 1e-6] {
            let p = c_problem(&text);
            let s = c_settings(rel_tol);
            let mut out = std::mem::MaybeUninit::<FopClosure>::zeroed();
            // SAFETY: valid pointers; NULL options are the defaults.
            let code = unsafe { fop_force_closure(p, &s, ptr::null(), out.as_mut_ptr()) };
            assert_eq!(code, FOP_OK);
            // SAFETY: written by the call.
            let out = unsafe { out.assume_init() };
            let r = force_closure(
                &case.problem,
                Settings::with_rel_tol(rel_tol),
                &ClosureOptions::default(),
            )
            .unwrap();
            let what = format!("{} at {rel_tol:e}", case.name);
            let verdict = match r.verdict {
                Verdict::Closure => FOP_VERDICT_CLOSURE,
                Verdict::NoClosure => FOP_VERDICT_NO_CLOSURE,
                Verdict::Undecided => FOP_VERDICT_UNDECIDED,
            };
            assert_eq!(out.verdict, verdict, "{what}");
            assert_eq!(out.measure.to_bits(), r.measure.to_bits(), "{what}");
            assert_eq!(
                out.measure_lower.to_bits(),
                r.measure_lower.to_bits(),
                "{what}"
            );
            assert_eq!(out.has_failure, r.failure.is_some());
            if let Some(f) = &r.failure {
                assert_eq!(out.failure_unit as usize, f.unit);
                assert_eq!(bits(&out.failure_wrench), bits(&f.wrench));
                assert_eq!(out.has_certificate, f.certificate.is_some());
                if let Some(v) = f.certificate {
                    assert_eq!(bits(&out.certificate), bits(&v), "{what}");
                }
            }
            assert_eq!(out.fops, r.stats.fops as u64);
            assert_eq!(out.newton_steps, r.stats.newton_steps);
            // The corpus's own verdict, as a sanity check of the comparison itself.
            let reference = case.reference["force_closure"].as_bool().unwrap();
            assert_eq!(out.verdict == FOP_VERDICT_CLOSURE, reference, "{what}");
            // SAFETY: freed once.
            unsafe { fop_problem_free(p) };
        }
    }
}

#[test]
fn wrench_box_corpus_agrees_bit_for_bit() {
    let file = "wrench-box.jsonl";
    for (case, text) in corpus::load(file).iter().zip(lines(file)) {
        let p = c_problem(&text);
        let box_json = &case.problem_json["wrench_box"];
        let corner =
            |k: &str| -> [f64; 6] { std::array::from_fn(|i| box_json[k][i].as_f64().unwrap()) };
        let bx = fop::family::WrenchBox {
            lower: corner("lower"),
            upper: corner("upper"),
        };
        for rel_tol in [1e-3, 1e-6] {
            let s = c_settings(rel_tol);
            let mut out = std::mem::MaybeUninit::<FopWorstCase>::zeroed();
            // SAFETY: valid pointers; NULL corners take the problem's own box.
            let code = unsafe {
                fop_worst_case(
                    p,
                    ptr::null(),
                    ptr::null(),
                    &s,
                    ptr::null(),
                    out.as_mut_ptr(),
                )
            };
            assert_eq!(code, FOP_OK);
            // SAFETY: written by the call.
            let out = unsafe { out.assume_init() };
            let mut solver = Solver::new(&case.problem, Settings::with_rel_tol(rel_tol)).unwrap();
            let r = worst_case(&mut solver, &bx, &BoxOptions::default()).unwrap();
            let what = format!("{} at {rel_tol:e}", case.name);
            assert_eq!(out.status, r.status as u8 as u32, "{what}");
            assert_eq!(out.value.to_bits(), r.value.to_bits(), "{what}");
            assert_eq!(out.lower_bound.to_bits(), r.lower_bound.to_bits(), "{what}");
            assert_eq!(bits(&out.vertex), bits(&r.vertex), "{what}");
            assert_eq!(out.vertex_index, r.vertex_index.map_or(-1, |i| i as i32));
            assert_eq!(out.fops, r.stats.fops as u64);
            assert_eq!(out.newton_steps, r.stats.newton_steps);
            assert_eq!(out.short_circuited, r.stats.short_circuited as u64);
        }
        // SAFETY: freed once.
        unsafe { fop_problem_free(p) };
    }
}
