//! Force closure over the reference corpus `closure.jsonl`: verdict, measure G (global
//! frame, as the corpus defines it), eq. (19) certificates, and the simplex variant.

use fop::family::{
    ClosureOptions, Origin, UnitWrenches, Verdict, dual::dual_distances, force_closure,
};
use fop::{Settings, Status};
use fop_workspace::corpus;

const REL: f64 = 1e-3;

fn reference(c: &corpus::Case) -> (bool, Option<f64>) {
    let fc = c.reference["force_closure"]
        .as_bool()
        .expect("closure reference");
    (fc, c.reference["closure_measure"].as_f64())
}

#[test]
fn verdict_and_measure_match_the_corpus() {
    let cases = corpus::load("closure.jsonl");
    assert!(!cases.is_empty());
    for (line, c) in cases.iter().enumerate() {
        let (fc, g) = reference(c);
        for short_circuit in [false, true] {
            let opts = ClosureOptions {
                short_circuit,
                ..ClosureOptions::default()
            };
            let r = force_closure(&c.problem, Settings::with_rel_tol(REL), &opts).unwrap();
            let tag = format!("line {} {} sc={short_circuit}", line + 1, c.name);
            assert_eq!(r.is_closure(), fc, "{tag}: verdict {:?}", r.verdict);
            if let Some(g) = g {
                // Certified interval contains the reference, and is within the tolerance.
                let slack = 1e-9 * g;
                assert!(
                    r.measure_lower <= g + slack && g <= r.measure + slack,
                    "{tag}: G {g} not in [{}, {}]",
                    r.measure_lower,
                    r.measure
                );
                // A member retried after a solver failure gets 10× the tolerance.
                let tol = if r.stats.retried > 0 { 10.0 * REL } else { REL };
                assert!(
                    r.measure <= g * (1.0 + 2.0 * tol),
                    "{tag}: {} vs {g}",
                    r.measure
                );
            } else {
                assert_eq!(r.measure, f64::INFINITY, "{tag}");
            }
        }
    }
}

#[test]
fn failures_carry_an_eq19_certificate() {
    let cases = corpus::load("closure.jsonl");
    let mut checked = 0;
    for c in &cases {
        let r = force_closure(
            &c.problem,
            Settings::with_rel_tol(REL),
            &ClosureOptions::default(),
        )
        .unwrap();
        if r.verdict != Verdict::NoClosure {
            continue;
        }
        let f = r.failure.as_ref().expect("failure reported");
        let m = &r.units[f.unit];
        assert_eq!(m.wrench, f.wrench);
        let Some(v) = f.certificate else {
            assert_eq!(m.status, Status::PracticallyInfeasible, "{}", c.name);
            continue;
        };
        // A_iᵀ v ∈ K_i* for every contact (to roundoff) and vᵀw > 0 for the failing wrench.
        let (sum, _) = dual_distances(&c.problem.contacts, &v);
        assert!(sum <= 1e-9, "{}: Σ dist = {sum}", c.name);
        let drive: f64 = v.iter().zip(&f.wrench).map(|(a, b)| a * b).sum();
        assert!(drive > 1e-9, "{}: vᵀw = {drive}", c.name);
        checked += 1;
    }
    assert!(checked > 0, "no certificate checked");
}

#[test]
fn simplex_and_centred_variants_agree_on_the_verdict() {
    let cases = corpus::load("closure.jsonl");
    for c in &cases {
        let (fc, _) = reference(c);
        for (set, origin) in [
            (UnitWrenches::Simplex, Origin::Global),
            (UnitWrenches::Axes, Origin::Centroid),
            (UnitWrenches::Simplex, Origin::Centroid),
        ] {
            let opts = ClosureOptions {
                wrenches: set,
                origin,
                ..ClosureOptions::default()
            };
            let r = force_closure(&c.problem, Settings::with_rel_tol(REL), &opts).unwrap();
            assert_eq!(r.is_closure(), fc, "{} {set:?} {origin:?}", c.name);
            if fc {
                assert_eq!(r.stats.fops, set.len());
            }
        }
    }
}

#[test]
fn threads_and_warm_start_do_not_change_the_answer() {
    let cases = corpus::load("closure.jsonl");
    for c in cases.iter().take(12) {
        let base = force_closure(
            &c.problem,
            Settings::with_rel_tol(REL),
            &ClosureOptions::default(),
        )
        .unwrap();
        for (warm_start, threads) in [(true, 1), (false, 2), (true, 2)] {
            let opts = ClosureOptions {
                warm_start,
                threads,
                short_circuit: true,
                ..ClosureOptions::default()
            };
            let r = force_closure(&c.problem, Settings::with_rel_tol(REL), &opts).unwrap();
            assert_eq!(r.verdict, base.verdict, "{}", c.name);
            if base.is_closure() {
                // Both intervals contain G: they overlap.
                assert!(r.measure_lower <= base.measure * (1.0 + 1e-9), "{}", c.name);
                assert!(base.measure_lower <= r.measure * (1.0 + 1e-9), "{}", c.name);
            }
        }
    }
}
