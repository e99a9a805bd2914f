//! Instant feasible forces (eq. 11): resist any wrench with no solve at all.
//!
//! Let f_j be the optimal forces for the unit wrench u_j of a positively spanning set (the 12
//! axes ±e_k, or the 7 simplex vertices). A wrench w = Σ_j λ_j u_j with λ_j ≥ 0 is resisted by
//! f(w) = Σ_j λ_j f_j: equilibrium is linear (A f(w) = −Σ λ_j u_j = −w) and each friction cone
//! is a convex cone, so the combination stays inside. With the axes λ = ((w_k)₊, (w_k)₋), the
//! paper's eq. (11), and max_i ‖f_i(w)‖ ≤ G‖w‖₁.
//!
//! Frame caveat: the decomposition is taken in the frame of the unit wrenches. Torque about a
//! far-away origin mixes force into torque, so the same physical wrench gets very different
//! coefficients, and the map's forces (though always feasible) get needlessly large. Build
//! the map with the origin at the contacts' centroid ([`Origin::Centroid`], the default here);
//! callers still pass wrenches with torque about the global origin, the map shifts them.
//!
//! Normal-force bounds (max_normal, min_normal) are not preserved by combinations, so the map
//! refuses contacts that have them.

use crate::family::closure::{ClosureOptions, Origin, Verdict, force_closure_with};
use crate::family::members::FamilyStats;
use crate::family::unit::{UnitWrenches, wrench_from_global};
use crate::{Contact, Field, Objective, Problem, Settings, SetupError, Solver};

/// A precomputed map w ↦ f(w) of feasible contact forces for every wrench.
#[derive(Clone, Debug, PartialEq)]
pub struct InstantForces {
    origin: [f64; 3],
    set: UnitWrenches,
    /// Forces of unit FOP j: `forces[j * n .. (j + 1) * n]`, n = total local dimension.
    forces: Vec<f64>,
    dims: Vec<usize>,
    n: usize,
    measure: f64,
    stats: FamilyStats,
}

/// Why an instant-force map could not be built.
#[derive(Clone, Debug, PartialEq)]
pub enum InstantError {
    /// Bad contacts or settings.
    Setup(SetupError),
    /// The grasp is not in force closure (or it could not be decided), so no map resists
    /// every wrench.
    NotClosure(Verdict),
}

impl std::fmt::Display for InstantError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            InstantError::Setup(e) => e.fmt(f),
            InstantError::NotClosure(v) => write!(f, "grasp is not in force closure ({v:?})"),
        }
    }
}

impl std::error::Error for InstantError {}

impl From<SetupError> for InstantError {
    fn from(e: SetupError) -> Self {
        InstantError::Setup(e)
    }
}

impl InstantForces {
    /// Solves the unit FOPs (max_force objective, no short-circuiting) for `contacts` with
    /// unit torques about `origin`, and stores their optimal forces.
    pub fn new(
        contacts: &[Contact],
        settings: Settings,
        set: UnitWrenches,
        origin: Origin,
    ) -> Result<Self, InstantError> {
        if let Some(i) = contacts
            .iter()
            .position(|c| c.max_normal.is_some() || c.min_normal.is_some())
        {
            let field = if contacts[i].max_normal.is_some() {
                Field::MaxNormal
            } else {
                Field::MinNormal
            };
            return Err(InstantError::Setup(SetupError {
                contact: Some(i),
                field,
                reason: "normal-force bounds are not preserved by the instant-force map",
            }));
        }
        let problem = Problem {
            contacts: contacts.to_vec(),
            wrench: [0.0; 6],
            objective: Objective::MaxForce,
        };
        let mut solver = Solver::new(&problem, settings)?;
        let opts = ClosureOptions {
            wrenches: set,
            origin,
            short_circuit: false,
            stop_at_failure: true,
            ..ClosureOptions::default()
        };
        let closure = force_closure_with(&mut solver, contacts, &opts, true)?;
        if closure.verdict != Verdict::Closure {
            return Err(InstantError::NotClosure(closure.verdict));
        }
        let dims: Vec<usize> = contacts.iter().map(Contact::dim).collect();
        let n = dims.iter().sum();
        let mut forces = Vec::with_capacity(n * set.len());
        for m in &closure.units {
            // Present: the closure verdict means every unit was solved with keep_forces.
            forces.extend_from_slice(m.forces.as_deref().unwrap_or(&[]));
        }
        Ok(Self {
            origin: closure.origin,
            set,
            forces,
            dims,
            n,
            measure: closure.measure,
            stats: closure.stats,
        })
    }

    /// The origin the unit torques were taken about.
    pub fn origin(&self) -> [f64; 3] {
        self.origin
    }

    /// G of the unit FOPs (with the axes: max_i ‖f_i(w)‖ ≤ G‖w‖₁ in the map's frame).
    pub fn measure(&self) -> f64 {
        self.measure
    }

    /// Work spent building the map.
    pub fn stats(&self) -> FamilyStats {
        self.stats
    }

    /// Local force dimension of each contact (3 or 4).
    pub fn dims(&self) -> &[usize] {
        &self.dims
    }

    /// Length of the force vector [`forces`](Self::forces) writes.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the map has no force components (never, for a built map).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Writes f(w), the local contact forces concatenated in contact order, into `out`
    /// (length [`len`](Self::len)); `w` has its torque about the global origin. No
    /// allocation, 12·n multiply-adds.
    pub fn forces(&self, w: &[f64; 6], out: &mut [f64]) {
        let local = wrench_from_global(w, &self.origin);
        let mut lambda = [0.0; 12];
        self.set.coefficients(&local, &mut lambda);
        out[..self.n].fill(0.0);
        for (j, l) in lambda.iter().enumerate().take(self.set.len()) {
            if *l == 0.0 {
                continue;
            }
            let fj = &self.forces[j * self.n..(j + 1) * self.n];
            for (o, f) in out.iter_mut().zip(fj) {
                *o += l * f;
            }
        }
    }

    /// max_i ‖f_i(w)‖ of the map's forces for `w` (allocation-free).
    pub fn max_force(&self, w: &[f64; 6], scratch: &mut [f64]) -> f64 {
        self.forces(w, scratch);
        let mut off = 0;
        let mut m: f64 = 0.0;
        for d in &self.dims {
            let s = scratch[off..off + d].iter().map(|x| x * x).sum::<f64>();
            m = m.max(s.sqrt());
            off += d;
        }
        m
    }
}
