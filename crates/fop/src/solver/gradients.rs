//! The solver's side of `crate::gradient`: the value gradients of its last answer, read
//! from its own contact data.

use nalgebra::Vector6;

use crate::gradient::{ContactPair, GradientError, GradientInfo, Gradients, envelope};
use crate::model::ContactModel;
use crate::solution::Status;
use crate::solver::Solver;

impl Solver {
    /// ∂F*/∂θ of the last answer, which must be `Optimal`: with respect to every contact's
    /// position, normal, μ, torsion γ and normal-force bounds, and the wrench (the dual
    /// vector), by the envelope theorem at the certified primal–dual pair
    /// ([`crate::gradient`]). Writes into `out` (sized to the contacts; no allocation when it
    /// already is) and says whether F* is differentiable there.
    ///
    /// ```
    /// use fop::gradient::Gradients;
    /// use fop::{Contact, Problem, Settings, Solver};
    /// let c = |p: [f64; 3], n: [f64; 3]| Contact::point(p, n, 0.5);
    /// let problem = Problem {
    ///     contacts: vec![
    ///         c([0.04, 0.01, 0.0], [-1.0, 0.0, 0.0]),
    ///         c([-0.04, 0.01, 0.0], [1.0, 0.0, 0.0]),
    ///         c([0.0, -0.04, 0.0], [0.0, 1.0, 0.0]),
    ///     ],
    ///     wrench: [0.0, 0.0, -4.905, 0.0, 0.0, 0.0],
    ///     ..Problem::default()
    /// };
    /// let mut solver = Solver::new(&problem, Settings::with_rel_tol(1e-8))?;
    /// solver.solve();
    /// let mut g = Gradients::new(3);
    /// let info = solver.value_gradients(&mut g)?;
    /// assert_eq!(g.wrench, solver.solution().dual); // ∂F*/∂w is the dual vector
    /// println!("∂F*/∂p_0 = {:?}, differentiable: {}", g.contacts[0].position, info.differentiable);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn value_gradients(&self, out: &mut Gradients) -> Result<GradientInfo, GradientError> {
        let sol = &self.solution;
        if sol.status != Status::Optimal {
            return Err(GradientError::Status(sol.status));
        }
        let m = self.slots.len();
        out.resize(m);
        let v = Vector6::from(sol.dual);
        let info = envelope(
            self.objective,
            &v,
            m,
            sol.relative_gap(),
            |i| {
                let (soft, k) = self.slots[i];
                if soft {
                    let g = &self.soft;
                    let c = g.cones[k];
                    pair_of(
                        g.pos[k],
                        g.rot[k],
                        g.normal_len[k],
                        c.mu(),
                        Some(c.mu / c.sigma.sqrt()),
                        g.bounds_user[k],
                        sol,
                        i,
                    )
                } else {
                    let g = &self.point;
                    pair_of(
                        g.pos[k],
                        g.rot[k],
                        g.normal_len[k],
                        g.cones[k].mu,
                        None,
                        g.bounds_user[k],
                        sol,
                        i,
                    )
                }
            },
            |i, g| out.contacts[i] = *g,
        );
        out.wrench = sol.dual;
        Ok(info)
    }
}

#[allow(clippy::too_many_arguments)]
fn pair_of<'a>(
    pos: nalgebra::Vector3<f64>,
    rot: nalgebra::Matrix3<f64>,
    normal_len: f64,
    mu: f64,
    torsion: Option<f64>,
    (max, min): (f64, f64),
    sol: &'a crate::Solution,
    i: usize,
) -> ContactPair<'a> {
    ContactPair {
        pos,
        rot,
        normal_len,
        mu,
        torsion,
        max,
        min,
        force: sol.force(i),
        alpha: sol.alpha[i],
        beta: sol.beta[i],
    }
}
