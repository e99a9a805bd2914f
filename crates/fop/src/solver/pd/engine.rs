//! The engine's state and the problem it reads.

use nalgebra::{Vector3, Vector4, Vector6};

use crate::lanes::{Isa, Mask, W};
use crate::model::{ContactModel, PointContact, SOC_ORDER, SoftContact};
use crate::solver::newton::{ReducedFactor, ReducedSums};
use crate::solver::pd::form::Form;
use crate::solver::pd::vars::{Chunk, Globals, ROW_LOWER, ROW_OBJ, ROW_UPPER};
use crate::solver::pd::walks::Contacts;

/// Per-iteration diagnostics on stderr, compiled in only with the `trace` feature
/// (`cargo run --features fop/trace …`).
macro_rules! trace {
    ($($arg:tt)*) => {
        if cfg!(feature = "trace") {
            eprintln!($($arg)*);
        }
    };
}
pub(crate) use trace;

/// Runs `$body` once for the point contacts and once for the soft ones, with `$v` the
/// engine's chunks and `$c` the problem's data of that model (groups without contacts are
/// skipped).
macro_rules! each_group {
    ($engine:expr, $pb:expr, |$v:ident, $c:ident| $body:expr) => {{
        if !$engine.point.is_empty() {
            let $v = &mut $engine.point[..];
            let $c = &$pb.point;
            $body
        }
        if !$engine.soft.is_empty() {
            let $v = &mut $engine.soft[..];
            let $c = &$pb.soft;
            $body
        }
    }};
}
pub(crate) use each_group;

/// The problem as the engine reads it (internal units and rows).
pub(crate) struct Problem<'a> {
    pub point: Contacts<'a, PointContact, 3>,
    pub soft: Contacts<'a, SoftContact, 4>,
    /// Where the answer's forces go.
    pub point_f: &'a mut [Vector3<f64>],
    pub soft_f: &'a mut [Vector4<f64>],
    /// The wrench, null directions removed.
    pub w: Vector6<f64>,
    /// 1 on equilibrium rows no contact acts on.
    pub null_mask: Vector6<f64>,
    /// Eigenvalues of the internal AAᵀ (diagonal), zero on null directions.
    pub lambda: Vector6<f64>,
}

/// The engine's state for problems whose objective cone has dimension NP (point contacts)
/// and NS (soft contacts), W contacts to a chunk. Sized by [`Engine::resize`]; a solve
/// allocates nothing.
#[derive(Clone, Debug)]
pub(crate) struct Engine<const NP: usize, const NS: usize> {
    pub(super) point: Vec<Chunk<3, NP>>,
    pub(super) soft: Vec<Chunk<4, NS>>,
    pub(super) g: Globals,
    /// The instruction set the walks run with.
    pub(super) isa: Isa,
    /// The current iteration's reduced factor.
    pub(super) reduced: Option<ReducedFactor>,
    /// μ at the initial point.
    pub(super) mu0: f64,
    /// Whether solves are refined (late iterations).
    pub(super) refine: bool,
    /// Best lower bound proved so far and the normalised dual vector that proves it.
    pub(super) best_bound: f64,
    pub(super) best_dual: Vector6<f64>,
    pub(super) iterations: u32,
    /// The slack forces closest to equilibrium of the iterates whose primal point did not
    /// certify, for a last try with the barrier-metric correction when the method stops.
    pub(super) candidate: Candidate,
}

/// Slack forces (internal units) of one iterate and their equilibrium residual.
#[derive(Clone, Debug)]
pub(crate) struct Candidate {
    pub point: Vec<Vector3<f64>>,
    pub soft: Vec<Vector4<f64>>,
    /// ‖Σ A_i f_i + w‖ of the forces clamped into their cones (∞: none kept).
    pub residual: f64,
}

impl<const NP: usize, const NS: usize> Default for Engine<NP, NS> {
    fn default() -> Self {
        Self {
            point: Vec::new(),
            soft: Vec::new(),
            g: Globals::default(),
            isa: Isa::detect(),
            reduced: None,
            mu0: 1.0,
            refine: false,
            best_bound: 0.0,
            best_dual: Vector6::zeros(),
            iterations: 0,
            candidate: Candidate {
                point: Vec::new(),
                soft: Vec::new(),
                residual: f64::INFINITY,
            },
        }
    }
}

impl<const NP: usize, const NS: usize> Engine<NP, NS> {
    /// Sizes the state for `np` point and `ns` soft contacts.
    pub fn resize(&mut self, np: usize, ns: usize) {
        self.point.resize(np.div_ceil(W), Chunk::default());
        self.soft.resize(ns.div_ceil(W), Chunk::default());
        self.candidate.point.resize(np, Vector3::zeros());
        self.candidate.soft.resize(ns, Vector4::zeros());
    }

    /// The duals (α, β) of contact `i`'s bound rows at the end of the last solve, divided by
    /// τ (of the point contacts or of the soft ones).
    pub fn bound_duals(&self, soft: bool, i: usize, tau: f64) -> (f64, f64) {
        if soft {
            self.soft[i / W].bound_duals(i % W, tau)
        } else {
            self.point[i / W].bound_duals(i % W, tau)
        }
    }

    /// The reduced system's factor from the block sums (from the blocks' rows when the
    /// formed matrix has lost its small directions).
    pub(super) fn reduced_factor<K: Form>(
        &self,
        sums: &ReducedSums,
        pb: &Problem,
    ) -> Option<ReducedFactor> {
        let own = K::EPIGRAPH_SHARED.then_some(0.0);
        let mut reduced = ReducedFactor::new(sums, own, &pb.null_mask);
        if reduced.as_ref().is_none_or(|r| r.lost_accuracy()) {
            // Near the end of a solve one equilibrium direction may be reachable only
            // through contacts pinned against their cones: the formed 6×6 matrix then has
            // condition number beyond 1e16, and only its rows keep that direction.
            trace!("   reduced system from rows");
            let rows = y_columns(&self.point).chain(y_columns(&self.soft));
            reduced = ReducedFactor::from_rows(sums, own, &pb.null_mask, rows);
        }
        reduced
    }

    /// Copies the contacts' data into the chunks and resets the state.
    pub(super) fn setup<K: Form>(&mut self, pb: &Problem) {
        self.g = Globals::default();
        self.reduced = None;
        self.mu0 = 1.0;
        self.refine = false;
        self.best_bound = 0.0;
        self.best_dual = Vector6::zeros();
        self.iterations = 0;
        self.candidate.residual = f64::INFINITY;
        setup_group::<K, _, 3, NP>(&mut self.point, &pb.point);
        setup_group::<K, _, 4, NS>(&mut self.soft, &pb.soft);
    }
}

/// Every column of every contact's Y = A L⁻ᵀ.
fn y_columns<const D: usize, const NO: usize>(
    chunks: &[Chunk<D, NO>],
) -> impl Iterator<Item = Vector6<f64>> + '_ {
    chunks.iter().flat_map(|ch| {
        (0..ch.n)
            .flat_map(move |l| (0..D).map(move |j| Vector6::from_fn(|r, _| ch.block.y[j][r].0[l])))
    })
}

/// Copies every chunk's contacts' matrices, cone scales and rows (lanes past the last
/// contact: a contact that touches nothing). Everything else of a chunk is set by the
/// initial point or computed before it is read.
fn setup_group<K: Form, C: ContactModel<D>, const D: usize, const NO: usize>(
    chunks: &mut [Chunk<D, NO>],
    c: &Contacts<C, D>,
) {
    let m = c.cones.len();
    for (k, ch) in chunks.iter_mut().enumerate() {
        ch.n = (m - k * W).min(W);
        ch.act = Mask::first(ch.n);
        for l in 0..W {
            let i = k * W + l;
            let live = l < ch.n;
            for r in 0..6 {
                for j in 0..D {
                    ch.a[r][j].0[l] = if live { c.a[i][(r, j)] } else { 0.0 };
                }
            }
            let scale = if live {
                c.cones[i].soc_scale()
            } else {
                nalgebra::SVector::repeat(1.0)
            };
            for q in 0..D {
                ch.sc[q].0[l] = scale[SOC_ORDER[q]];
            }
            let (on, h) = if live {
                let b = c.bounds[i];
                (
                    [K::OBJECTIVE_ROW, b.max.is_finite(), b.min.is_finite()],
                    [0.0, b.max, -b.min],
                )
            } else {
                ([false; 3], [0.0; 3])
            };
            for r in [ROW_OBJ, ROW_UPPER, ROW_LOWER] {
                ch.rows[r].on.set(l, on[r]);
                ch.rows[r].h.0[l] = if on[r] { h[r] } else { 0.0 };
            }
        }
        for row in ch.rows.iter_mut() {
            row.onf = row.on.ones();
            row.any = row.on.any(W);
        }
        ch.any_row = ch.rows.iter().any(|r| r.any);
    }
}
