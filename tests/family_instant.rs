//! The instant-force map of eq. (11): for random wrenches its forces satisfy equilibrium and
//! every friction cone, with no solve; and they never beat the optimum.

use fop::family::{ClosureOptions, InstantForces, Origin, UnitWrenches, force_closure};
use fop::{Contact, Problem, Settings, Solver, Status};
use fop_workspace::corpus;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Σ_i A_i f_i + w (global frame, torque about the origin), from local forces.
fn residual(contacts: &[Contact], f: &[f64], w: &[f64; 6]) -> [f64; 6] {
    let mut r = *w;
    let mut off = 0;
    for c in contacts {
        let (x, y, n) = frame(c);
        let fl = &f[off..off + c.dim()];
        let g: Vec<f64> = (0..3)
            .map(|k| fl[0] * x[k] + fl[1] * y[k] + fl[2] * n[k])
            .collect();
        let p = c.position;
        let t = [
            p[1] * g[2] - p[2] * g[1],
            p[2] * g[0] - p[0] * g[2],
            p[0] * g[1] - p[1] * g[0],
        ];
        for k in 0..3 {
            r[k] += g[k];
            r[3 + k] += t[k] + if c.dim() == 4 { fl[3] * n[k] } else { 0.0 };
        }
        off += c.dim();
    }
    r
}

/// The contact frame of the problem format: x = tangent projected, y = n × x, z = n.
fn frame(c: &Contact) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let nn = c.normal.iter().map(|x| x * x).sum::<f64>().sqrt();
    let n = c.normal.map(|x| x / nn);
    let t = c.tangent.expect("corpus contacts carry tangents");
    let d = t[0] * n[0] + t[1] * n[1] + t[2] * n[2];
    let p = [t[0] - d * n[0], t[1] - d * n[1], t[2] - d * n[2]];
    let pn = p.iter().map(|x| x * x).sum::<f64>().sqrt();
    let x = p.map(|v| v / pn);
    let y = [
        n[1] * x[2] - n[2] * x[1],
        n[2] * x[0] - n[0] * x[2],
        n[0] * x[1] - n[1] * x[0],
    ];
    (x, y, n)
}

#[test]
fn instant_forces_hold_random_wrenches() {
    let cases = corpus::load("closure.jsonl");
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut maps = 0;
    for c in &cases {
        if c.reference["force_closure"].as_bool() != Some(true) {
            continue;
        }
        for set in [UnitWrenches::Axes, UnitWrenches::Simplex] {
            for origin in [Origin::Centroid, Origin::Global] {
                let Ok(map) = InstantForces::new(
                    &c.problem.contacts,
                    Settings::with_rel_tol(1e-3),
                    set,
                    origin,
                ) else {
                    continue; // a unit FOP the solver could not decide: covered by family_closure
                };
                maps += 1;
                let mut f = vec![0.0; map.len()];
                for _ in 0..20 {
                    let scale = c.problem.wrench.iter().map(|x| x.abs()).fold(1.0, f64::max);
                    let w: [f64; 6] = std::array::from_fn(|k| {
                        let s = if k < 3 { scale } else { 0.1 * scale };
                        rng.random_range(-s..s)
                    });
                    map.forces(&w, &mut f);
                    let r = residual(&c.problem.contacts, &f, &w);
                    let wn = w.iter().map(|x| x * x).sum::<f64>().sqrt();
                    let rn = r.iter().map(|x| x * x).sum::<f64>().sqrt();
                    assert!(rn <= 1e-7 * (wn + 1.0), "{} {set:?}: residual {rn}", c.name);
                    let mut off = 0;
                    for k in &c.problem.contacts {
                        let (fx, fy, fz) = (f[off], f[off + 1], f[off + 2]);
                        assert!(
                            (fx * fx + fy * fy).sqrt() <= k.mu * fz * (1.0 + 1e-9) + 1e-12,
                            "{}: cone violated",
                            c.name
                        );
                        off += k.dim();
                    }
                    // Never below the optimum (the optimum is a lower bound for any forces).
                    let mut s = Solver::new(
                        &Problem {
                            contacts: c.problem.contacts.clone(),
                            wrench: w,
                            objective: fop::Objective::MaxForce,
                        },
                        Settings::with_rel_tol(1e-3),
                    )
                    .unwrap();
                    let sol = s.solve();
                    if sol.status == Status::Optimal {
                        let mut scratch = vec![0.0; map.len()];
                        let m = map.max_force(&w, &mut scratch);
                        assert!(m >= sol.lower_bound * (1.0 - 1e-9), "{}", c.name);
                        if set == UnitWrenches::Axes {
                            // The ‖w‖₁ bound in the map's frame.
                            let o = map.origin();
                            let wl = fop::family::wrench_from_global(&w, &o);
                            let l1: f64 = wl.iter().map(|x| x.abs()).sum();
                            assert!(m <= map.measure() * l1 * (1.0 + 1e-9), "{}", c.name);
                        }
                    }
                }
            }
        }
    }
    assert!(maps > 20, "only {maps} maps built");
}

#[test]
fn no_map_without_closure() {
    let cases = corpus::load("closure.jsonl");
    for c in &cases {
        if c.reference["force_closure"].as_bool() != Some(false) {
            continue;
        }
        let r = force_closure(&c.problem, Settings::default(), &ClosureOptions::default()).unwrap();
        assert!(!r.is_closure());
        assert!(
            InstantForces::new(
                &c.problem.contacts,
                Settings::default(),
                UnitWrenches::Axes,
                Origin::Centroid
            )
            .is_err()
        );
    }
}
