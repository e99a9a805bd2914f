//! Bad input is rejected at setup with the contact and field named; rank-deficient geometry
//! (parallel grippers, collinear and duplicate contacts) and absurd scales end in a correct
//! optimum or a verified certificate, never a panic, NaN or hang.

use fop::{Contact, Field, Objective, Problem, Settings, Solver, Status};
use fop_workspace::check::{check_certificate, check_forces};
use fop_workspace::clarabel_ref::{ClarabelAnswer, ClarabelFop, settings};

fn three_finger() -> Problem {
    Problem {
        contacts: vec![
            Contact::point([0.04, 0.01, 0.0], [-1.0, 0.0, 0.0], 0.5),
            Contact::point([-0.04, 0.01, 0.0], [1.0, 0.0, 0.0], 0.5),
            Contact::point([0.0, -0.04, 0.0], [0.0, 1.0, 0.0], 0.5),
        ],
        wrench: [0.0, 0.0, -4.9, 0.0, 0.0, 0.0],
        objective: Objective::MaxForce,
    }
}

fn expect_error(p: &Problem, contact: Option<usize>, field: Field) {
    match Solver::new(p, Settings::default()) {
        Ok(_) => panic!("accepted invalid problem {p:?}"),
        Err(e) => {
            assert_eq!(
                (e.contact, e.field),
                (contact, field),
                "wrong location in '{e}'"
            );
            let text = e.to_string();
            assert!(
                text.contains(field.name()),
                "message '{text}' does not name the field"
            );
        }
    }
}

#[test]
fn invalid_input_is_rejected_with_contact_and_field() {
    let base = three_finger();
    type Edit = Box<dyn Fn(&mut Problem)>;
    let edits: Vec<(Option<usize>, Field, Edit)> = vec![
        (
            Some(1),
            Field::Position,
            Box::new(|p| p.contacts[1].position[0] = f64::NAN),
        ),
        (
            Some(0),
            Field::Position,
            Box::new(|p| p.contacts[0].position[2] = f64::INFINITY),
        ),
        (
            Some(2),
            Field::Normal,
            Box::new(|p| p.contacts[2].normal = [0.0; 3]),
        ),
        (
            Some(2),
            Field::Normal,
            Box::new(|p| p.contacts[2].normal[1] = f64::NAN),
        ),
        (Some(0), Field::Mu, Box::new(|p| p.contacts[0].mu = 0.0)),
        (Some(1), Field::Mu, Box::new(|p| p.contacts[1].mu = -0.3)),
        (
            Some(1),
            Field::Mu,
            Box::new(|p| p.contacts[1].mu = f64::NAN),
        ),
        (
            Some(0),
            Field::Torsion,
            Box::new(|p| p.contacts[0].torsion = Some(0.0)),
        ),
        (
            Some(2),
            Field::Tangent,
            Box::new(|p| p.contacts[2].tangent = Some([f64::NAN, 0.0, 0.0])),
        ),
        (
            Some(1),
            Field::MaxNormal,
            Box::new(|p| p.contacts[1].max_normal = Some(-1.0)),
        ),
        (
            Some(1),
            Field::MinNormal,
            Box::new(|p| {
                p.contacts[1].max_normal = Some(1.0);
                p.contacts[1].min_normal = Some(2.0);
            }),
        ),
        (None, Field::Wrench, Box::new(|p| p.wrench[4] = f64::NAN)),
        (None, Field::Wrench, Box::new(|p| p.wrench[0] = 1e300)),
        (
            Some(0),
            Field::Position,
            Box::new(|p| p.contacts[0].position[1] = -1e200),
        ),
        (None, Field::Contacts, Box::new(|p| p.contacts.clear())),
    ];
    // A reused solver: loading a bad problem gives the same error and leaves no problem (also
    // when the contacts before the bad one were good), and the next load solves as a fresh
    // solver does, bit for bit.
    let fresh = Solver::new(&base, Settings::default())
        .unwrap()
        .solve()
        .clone();
    let mut reused = Solver::new(&base, Settings::default()).unwrap();
    for (contact, field, edit) in edits {
        let mut p = base.clone();
        edit(&mut p);
        expect_error(&p, contact, field);
        let e = reused.load(&p).unwrap_err();
        assert_eq!(
            Some(&e),
            Solver::new(&p, Settings::default()).err().as_ref()
        );
        assert_eq!(reused.num_contacts(), 0, "{e}");
        reused.load(&base).unwrap();
        let again = reused.solve();
        assert_eq!(again.status, fresh.status, "after {e}");
        let bits = |s: &fop::Solution| {
            [s.value, s.lower_bound]
                .into_iter()
                .chain(s.dual)
                .map(f64::to_bits)
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(again), bits(&fresh), "after {e}");
    }
    // Updates are validated the same way and leave the solver usable.
    let mut s = Solver::new(&base, Settings::default()).unwrap();
    assert_eq!(
        s.set_wrench([f64::NAN; 6]).unwrap_err().field,
        Field::Wrench
    );
    assert_eq!(s.set_mu(1, 0.0).unwrap_err().field, Field::Mu);
    assert_eq!(s.set_mu(7, 0.5).unwrap_err().field, Field::Contacts);
    let mut bad = base.contacts[0].clone();
    bad.normal = [0.0; 3];
    let e = s.set_contact(0, &bad).unwrap_err();
    assert_eq!((e.contact, e.field), (Some(0), Field::Normal));
    assert_eq!(s.solve().status, Status::Optimal);
}

/// Solves with fop (rel 1e-7) and clarabel and checks the answers agree and verify.
fn agree(p: &Problem) -> Status {
    let mut s = Solver::new(p, Settings::with_rel_tol(1e-7)).expect("valid geometry");
    let sol = s.solve().clone();
    assert!(
        !sol.value.is_nan() && !sol.lower_bound.is_nan(),
        "NaN answer: {sol:?}"
    );
    let reference = ClarabelFop::new(p, settings(1e-9)).solve();
    match (sol.status, reference) {
        (Status::Optimal, ClarabelAnswer::Optimal(v)) => {
            let tol = 1e-6 * v.abs().max(1e-9);
            assert!(
                sol.lower_bound <= v + tol && v - tol <= sol.value,
                "fop [{}, {}] vs clarabel {v}",
                sol.lower_bound,
                sol.value
            );
            check_forces(p, &sol, 1e-6).unwrap();
        }
        (Status::Infeasible, ClarabelAnswer::Infeasible) => {
            check_certificate(p, sol.certificate().unwrap(), 1e-9).unwrap();
        }
        (ours, theirs) => panic!("fop {ours:?}, clarabel {theirs:?} on {p:?}"),
    }
    sol.status
}

fn parallel_gripper(soft: bool) -> Problem {
    let (a, b) = ([0.03, 0.0, 0.0], [-0.03, 0.0, 0.0]);
    let c = |p, n| {
        if soft {
            Contact::soft(p, n, 0.6, 0.005)
        } else {
            Contact::point(p, n, 0.6)
        }
    };
    Problem {
        contacts: vec![c(a, [-1.0, 0.0, 0.0]), c(b, [1.0, 0.0, 0.0])],
        wrench: [0.0, 0.0, -9.81 * 0.3, 0.0, 0.0, 0.0],
        objective: Objective::MaxForce,
    }
}

#[test]
fn parallel_gripper_point_contacts_rank_five() {
    let mut p = parallel_gripper(false);
    let s = Solver::new(&p, Settings::default()).unwrap();
    assert_eq!(
        s.rank(),
        5,
        "two point contacts cannot resist torque about their axis"
    );
    // Gravity through the jaw axis: in range.
    assert_eq!(agree(&p), Status::Optimal);
    // Centre of mass off the axis: gravity now twists about x, which the jaws cannot resist.
    p.wrench[3] = 0.3 * 9.81 * 0.01;
    assert_eq!(agree(&p), Status::Infeasible);
    for obj in Objective::ALL {
        p.objective = obj;
        p.wrench[3] = 0.0;
        assert_eq!(agree(&p), Status::Optimal, "{obj}");
    }
}

#[test]
fn parallel_gripper_soft_contacts_rank_six() {
    let mut p = parallel_gripper(true);
    let s = Solver::new(&p, Settings::default()).unwrap();
    assert_eq!(
        s.rank(),
        6,
        "torsional friction makes the parallel gripper full rank"
    );
    p.wrench[3] = 0.3 * 9.81 * 0.01;
    for obj in Objective::ALL {
        p.objective = obj;
        assert_eq!(agree(&p), Status::Optimal, "{obj}");
    }
    // Beyond what the torsional friction can hold.
    p.objective = Objective::MaxForce;
    p.wrench = [0.0, 0.0, -0.1, 5.0, 0.0, 0.0];
    let mut sp = p.clone();
    sp.contacts
        .iter_mut()
        .for_each(|c| c.max_normal = Some(10.0));
    assert_eq!(agree(&sp), Status::Infeasible);
}

#[test]
fn collinear_contacts() {
    let p = Problem {
        contacts: vec![
            Contact::point([0.05, 0.0, 0.0], [-1.0, 0.0, 0.2], 0.4),
            Contact::point([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.4),
            Contact::point([-0.05, 0.0, 0.0], [1.0, 0.0, 0.2], 0.4),
        ],
        wrench: [0.0, 0.0, -2.0, 0.0, 0.0, 0.0],
        objective: Objective::MaxForce,
    };
    assert_eq!(Solver::new(&p, Settings::default()).unwrap().rank(), 5);
    assert_eq!(agree(&p), Status::Optimal);
    let mut q = p.clone();
    q.wrench = [0.0, 0.0, -2.0, 0.05, 0.0, 0.0];
    assert_eq!(agree(&q), Status::Infeasible);
}

#[test]
fn duplicate_contacts_share_the_load() {
    let mut p = three_finger();
    p.contacts.push(p.contacts[2].clone());
    p.contacts.push(p.contacts[0].clone());
    for obj in Objective::ALL {
        p.objective = obj;
        assert_eq!(agree(&p), Status::Optimal, "{obj}");
    }
    // All contacts at one point: rank 3, any torque is infeasible.
    let one = Contact::point([0.0, 0.0, -0.02], [0.0, 0.0, 1.0], 0.5);
    let mut q = Problem {
        contacts: vec![one.clone(), one.clone(), one],
        wrench: [0.0, 0.0, -1.0, 0.0, 0.0, 0.0],
        objective: Objective::MaxForce,
    };
    assert_eq!(Solver::new(&q, Settings::default()).unwrap().rank(), 3);
    assert_eq!(agree(&q), Status::Optimal);
    q.wrench[3] = 0.01;
    assert_eq!(agree(&q), Status::Infeasible);
}

#[test]
fn absurd_scales_give_scaled_answers() {
    let p = three_finger();
    let mut base = Solver::new(&p, Settings::with_rel_tol(1e-7)).unwrap();
    let v0 = base.solve().value;
    for (force, length) in [
        (1e-9, 1.0),
        (1e9, 1.0),
        (1.0, 1e-6),
        (1.0, 1e4),
        (1e6, 1e-5),
    ] {
        let mut q = p.clone();
        for c in &mut q.contacts {
            c.position = c.position.map(|x| x * length);
        }
        for k in 0..3 {
            q.wrench[k] *= force;
            q.wrench[3 + k] *= force * length;
        }
        // The absolute tolerance is in newtons: scale it with the forces.
        let settings = Settings {
            abs_tol: 1e-12 * force,
            ..Settings::with_rel_tol(1e-7)
        };
        let mut s = Solver::new(&q, settings).unwrap();
        let sol = s.solve();
        assert_eq!(
            sol.status,
            Status::Optimal,
            "force ×{force}, length ×{length}"
        );
        let rel = (sol.value / force - v0).abs() / v0;
        assert!(
            rel < 1e-6,
            "force ×{force}, length ×{length}: {} vs {}",
            sol.value / force,
            v0
        );
        check_forces(&q, sol, 1e-6).unwrap();
    }
}

#[test]
fn zero_wrench_needs_no_force() {
    let mut p = three_finger();
    p.wrench = [0.0; 6];
    let mut s = Solver::new(&p, Settings::default()).unwrap();
    let sol = s.solve();
    assert_eq!(sol.status, Status::Optimal);
    assert!(sol.value <= 1e-9, "value {}", sol.value);
}
