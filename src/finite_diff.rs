//! Central finite differences of fop's own answers, for the gradient tests and examples:
//! one datum of a problem moved by ±h, each side solved cold, (F*(θ+h) − F*(θ−h))/2h.
//!
//! A component whose forward and backward differences disagree by more than 2% (the
//! criterion of the independent reference `tests/data/gradients/gradients.jsonl`) sits at a kink, where
//! F* has no derivative; [`Difference::kink`] says so.

use fop::{Problem, Settings, Solver, Status};

/// One datum of a problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Datum {
    /// `contacts[i].position[k]`.
    Position(usize, usize),
    /// `contacts[i].normal[k]`.
    Normal(usize, usize),
    /// `contacts[i].mu`.
    Mu(usize),
    /// `contacts[i].torsion`.
    Torsion(usize),
    /// `contacts[i].max_normal`.
    MaxNormal(usize),
    /// `contacts[i].min_normal`.
    MinNormal(usize),
    /// `wrench[k]`.
    Wrench(usize),
}

impl Datum {
    /// Every datum the problem has (torsion and bounds only where present).
    pub fn all(p: &Problem) -> Vec<Datum> {
        let mut out = Vec::new();
        for (i, c) in p.contacts.iter().enumerate() {
            for k in 0..3 {
                out.push(Datum::Position(i, k));
            }
            for k in 0..3 {
                out.push(Datum::Normal(i, k));
            }
            out.push(Datum::Mu(i));
            if c.torsion.is_some() {
                out.push(Datum::Torsion(i));
            }
            if c.max_normal.is_some() {
                out.push(Datum::MaxNormal(i));
            }
            if c.min_normal.is_some() {
                out.push(Datum::MinNormal(i));
            }
        }
        for k in 0..6 {
            out.push(Datum::Wrench(k));
        }
        out
    }

    /// The datum's value in `p`.
    pub fn get(self, p: &Problem) -> f64 {
        match self {
            Datum::Position(i, k) => p.contacts[i].position[k],
            Datum::Normal(i, k) => p.contacts[i].normal[k],
            Datum::Mu(i) => p.contacts[i].mu,
            Datum::Torsion(i) => p.contacts[i].torsion.unwrap_or(f64::NAN),
            Datum::MaxNormal(i) => p.contacts[i].max_normal.unwrap_or(f64::NAN),
            Datum::MinNormal(i) => p.contacts[i].min_normal.unwrap_or(f64::NAN),
            Datum::Wrench(k) => p.wrench[k],
        }
    }

    /// Sets the datum to `x` in `p`.
    pub fn set(self, p: &mut Problem, x: f64) {
        match self {
            Datum::Position(i, k) => p.contacts[i].position[k] = x,
            Datum::Normal(i, k) => p.contacts[i].normal[k] = x,
            Datum::Mu(i) => p.contacts[i].mu = x,
            Datum::Torsion(i) => p.contacts[i].torsion = Some(x),
            Datum::MaxNormal(i) => p.contacts[i].max_normal = Some(x),
            Datum::MinNormal(i) => p.contacts[i].min_normal = Some(x),
            Datum::Wrench(k) => p.wrench[k] = x,
        }
    }

    /// The gradient's entry for this datum.
    pub fn of(self, g: &fop::gradient::Gradients) -> f64 {
        match self {
            Datum::Position(i, k) => g.contacts[i].position[k],
            Datum::Normal(i, k) => g.contacts[i].normal[k],
            Datum::Mu(i) => g.contacts[i].mu,
            Datum::Torsion(i) => g.contacts[i].torsion,
            Datum::MaxNormal(i) => g.contacts[i].max_normal,
            Datum::MinNormal(i) => g.contacts[i].min_normal,
            Datum::Wrench(k) => g.wrench[k],
        }
    }

    /// The step of the difference: 1e-5 of the datum's natural size (metres for positions,
    /// the unit normal, μ, γ and bounds relative, the wrench's norm).
    pub fn step(self, p: &Problem) -> f64 {
        let wn = p.wrench[..3]
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt()
            .max(1e-3);
        1e-5 * match self {
            Datum::Position(..) => 1.0,
            Datum::Normal(i, _) => p.contacts[i]
                .normal
                .iter()
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt(),
            Datum::Wrench(k) if k < 3 => wn,
            Datum::Wrench(_) => wn * grasp_size(p),
            d => d.get(p).abs().max(1e-3),
        }
    }

    /// The scale a gradient entry of this kind is judged on, for a problem of optimum
    /// `value`: value per metre of the grasp's size, value per unit normal, per μ, per
    /// bound, per wrench norm.
    pub fn scale(self, p: &Problem, value: f64) -> f64 {
        let size = grasp_size(p);
        let wn = p.wrench[..3]
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt()
            .max(1e-9);
        value.abs()
            * match self {
                Datum::Position(..) => 1.0 / size,
                Datum::Normal(..) => 1.0,
                Datum::Wrench(k) if k < 3 => 1.0 / wn,
                Datum::Wrench(_) => 1.0 / (wn * size),
                d => 1.0 / d.get(p).abs().max(1e-3),
            }
    }
}

/// The RMS distance of the contacts from their centroid (at least 1 mm).
pub fn grasp_size(p: &Problem) -> f64 {
    let n = p.contacts.len() as f64;
    let c: [f64; 3] =
        std::array::from_fn(|k| p.contacts.iter().map(|c| c.position[k]).sum::<f64>() / n);
    (p.contacts
        .iter()
        .map(|q| (0..3).map(|k| (q.position[k] - c[k]).powi(2)).sum::<f64>())
        .sum::<f64>()
        / n)
        .sqrt()
        .max(1e-3)
}

/// A central difference and whether it looks like a kink.
#[derive(Clone, Copy, Debug)]
pub struct Difference {
    /// (F(θ+h) − F(θ−h)) / 2h.
    pub central: f64,
    /// Forward and backward differences disagree by more than 2% of the larger (and more
    /// than the solve's own error allows).
    pub kink: bool,
}

/// The optimum of `p` solved cold at `settings`, or None unless optimal.
pub fn optimum(p: &Problem, settings: Settings) -> Option<f64> {
    let mut s = Solver::new(p, settings).ok()?;
    let sol = s.solve();
    (sol.status == Status::Optimal).then_some(sol.value)
}

/// The central difference of the optimum in `datum` (None if a side is not optimal);
/// `value` is the optimum at θ itself.
///
/// Forward and backward differences that disagree by more than 2% flag a kink only if the
/// disagreement does not shrink at a quarter of the step (a smooth F* with a large second
/// derivative disagrees in proportion to the step, a kink by a constant). The central
/// difference is extrapolated from steps h and h/4 (Richardson, error O(h⁴)) and the step
/// shrinks until two such estimates agree to 1e-6 of their size: grasps close to their
/// feasibility boundary have third derivatives that spoil a plain central difference at
/// h = 1e-5.
pub fn difference(p: &Problem, datum: Datum, value: f64, settings: Settings) -> Option<Difference> {
    difference_of(p, datum, value, settings.rel_tol, 1.0, &|q: &Problem| {
        optimum(q, settings)
    })
}

/// [`difference`] for any scalar `eval` of a problem (a weighted sum of the optimal forces,
/// the infeasibility residual), accurate to `rel_tol` of `value`, with steps `step_factor`
/// times [`Datum::step`].
pub fn difference_of(
    p: &Problem,
    datum: Datum,
    value: f64,
    rel_tol: f64,
    step_factor: f64,
    eval: &dyn Fn(&Problem) -> Option<f64>,
) -> Option<Difference> {
    let settings = Settings::with_rel_tol(rel_tol);
    let one_sided = |p: &Problem, d: Datum, value: f64, _s: Settings, h: f64| {
        one_sided_of(p, d, value, h, eval)
    };
    let h = datum.step(p) * step_factor;
    let (fwd, bwd) = one_sided(p, datum, value, settings, h)?;
    let noise = |h: f64| 4.0 * settings.rel_tol * value.abs() / h;
    let disagree = |f: f64, b: f64, noise: f64| (f - b).abs() > 0.02 * f.abs().max(b.abs()) + noise;
    let (f4, b4) = one_sided(p, datum, value, settings, h / 4.0)?;
    let kink = disagree(fwd, bwd, noise(h))
        && disagree(f4, b4, noise(h / 4.0))
        && (f4 - b4).abs() > 0.5 * (fwd - bwd).abs();
    let (mut c1, mut c4) = (0.5 * (fwd + bwd), 0.5 * (f4 + b4));
    let mut best = (16.0 * c4 - c1) / 15.0;
    let mut h = h / 4.0;
    for _ in 0..3 {
        if kink || (c4 - c1).abs() <= 1e-6 * c4.abs() + noise(h) {
            break;
        }
        let (f, b) = one_sided(p, datum, value, settings, h / 4.0)?;
        c1 = c4;
        c4 = 0.5 * (f + b);
        let next = (16.0 * c4 - c1) / 15.0;
        if (next - best).abs() <= 1e-6 * next.abs() + noise(h / 4.0) {
            best = next;
            break;
        }
        best = next;
        h /= 4.0;
    }
    Some(Difference {
        central: best,
        kink,
    })
}

/// Forward and backward differences of `eval` in `datum` with step `h`.
fn one_sided_of(
    p: &Problem,
    datum: Datum,
    value: f64,
    h: f64,
    eval: &dyn Fn(&Problem) -> Option<f64>,
) -> Option<(f64, f64)> {
    let x = datum.get(p);
    let mut q = p.clone();
    datum.set(&mut q, x + h);
    let up = eval(&q)?;
    datum.set(&mut q, x - h);
    let down = eval(&q)?;
    Some(((up - value) / h, (value - down) / h))
}

/// Σ_k c_k f*_k: the optimal local forces (packed in contact order) of `p` solved cold at
/// `settings`, weighted by `c`; None unless optimal.
pub fn weighted_forces(p: &Problem, settings: Settings, c: &[f64]) -> Option<f64> {
    let mut s = Solver::new(p, settings).ok()?;
    let sol = s.solve();
    if sol.status != Status::Optimal {
        return None;
    }
    Some(sol.forces().flatten().zip(c).map(|(f, c)| f * c).sum())
}

/// The infeasibility residual ρ of `p` under force limit `limit` (None if it fails).
pub fn residual(p: &Problem, limit: f64) -> Option<f64> {
    let mut s = Solver::new(p, Settings::default()).ok()?;
    let mut g = fop::gradient::Gradients::new(p.contacts.len());
    let options = fop::gradient::ResidualOptions {
        force_limit: Some(limit),
    };
    s.residual_gradients(&options, &mut g).ok().map(|r| r.value)
}

/// Σ_k c_k x_k(t): the forces of the barrier subproblem's central point at parameter `t`
/// (user units, [`fop::gradient::VjpInfo::t`]) reached from a cold solve of `p`, weighted by
/// `c`: the smoothed map whose derivative `Solver::forces_vjp` gives.
pub fn weighted_smoothed_forces(p: &Problem, settings: Settings, t: f64, c: &[f64]) -> Option<f64> {
    let mut s = Solver::new(p, settings).ok()?;
    if s.solve().status != Status::Optimal {
        return None;
    }
    let mut x = vec![0.0; c.len()];
    s.smoothed_forces(t, &mut x).ok()?;
    Some(x.iter().zip(c).map(|(x, c)| x * c).sum())
}

/// The central difference of `eval` in `datum` extrapolated from steps h and h/2
/// (Richardson, error O(h⁴)) with h `step_factor` times [`Datum::step`]: for smooth maps
/// evaluated to many digits (the smoothed forces), where no kink can occur.
pub fn richardson(
    p: &Problem,
    datum: Datum,
    step_factor: f64,
    eval: &dyn Fn(&Problem) -> Option<f64>,
) -> Option<f64> {
    let h = datum.step(p) * step_factor;
    let x = datum.get(p);
    let mut q = p.clone();
    let mut central = |h: f64| -> Option<f64> {
        datum.set(&mut q, x + h);
        let up = eval(&q)?;
        datum.set(&mut q, x - h);
        let down = eval(&q)?;
        Some((up - down) / (2.0 * h))
    };
    let c1 = central(h)?;
    let c2 = central(h / 2.0)?;
    Some((4.0 * c2 - c1) / 3.0)
}

/// [`richardson`] at step factors 10, 1 and 0.1, and the estimate of the consecutive pair
/// that agree best, with their relative disagreement (a step too large for the map's
/// curvature and one too small for the evaluations' noise both disagree with the rest).
pub fn richardson_adaptive(
    p: &Problem,
    datum: Datum,
    eval: &dyn Fn(&Problem) -> Option<f64>,
) -> Option<(f64, f64)> {
    let e: Vec<f64> = [10.0, 1.0, 0.1]
        .iter()
        .map(|&k| richardson(p, datum, k, eval))
        .collect::<Option<_>>()?;
    let pair = |a: f64, b: f64| (a - b).abs() / a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
    let (d01, d12) = (pair(e[0], e[1]), pair(e[1], e[2]));
    Some(if d01 <= d12 { (e[1], d01) } else { (e[1], d12) })
}
