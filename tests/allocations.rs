//! Allocation contract: after `Solver::new`, solves (cold, warm, infeasible) and updates
//! (wrench, contact, μ, targets) allocate nothing. Counted with a global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use fop::{Objective, Settings, Solver, Status};
use fop_workspace::corpus;

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The tests share the global counter, so they take turns.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn count<R>(f: impl FnOnce() -> R) -> (usize, R) {
    let before = ALLOCS.load(Ordering::SeqCst);
    let r = f();
    (ALLOCS.load(Ordering::SeqCst) - before, r)
}

#[test]
fn solves_and_updates_allocate_nothing() {
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut seen = [false; 3]; // cold optimal, warm optimal, infeasible
    let mut cases = corpus::load("grasp-point.jsonl");
    cases.extend(corpus::load("objectives-bounds.jsonl"));
    cases.extend(corpus::load("grasp-soft.jsonl"));
    for case in cases.iter().step_by(2) {
        // At 1e-3 `Method::Auto` warm-starts (barrier); at 1e-6 it solves cold (primal–dual).
        for (obj, tol) in [
            (case.problem.objective, 1e-6),
            (Objective::SumSquares, 1e-6),
            (case.problem.objective, 1e-3),
        ] {
            let mut p = case.problem.clone();
            p.objective = obj;
            let mut solver = Solver::new(&p, Settings::with_rel_tol(tol)).expect("setup");
            let (n, status) = count(|| solver.solve().status);
            assert_eq!(n, 0, "cold solve of {} allocated {n} times", case.name);
            if status == Status::Infeasible {
                seen[2] = true;
                continue;
            }
            if status != Status::Optimal {
                continue;
            }
            seen[0] = true;
            let mut w = p.wrench;
            w[2] *= 1.01;
            w[4] += 0.001;
            let c0 = p.contacts[0].clone();
            let (n, warm) = count(|| {
                solver.set_wrench(w).unwrap();
                solver.set_targets(None, None);
                let s = solver.solve();
                (s.status, s.warm_started)
            });
            assert_eq!(n, 0, "warm solve of {} allocated {n} times", case.name);
            if warm.0 == Status::Optimal && warm.1 {
                seen[1] = true;
            }
            let mut moved = c0.clone();
            moved.position[0] += 1e-3;
            let (n, _) = count(|| {
                solver.set_mu(0, c0.mu * 1.01).unwrap();
                solver.set_mu(0, c0.mu).unwrap();
                solver.set_contact(0, &moved).unwrap();
                solver.set_contact(0, &c0).unwrap();
                solver.solve().status
            });
            assert_eq!(
                n, 0,
                "solve after set_contact of {} allocated {n} times",
                case.name
            );
        }
    }
    assert!(
        seen.iter().all(|s| *s),
        "not every kind of solve was exercised: {seen:?}"
    );
}

#[test]
fn a_second_batch_allocates_nothing() {
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    use fop::batch::BatchSolver;
    let problems: Vec<fop::Problem> = (0..2000)
        .map(|i| fop_workspace::stress::problem(3, i))
        .collect();
    let batch = BatchSolver::new(Settings::with_rel_tol(1e-6), Some(2)).expect("settings");
    let mut values = vec![0.0; problems.len()];
    let run = |values: &mut [f64]| {
        batch.solve_with(
            values,
            |i, p| p.clone_from(&problems[i]),
            |_, r, v| *v = r.map_or(f64::NAN, |s| s.value),
        )
    };
    // Warm-up: every workspace meets the largest problems.
    run(&mut values);
    run(&mut values);
    let (n, _) = count(|| run(&mut values));
    assert_eq!(
        n,
        0,
        "a batch of {} problems allocated {n} times",
        problems.len()
    );
    assert!(values.iter().filter(|v| v.is_finite()).count() > problems.len() / 2);
}
