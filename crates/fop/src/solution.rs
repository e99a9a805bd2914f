//! What a solve returns: status, forces, the certified bound, the dual vector, certificates.
//!
//! Everything here is allocated when the solver is built and overwritten by each solve.

/// How a solve ended. Only `Optimal` and the two target statuses carry usable forces.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Status {
    /// No solve has run yet.
    Unsolved = 0,
    /// `value − lower_bound` is within the requested tolerance; forces are feasible.
    Optimal = 1,
    /// No contact forces can hold the object; `certificate` proves it (eq. 18).
    Infeasible = 2,
    /// The problem lies within the feasibility tolerance of the boundary: any holding force is
    /// at least `lower_bound`, more than 10⁹ times the wrench (10⁶ times if the solve stopped
    /// without forces in exact equilibrium; both in the solver's normalised units, squared for
    /// `sum_squares`). Infeasible for all
    /// practical purposes; no strict certificate.
    PracticallyInfeasible = 3,
    /// Early exit: feasible forces with `value` below the upper target were found (§VI-A).
    UpperTargetMet = 4,
    /// Early exit: the optimum is proven above the lower target (`lower_bound > L`).
    LowerTargetExceeded = 5,
    /// The Newton step limit was reached before the gap closed; the best iterate is reported.
    IterationLimit = 6,
    /// A factorisation or line search failed; the best iterate (if any) is reported.
    NumericalTrouble = 7,
}

impl Status {
    /// The status name used in result files.
    pub fn name(self) -> &'static str {
        match self {
            Status::Unsolved => "unsolved",
            Status::Optimal => "optimal",
            Status::Infeasible => "infeasible",
            Status::PracticallyInfeasible => "practically_infeasible",
            Status::UpperTargetMet => "upper_target_met",
            Status::LowerTargetExceeded => "lower_target_exceeded",
            Status::IterationLimit => "iteration_limit",
            Status::NumericalTrouble => "numerical_trouble",
        }
    }

    /// Infeasible, strictly or practically.
    pub fn is_infeasible(self) -> bool {
        matches!(self, Status::Infeasible | Status::PracticallyInfeasible)
    }

    /// The reported forces hold the object (equilibrium and every cone and bound).
    pub fn has_feasible_forces(self) -> bool {
        matches!(
            self,
            Status::Optimal | Status::UpperTargetMet | Status::LowerTargetExceeded
        )
    }

    /// Inverse of `as u8`, for decoding wire formats.
    pub fn from_u8(code: u8) -> Option<Self> {
        Some(match code {
            0 => Status::Unsolved,
            1 => Status::Optimal,
            2 => Status::Infeasible,
            3 => Status::PracticallyInfeasible,
            4 => Status::UpperTargetMet,
            5 => Status::LowerTargetExceeded,
            6 => Status::IterationLimit,
            7 => Status::NumericalTrouble,
            _ => return None,
        })
    }
}

/// Proof that no contact forces hold the object: v with A_iᵀv + (α_i − β_i)e_z ∈ K_i* for every
/// contact and vᵀw − Σα_i·max_i + Σβ_i·min_i > 0 (α, β ≥ 0 multiply the normal-force bounds and
/// are zero where a contact has none). Without bounds this is eq. (18): A_iᵀv ∈ K_i*, vᵀw > 0 —
/// a rigid displacement that every friction cone opposes but the wrench drives.
#[derive(Clone, Debug, PartialEq)]
pub struct Certificate {
    /// v in the user's frame (force part, then torque part), scaled to ‖v‖ = 1.
    pub v: [f64; 6],
    /// α_i ≥ 0 per contact (upper normal bounds), in units of v.
    pub upper_multipliers: Vec<f64>,
    /// β_i ≥ 0 per contact (lower normal bounds), in units of v.
    pub lower_multipliers: Vec<f64>,
}

/// Newton step counts of one solve.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Steps {
    /// Phase I (feasibility) steps.
    pub phase1: u32,
    /// Phase II (optimality) steps.
    pub phase2: u32,
    /// Steps of a warm start that was abandoned for a cold start.
    pub discarded_warm: u32,
    /// Primal–dual iterations (each one factorisation, like a Newton step).
    pub primal_dual: u32,
}

impl Steps {
    /// All Newton steps and primal–dual iterations this solve took.
    pub fn total(&self) -> u32 {
        self.phase1 + self.phase2 + self.discarded_warm + self.primal_dual
    }
}

/// The result of a solve.
#[derive(Clone, Debug)]
pub struct Solution {
    /// How the solve ended.
    pub status: Status,
    /// Objective at the returned forces (user units); +∞ when infeasible.
    pub value: f64,
    /// Certified lower bound on the optimum (F_dual); +∞ when strictly infeasible.
    pub lower_bound: f64,
    /// The dual vector v in the user's frame. For optimal solves it is the sensitivity
    /// ∂F*/∂w of the optimum to the wrench and proves `lower_bound`; when infeasible it is the
    /// certificate's v.
    pub dual: [f64; 6],
    /// Newton steps per phase.
    pub steps: Steps,
    /// Whether this solve started from the previous solution (and kept that start).
    pub warm_started: bool,
    pub(crate) forces: Vec<f64>,
    pub(crate) offsets: Vec<usize>,
    pub(crate) global: Vec<[f64; 6]>,
    pub(crate) cert: Certificate,
    /// Multipliers α_i (f_z ≤ max_i) and β_i (f_z ≥ min_i) of an optimal answer, normalised
    /// like `dual`: ∂F*/∂max_i = −α_i and ∂F*/∂min_i = β_i (zero where a contact has no
    /// such bound).
    pub(crate) alpha: Vec<f64>,
    pub(crate) beta: Vec<f64>,
}

impl Solution {
    pub(crate) fn new(dims: &[usize]) -> Self {
        let mut sol = Self {
            status: Status::Unsolved,
            value: f64::INFINITY,
            lower_bound: 0.0,
            dual: [0.0; 6],
            cert: Certificate {
                v: [0.0; 6],
                upper_multipliers: Vec::new(),
                lower_multipliers: Vec::new(),
            },
            steps: Steps::default(),
            warm_started: false,
            forces: Vec::new(),
            offsets: Vec::new(),
            global: Vec::new(),
            alpha: Vec::new(),
            beta: Vec::new(),
        };
        sol.reset(dims.iter().copied());
        sol
    }

    /// Sizes the buffers for contacts of dimensions `dims` (reusing their capacity) and
    /// forgets the last answer.
    pub(crate) fn reset(&mut self, dims: impl Iterator<Item = usize>) {
        self.offsets.clear();
        let mut o = 0;
        for d in dims {
            self.offsets.push(o);
            o += d;
        }
        let m = self.offsets.len();
        self.offsets.push(o);
        self.forces.clear();
        self.forces.resize(o, 0.0);
        self.global.clear();
        self.global.resize(m, [0.0; 6]);
        self.cert.upper_multipliers.clear();
        self.cert.upper_multipliers.resize(m, 0.0);
        self.cert.lower_multipliers.clear();
        self.cert.lower_multipliers.resize(m, 0.0);
        self.alpha.clear();
        self.alpha.resize(m, 0.0);
        self.beta.clear();
        self.beta.resize(m, 0.0);
        self.status = Status::Unsolved;
        self.value = f64::INFINITY;
        self.lower_bound = 0.0;
        self.dual = [0.0; 6];
        self.steps = Steps::default();
        self.warm_started = false;
    }

    /// Number of contacts.
    pub fn num_contacts(&self) -> usize {
        self.global.len()
    }

    /// Contact force i in its local frame: (f_x, f_y, f_z) or (f_x, f_y, f_z, τ).
    pub fn force(&self, i: usize) -> &[f64] {
        &self.forces[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Contact force i in the global frame: the force (3), then the pure moment τ·n̂ a soft
    /// contact applies about its normal (3; zero for point contacts).
    pub fn force_global(&self, i: usize) -> &[f64; 6] {
        &self.global[i]
    }

    /// The normal-force bound multipliers of an optimal answer, (α, β) per contact, normalised
    /// like [`Solution::dual`]: α_i ≥ 0 multiplies f_z ≤ max_i and β_i ≥ 0 multiplies
    /// f_z ≥ min_i, so ∂F*/∂max_i = −α_i and ∂F*/∂min_i = β_i (zero without that bound). With
    /// `dual` they make the dual point whose bound the solve certified; `crate::gradient`
    /// reads them. Meaningful only for `Optimal` answers (zeros otherwise).
    pub fn bound_multipliers(&self) -> (&[f64], &[f64]) {
        (&self.alpha, &self.beta)
    }

    /// Iterator over the local contact forces.
    pub fn forces(&self) -> impl Iterator<Item = &[f64]> + '_ {
        (0..self.num_contacts()).map(move |i| self.force(i))
    }

    /// Relative gap (value − lower_bound)/lower_bound, or +∞ if the bound is not positive.
    pub fn relative_gap(&self) -> f64 {
        if self.lower_bound > 0.0 {
            (self.value - self.lower_bound) / self.lower_bound
        } else {
            f64::INFINITY
        }
    }

    /// The infeasibility proof, present exactly when `status == Infeasible`.
    pub fn certificate(&self) -> Option<&Certificate> {
        if self.status == Status::Infeasible {
            Some(&self.cert)
        } else {
            None
        }
    }
}
