//! The second-order cone algebra of `soc.rs` on lane vectors: [`W`] cones at once, one per
//! lane, for the primal–dual method's structure-of-arrays loops.
//!
//! Every function computes, lane by lane, the same formulas as its scalar counterpart in
//! `soc.rs` (Nesterov–Todd scaling in spectral form, Jordan product and solve, the longest
//! step to the boundary); where the scalar one returns `None`, the lane one returns a mask
//! of the lanes that succeeded. Everything is `#[inline(always)]` so that it is compiled for
//! the instruction set of the kernel that calls it (`lanes.rs`).
//!
//! A cone of dimension n may be stored in a longer vector (the objective cone's storage has
//! room for the largest objective); every function takes n and leaves the coordinates
//! from n on alone (they are zero and stay zero). n is a constant where these functions
//! are inlined, so the loops are unrolled to exactly the cone's dimension.

// Coordinates are indexed as in the formulas.
#![allow(clippy::needless_range_loop)]

use nalgebra::SVector;

use crate::lanes::{F, Mask};
use crate::soc::{Nt, RowStack};

/// A vector of N coordinates, each a lane vector.
pub(crate) type V<const N: usize> = [F; N];

/// The zero vector.
#[inline(always)]
pub(crate) fn zeros<const N: usize>() -> V<N> {
    [F::zero(); N]
}

/// e = (1, 0, …).
#[inline(always)]
pub(crate) fn unit<const N: usize>() -> V<N> {
    let mut e = zeros();
    e[0] = F::splat(1.0);
    e
}

/// Σ_{k<n} a_k b_k.
#[inline(always)]
pub(crate) fn dot<const N: usize>(a: &V<N>, b: &V<N>, n: usize) -> F {
    let mut s = a[0] * b[0];
    for k in 1..n {
        s = a[k].mul_add(b[k], s);
    }
    s
}

/// a·f (first n coordinates).
#[inline(always)]
pub(crate) fn scale<const N: usize>(a: &V<N>, f: F, n: usize) -> V<N> {
    let mut out = zeros();
    for k in 0..n {
        out[k] = a[k] * f;
    }
    out
}

/// a += b·f (first n coordinates).
#[inline(always)]
pub(crate) fn axpy<const N: usize>(a: &mut V<N>, b: &V<N>, f: F, n: usize) {
    for k in 0..n {
        a[k] = b[k].mul_add(f, a[k]);
    }
}

/// ‖u₁‖.
#[inline(always)]
pub(crate) fn body_norm<const N: usize>(u: &V<N>, n: usize) -> F {
    let mut s = F::zero();
    for k in 1..n {
        s = u[k].mul_add(u[k], s);
    }
    s.sqrt()
}

/// det(u) = (u₀ − ‖u₁‖)(u₀ + ‖u₁‖).
#[inline(always)]
pub(crate) fn det<const N: usize>(u: &V<N>, n: usize) -> F {
    let b = body_norm(u, n);
    (u[0] - b) * (u[0] + b)
}

/// u₀ − ‖u₁‖.
#[inline(always)]
pub(crate) fn min_eig<const N: usize>(u: &V<N>, n: usize) -> F {
    u[0] - body_norm(u, n)
}

/// The Nesterov–Todd scalings of W cones ([`Nt`] lane by lane).
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneNt<const N: usize> {
    pub eta: F,
    pub u: V<N>,
    pub ep: F,
    /// (η^k, e^{kθ}, e^{−kθ}) for k = 1, −1, 2, −2.
    pow: [(F, F, F); 4],
}

impl<const N: usize> LaneNt<N> {
    /// The identity scaling in every lane (w̄ = e, η = 1, θ = 0), written out: it is what
    /// every new chunk starts with.
    #[inline(always)]
    pub fn identity() -> Self {
        let one = F::splat(1.0);
        let mut u = zeros();
        if N > 1 {
            u[1] = one;
        }
        Self {
            eta: one,
            u,
            ep: one,
            pow: [(one, one, one); 4],
        }
    }

    /// The scalings with points w̄ (det w̄ = 1) and factors η.
    #[inline(always)]
    pub fn from_point(w: &V<N>, eta: F, n: usize) -> Self {
        let b = body_norm(w, n);
        let pos = b.gt(F::zero());
        let ib = 1.0 / b;
        let mut u = zeros();
        for k in 1..n {
            // θ = 0: W = ηI, for which any unit body direction serves.
            let fallback = F::splat(if k == 1 { 1.0 } else { 0.0 });
            u[k] = F::select(pos, w[k] * ib, fallback);
        }
        let ep = w[0] + b;
        let (iep, ieta) = (1.0 / ep, 1.0 / eta);
        Self {
            eta,
            u,
            ep,
            pow: [
                (eta, ep, iep),
                (ieta, iep, ep),
                (eta * eta, ep * ep, iep * iep),
                (ieta * ieta, iep * iep, ep * ep),
            ],
        }
    }

    /// The scalings of s, z; the mask of lanes where both are strictly inside (elsewhere
    /// the scaling is meaningless).
    #[inline(always)]
    pub fn new(s: &V<N>, z: &V<N>, n: usize) -> (Self, Mask) {
        let ds = det(s, n);
        let dz = det(z, n);
        let zero = F::zero();
        let inside = ds
            .gt(zero)
            .and(dz.gt(zero))
            .and(s[0].gt(zero))
            .and(z[0].gt(zero));
        let (rs, rz) = (ds.sqrt(), dz.sqrt());
        let (irs, irz) = (1.0 / rs, 1.0 / rz);
        let sb = scale(s, irs, n);
        let zb = scale(z, irz, n);
        let gamma = ((1.0 + dot(&zb, &sb, n)) * 0.5).sqrt();
        let ig2 = 1.0 / (2.0 * gamma);
        let mut w = zeros();
        w[0] = (sb[0] + zb[0]) * ig2;
        for k in 1..n {
            w[k] = (sb[k] - zb[k]) * ig2;
        }
        let eta = (rs * irz).sqrt();
        let nt = Self::from_point(&w, eta, n);
        let mut ok = inside.and(eta.is_finite()).and(nt.ep.is_finite());
        for k in 1..n {
            ok = ok.and(nt.u[k].is_finite());
        }
        (nt, ok)
    }

    /// W̄^k v with fp = e^{kθ}, fm = e^{−kθ}.
    #[inline(always)]
    fn rotate(&self, v: &V<N>, fp: F, fm: F, n: usize) -> V<N> {
        let t = dot(&self.u, v, n);
        let (a, b) = (v[0] + t, v[0] - t);
        let fmb = fm * b;
        let c = 0.5 * fp.mul_add(a, -fmb) - t;
        let mut out = zeros();
        out[0] = 0.5 * fp.mul_add(a, fmb);
        for k in 1..n {
            out[k] = self.u[k].mul_add(c, v[k]);
        }
        out
    }

    #[inline(always)]
    fn power(&self, v: &V<N>, slot: usize, n: usize) -> V<N> {
        let (ek, fp, fm) = self.pow[slot];
        scale(&self.rotate(v, fp, fm, n), ek, n)
    }

    /// W v.
    #[inline(always)]
    pub fn apply(&self, v: &V<N>, n: usize) -> V<N> {
        self.power(v, 0, n)
    }

    /// W⁻¹ v.
    #[inline(always)]
    pub fn apply_inv(&self, v: &V<N>, n: usize) -> V<N> {
        self.power(v, 1, n)
    }

    /// W² v.
    #[inline(always)]
    pub fn apply2(&self, v: &V<N>, n: usize) -> V<N> {
        self.power(v, 2, n)
    }

    /// W⁻² v.
    #[inline(always)]
    pub fn apply_inv2(&self, v: &V<N>, n: usize) -> V<N> {
        self.power(v, 3, n)
    }

    /// W⁻² written out lane by lane (`Nt::inv2_matrix`): η⁻² [c, −ŝûᵀ; −ŝû, I + (c − 1)ûûᵀ]
    /// with c = cosh 2θ, ŝ = sinh 2θ; n is the cone's dimension.
    #[inline(always)]
    pub fn inv2_matrix(&self, n: usize) -> [[F; N]; N] {
        let a = self.pow[3].0;
        let (e, ie) = (self.ep, self.pow[1].1);
        let half_sinh = 0.5 * (e - ie);
        let (e2, ie2) = (self.pow[2].1, self.pow[2].2);
        let cosh2 = 0.5 * (e2 + ie2);
        let sinh2 = 0.5 * (e2 - ie2);
        // c − 1 = 2 sinh²θ, without the cancellation of cosh 2θ − 1 for small θ.
        let cm1 = 2.0 * half_sinh * half_sinh;
        let mut m = [[F::zero(); N]; N];
        m[0][0] = a * cosh2;
        let off = a * sinh2;
        let body = a * cm1;
        for j in 1..n {
            let v = -(off * self.u[j]);
            m[0][j] = v;
            m[j][0] = v;
            let bj = body * self.u[j];
            for k in 1..n {
                m[j][k] = bj * self.u[k];
            }
            m[j][j] += a;
        }
        m
    }

    /// Lane `l`'s scaling.
    pub fn lane(&self, l: usize) -> Nt<N> {
        Nt {
            eta: self.eta.0[l],
            u: SVector::from_fn(|k, _| self.u[k].0[l]),
            ep: self.ep.0[l],
            pow: self.pow.map(|(a, b, c)| (a.0[l], b.0[l], c.0[l])),
        }
    }

    /// Passes to `sink` the rows of B with BᵀB = MᵀW⁻²M, lane by lane
    /// ([`Nt::inverse_rows`]); `n` is the cone's dimension.
    #[inline(always)]
    pub fn inverse_rows<const C: usize>(
        &self,
        n: usize,
        m_row: impl Fn(usize) -> [F; C],
        sink: &mut impl FnMut([F; C]),
    ) {
        let inv_eta = 1.0 / self.eta;
        let r0 = m_row(0);
        let mut um = [F::zero(); C];
        for k in 1..n {
            let rk = m_row(k);
            for c in 0..C {
                um[c] += self.u[k] * rk[c];
            }
        }
        let h = std::f64::consts::FRAC_1_SQRT_2 * inv_eta;
        let (fp, fm) = (1.0 / self.ep, self.ep);
        sink(crate::lanes::array(|c| h * fp * (r0[c] + um[c])));
        sink(crate::lanes::array(|c| h * fm * (r0[c] - um[c])));
        if n <= 2 {
            return;
        }
        let sign = F::select(self.u[1].gt(F::zero()), F::splat(1.0), F::splat(-1.0));
        let mut g = self.u;
        g[1] += sign;
        let mut gg = F::zero();
        for gk in &g[1..n] {
            gg += *gk * *gk;
        }
        let mut gm = [F::zero(); C];
        for k in 1..n {
            let rk = m_row(k);
            for c in 0..C {
                gm[c] += g[k] * rk[c];
            }
        }
        for k in 2..n {
            let rk = m_row(k);
            let f = 2.0 * g[k] / gg;
            sink(crate::lanes::array(|c| inv_eta * (rk[c] - f * gm[c])));
        }
    }
}

/// Adds lane `l` of `row` to `rows` unless it is zero there (a row of a constraint that lane
/// does not have).
pub(crate) fn push_lane<const C: usize>(rows: &mut RowStack<C>, row: &[F; C], l: usize) {
    let r: [f64; C] = crate::lanes::array(|c| row[c].0[l]);
    if r.iter().any(|&x| x != 0.0) {
        rows.push(r);
    }
}

/// u ∘ v = (uᵀv, u₀v₁ + v₀u₁), lane by lane.
#[inline(always)]
pub(crate) fn jordan<const N: usize>(u: &V<N>, v: &V<N>, n: usize) -> V<N> {
    let mut out = zeros();
    out[0] = dot(u, v, n);
    for k in 1..n {
        out[k] = v[k] * u[0] + u[k] * v[0];
    }
    out
}

/// λ \ d, lane by lane.
#[inline(always)]
pub(crate) fn jordan_solve<const N: usize>(lambda: &V<N>, d: &V<N>, n: usize) -> V<N> {
    let l0 = lambda[0];
    let mut l1d1 = F::zero();
    for k in 1..n {
        l1d1 = lambda[k].mul_add(d[k], l1d1);
    }
    let u0 = (l0 * d[0] - l1d1) / det(lambda, n);
    let il0 = 1.0 / l0;
    let mut out = zeros();
    out[0] = u0;
    for k in 1..n {
        out[k] = (d[k] - u0 * lambda[k]) * il0;
    }
    out
}

/// The step frames of W points λ ([`crate::soc::StepFrame`] lane by lane).
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneFrame<const N: usize> {
    rotation: LaneNt<N>,
    inv_r: F,
}

impl<const N: usize> LaneFrame<N> {
    /// The frames of λ; the mask of lanes where λ is strictly inside.
    #[inline(always)]
    pub fn new(lambda: &V<N>, n: usize) -> (Self, Mask) {
        let dl = det(lambda, n);
        let ok = dl.gt(F::zero()).and(lambda[0].gt(F::zero()));
        let inv_r = 1.0 / dl.sqrt();
        let frame = Self {
            rotation: LaneNt::from_point(&scale(lambda, inv_r, n), F::splat(1.0), n),
            inv_r,
        };
        (frame, ok)
    }

    /// The frame of e in every lane.
    #[inline(always)]
    pub fn identity() -> Self {
        Self {
            rotation: LaneNt::identity(),
            inv_r: F::splat(1.0),
        }
    }

    /// The longest α with λ + α d ∈ Q, lane by lane (+∞ where the ray stays inside).
    #[inline(always)]
    pub fn max_step(&self, d: &V<N>, n: usize) -> F {
        let rho = scale(&self.rotation.apply_inv(d, n), self.inv_r, n);
        let reach = body_norm(&rho, n) - rho[0];
        F::select(reach.gt(F::zero()), 1.0 / reach, F::splat(f64::INFINITY))
    }
}

/// The longest α with x + α dx ≥ 0 for x > 0, lane by lane.
#[inline(always)]
pub(crate) fn max_step_lp(x: F, dx: F) -> F {
    F::select(dx.lt(F::zero()), -x / dx, F::splat(f64::INFINITY))
}

/// Lane `l` of a lane vector, as a scalar vector.
pub(crate) fn lane<const N: usize>(v: &V<N>, l: usize) -> SVector<f64, N> {
    SVector::from_fn(|k, _| v[k].0[l])
}

/// A lane vector whose lane l is `lanes[l]` (unused lanes: `fill`).
#[cfg(test)]
pub(crate) fn from_lanes<const N: usize>(lanes: &[SVector<f64, N>], fill: SVector<f64, N>) -> V<N> {
    crate::lanes::array(|k| F(crate::lanes::array(|l| lanes.get(l).unwrap_or(&fill)[k])))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{Isa, Kernel, W};
    use crate::soc::{self, StepFrame};
    use nalgebra::Vector4;

    /// Four (s, z) pairs inside Q⁴, from well centred to nearly on the boundary.
    fn pairs() -> (Vec<Vector4<f64>>, Vec<Vector4<f64>>) {
        let s = vec![
            Vector4::new(2.0, 0.3, -0.5, 1.0),
            Vector4::new(1.0, 0.999, 0.0, 0.0),
            Vector4::new(1e-3, 5e-4, 2e-4, 0.0),
            Vector4::new(1.0, 0.0, 0.0, 0.0),
        ];
        let z = vec![
            Vector4::new(1.5, -0.2, 0.4, 0.1),
            Vector4::new(3.0, 0.0, 2.0, -1.0),
            Vector4::new(1e3, -2e2, 1e2, 9e2),
            Vector4::new(1.0, 0.0, 0.0, 0.0),
        ];
        (s, z)
    }

    fn close(a: &SVector<f64, 4>, b: &SVector<f64, 4>) -> bool {
        (a - b).norm() <= 1e-13 * (1.0 + b.norm())
    }

    /// Everything the primal–dual loops use, for both instruction sets.
    struct All {
        s: V<4>,
        z: V<4>,
        d: V<4>,
    }

    type Out = (LaneNt<4>, Mask, [V<4>; 6], F, F);

    impl Kernel for All {
        type Output = Out;
        #[inline(always)]
        fn run(self) -> Out {
            let (nt, ok) = LaneNt::new(&self.s, &self.z, 4);
            let lambda = nt.apply(&self.z, 4);
            let (frame, _) = LaneFrame::new(&lambda, 4);
            let outs = [
                lambda,
                nt.apply_inv(&self.d, 4),
                nt.apply2(&self.d, 4),
                nt.apply_inv2(&self.d, 4),
                jordan(&lambda, &self.d, 4),
                jordan_solve(&lambda, &self.d, 4),
            ];
            let step = frame.max_step(&self.d, 4);
            (nt, ok, outs, step, det(&self.s, 4))
        }
    }

    #[test]
    fn every_lane_is_the_scalar_cone_algebra() {
        let (s, z) = pairs();
        let d: Vec<_> = (0..W)
            .map(|l| Vector4::new(-0.3 + l as f64, 0.7, -0.2 * l as f64, 0.4))
            .collect();
        let e = Vector4::new(1.0, 0.0, 0.0, 0.0);
        let all = || All {
            s: from_lanes(&s, e),
            z: from_lanes(&z, e),
            d: from_lanes(&d, e),
        };
        let best = Isa::detect().run(all());
        let base = Isa::baseline().run(all());
        // The instruction sets agree bit for bit.
        for (a, b) in best.2.iter().zip(&base.2) {
            for k in 0..4 {
                assert_eq!(a[k].0.map(f64::to_bits), b[k].0.map(f64::to_bits));
            }
        }
        assert_eq!(best.3.0.map(f64::to_bits), base.3.0.map(f64::to_bits));
        let (nt, ok, outs, step, dets) = best;
        assert!(ok.all(W));
        for l in 0..W {
            let sc = Nt::new(&s[l], &z[l]).unwrap();
            assert_eq!(nt.lane(l).ep, sc.ep);
            let lambda = sc.apply(&z[l]);
            assert!(close(&lane(&outs[0], l), &lambda));
            assert!(close(&lane(&outs[1], l), &sc.apply_inv(&d[l])));
            assert!(close(&lane(&outs[2], l), &sc.apply2(&d[l])));
            assert!(close(&lane(&outs[3], l), &sc.apply_inv2(&d[l])));
            assert!(close(&lane(&outs[4], l), &soc::jordan(&lambda, &d[l])));
            assert!(close(
                &lane(&outs[5], l),
                &soc::jordan_solve(&lambda, &d[l])
            ));
            let frame = StepFrame::new(&lambda).unwrap();
            let (a, b) = (step.0[l], frame.max_step(&d[l]));
            assert!(a == b || (a - b).abs() <= 1e-13 * b.abs(), "{a} {b}");
            assert!((dets.0[l] - soc::det(&s[l])).abs() <= 1e-15 * s[l].norm_squared());
        }
    }

    #[test]
    fn the_written_out_identity_is_the_scaling_of_e() {
        let a = LaneNt::<4>::identity();
        let b = LaneNt::<4>::from_point(&unit(), F::splat(1.0), 4);
        assert_eq!(a.lane(0), b.lane(0));
    }

    #[test]
    fn lanes_outside_the_cone_are_flagged() {
        let (mut s, z) = pairs();
        s[2] = Vector4::new(0.5, 0.6, 0.0, 0.0);
        let e = Vector4::new(1.0, 0.0, 0.0, 0.0);
        let (_, ok) = LaneNt::new(&from_lanes(&s, e), &from_lanes(&z, e), 4);
        assert_eq!(ok.0.map(|m| m != 0), [true, true, false, true]);
        let (_, ok) = LaneFrame::new(&from_lanes(&s, e), 4);
        assert_eq!(ok.0.map(|m| m != 0), [true, true, false, true]);
    }

    #[test]
    fn inverse_rows_and_their_factor_match_the_scalar_ones() {
        let (s, z) = pairs();
        let e = Vector4::new(1.0, 0.0, 0.0, 0.0);
        let (nt, _) = LaneNt::new(&from_lanes(&s, e), &from_lanes(&z, e), 4);
        let m = |k: usize| -> [f64; 5] { crate::lanes::array(|c| ((k * 5 + c) as f64).sin()) };
        let mut all = Vec::new();
        nt.inverse_rows(4, |k| m(k).map(F::splat), &mut |r| all.push(r));
        all.push([
            F::splat(0.5),
            F::zero(),
            F::zero(),
            F::zero(),
            F::splat(1.0),
        ]);
        for l in 0..W {
            let mut sr = RowStack::<5>::new();
            Nt::new(&s[l], &z[l]).unwrap().inverse_rows(4, m, &mut sr);
            sr.push([0.5, 0.0, 0.0, 0.0, 1.0]);
            let mut extracted = RowStack::<5>::new();
            for row in &all {
                push_lane(&mut extracted, row, l);
            }
            assert_eq!(extracted.len, sr.len);
            for (a, b) in extracted.rows[..sr.len].iter().zip(&sr.rows[..sr.len]) {
                for c in 0..5 {
                    assert!((a[c] - b[c]).abs() <= 1e-13 * (1.0 + b[c].abs()));
                }
            }
        }
    }

    #[test]
    fn the_written_out_inverse_square_is_the_scalar_scaling_applied_to_e_j() {
        let (s, z) = pairs();
        let e = Vector4::new(1.0, 0.0, 0.0, 0.0);
        let (nt, _) = LaneNt::new(&from_lanes(&s, e), &from_lanes(&z, e), 4);
        let w2 = nt.inv2_matrix(4);
        for l in 0..W {
            let scalar = Nt::new(&s[l], &z[l]).unwrap();
            for j in 0..4 {
                let mut ej = Vector4::zeros();
                ej[j] = 1.0;
                let col = scalar.apply_inv2(&ej);
                for i in 0..4 {
                    let (a, b) = (w2[i][j].0[l], col[i]);
                    assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{a} {b}");
                }
            }
        }
    }
}
