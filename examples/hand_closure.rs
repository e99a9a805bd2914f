//! Force closure of a hand: put fop-models' three-finger hand with a palm on a box, ask
//! whether the grasp resists every wrench (`fop::family::force_closure`) and how strongly
//! (the closure measure G: the largest optimal `max_force` over the unit wrenches), and
//! compare with the parallel-jaw gripper: with its soft pads (the preset) it is in closure,
//! with point pads it cannot resist a twist about the jaw axis.
//!
//! ```text
//! cargo run --release -p fop-examples --example hand_closure
//! ```

use fop::family::{ClosureOptions, Verdict, force_closure};
use fop::{Objective, Problem, Settings};
use fop_models::{Hand, Object, Pose};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let object = Object::box_([0.08, 0.08, 0.08], 0.5);
    let mut point_jaw = Hand::parallel_jaw().with_torsion(None);
    point_jaw.name = "parallel_jaw with point pads".into();
    for hand in [Hand::three_finger_palm(), Hand::parallel_jaw(), point_jaw] {
        let contacts = fop_models::grasp(&object, &hand, &Pose::identity());
        // The wrench does not matter: closure asks about every unit wrench.
        let problem = Problem {
            contacts,
            wrench: [0.0; 6],
            objective: Objective::MaxForce,
        };
        let r = force_closure(
            &problem,
            Settings::with_rel_tol(1e-4),
            &ClosureOptions::default(),
        )?;
        println!("{} ({} contacts):", hand.name, problem.contacts.len());
        match r.verdict {
            Verdict::Closure => println!(
                "  force closure; G in [{:.4}, {:.4}] N per unit wrench, {} Newton steps",
                r.measure_lower, r.measure, r.stats.newton_steps
            ),
            v => {
                println!("  no force closure ({v:?})");
                if let Some(f) = &r.failure {
                    println!(
                        "  unit wrench {:?} cannot be resisted; certificate v = {:?}",
                        f.wrench, f.certificate
                    );
                }
            }
        }
    }
    Ok(())
}
