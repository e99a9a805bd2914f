//! Lane vectors for the structure-of-arrays kernels, and the runtime choice of instruction
//! set they are compiled for.
//!
//! Contacts are processed [`W`] at a time: every per-contact quantity of a chunk is an [`F`],
//! one `f64` per contact ("lane"), and a kernel is written as scalar arithmetic on `F`s. Each
//! operation is a loop over the lanes that LLVM turns into one vector instruction when the
//! kernel is compiled for AVX2, and into SSE2 pairs otherwise.
//!
//! [`dispatch`] runs a kernel compiled for the best instruction set of the machine, chosen at
//! run time: x86-64-v3 (AVX2 and FMA) or the baseline. There is no AVX-512 copy: with four
//! lanes it would run the same 256-bit arithmetic, and each copy of the kernels costs compile
//! time (eight-lane kernels are not built yet). Everything the kernel calls must be
//! `#[inline(always)]` to be compiled for that set. Fused multiply–adds are written out
//! ([`F::mul_add`]) and nothing else is contracted; a fused result, square roots and
//! divisions are exactly rounded, so every instruction set gives bit-identical results — the
//! tests compare the dispatched kernels with the baseline ones lane by lane. (The baseline
//! has no FMA instruction: there `mul_add` calls the C library's `fma`, which is slow but
//! exact; x86-64 machines without FMA are rare.)
// The lane operations are explicit index loops, not iterator chains or `array::from_fn`
// closures: inside the large inlined kernels LLVM inlines and vectorises these loops reliably.
#![allow(clippy::needless_range_loop, clippy::assign_op_pattern)]

use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// Contacts per chunk.
pub(crate) const W: usize = 4;

/// `[f(0), f(1), …]`, as `std::array::from_fn`, but written as a plain loop so that it is
/// always inlined into the kernels: in very large kernels LLVM stops inlining `from_fn`'s
/// layers, which leaves their arithmetic to functions compiled for the baseline instruction
/// set (a fused multiply–add there is a call).
#[inline(always)]
pub(crate) fn array<T: Copy + Default, const N: usize>(mut f: impl FnMut(usize) -> T) -> [T; N] {
    let mut out = [T::default(); N];
    for (k, o) in out.iter_mut().enumerate() {
        *o = f(k);
    }
    out
}

/// One `f64` per lane.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[repr(C, align(32))]
pub(crate) struct F(pub [f64; W]);

/// One condition per lane, all bits set where true (as a vector compare gives it, so that
/// masks, their combinations and selects compile to vector instructions).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub(crate) struct Mask(pub [u64; W]);

/// A set lane of a [`Mask`].
const SET: u64 = u64::MAX;

/// The mask lane of a condition.
#[inline(always)]
const fn bits(b: bool) -> u64 {
    (b as u64).wrapping_neg()
}

impl F {
    /// Every lane `x`.
    #[inline(always)]
    pub const fn splat(x: f64) -> Self {
        F([x; W])
    }

    /// Every lane zero.
    #[inline(always)]
    pub const fn zero() -> Self {
        F([0.0; W])
    }

    /// Applies `f` lane by lane.
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut o = self.0;
        for x in o.iter_mut() {
            *x = f(*x);
        }
        F(o)
    }

    /// Combines two lane vectors lane by lane.
    #[inline(always)]
    pub fn zip(self, b: F, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut o = self.0;
        for (x, y) in o.iter_mut().zip(b.0) {
            *x = f(*x, y);
        }
        F(o)
    }

    /// self·a + b lane by lane, with one rounding (a fused multiply–add: one instruction with
    /// FMA, and the same bits on every instruction set, since the fused result is exactly
    /// rounded wherever it is computed).
    #[inline(always)]
    pub fn mul_add(self, a: F, b: F) -> Self {
        let mut o = self.0;
        for l in 0..W {
            o[l] = o[l].mul_add(a.0[l], b.0[l]);
        }
        F(o)
    }

    /// self − a·b lane by lane, fused as [`F::mul_add`].
    #[inline(always)]
    pub fn sub_mul(self, a: F, b: F) -> Self {
        (-a).mul_add(b, self)
    }

    /// Lane-wise square root.
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }

    /// Lane-wise maximum (NaN-ignoring as `f64::max`).
    #[inline(always)]
    pub fn max(self, b: F) -> Self {
        self.zip(b, f64::max)
    }

    /// Lane-wise minimum (NaN-ignoring as `f64::min`).
    #[inline(always)]
    pub fn min(self, b: F) -> Self {
        self.zip(b, f64::min)
    }

    /// Lanes where `self < b`.
    #[inline(always)]
    pub fn lt(self, b: F) -> Mask {
        Mask(array(|l| bits(self.0[l] < b.0[l])))
    }

    /// Lanes where `self > b`.
    #[inline(always)]
    pub fn gt(self, b: F) -> Mask {
        Mask(array(|l| bits(self.0[l] > b.0[l])))
    }

    /// Lanes where `self <= b`.
    #[inline(always)]
    pub fn le(self, b: F) -> Mask {
        Mask(array(|l| bits(self.0[l] <= b.0[l])))
    }

    /// Lanes that are NaN.
    #[inline(always)]
    pub fn is_nan(self) -> Mask {
        Mask(array(|l| bits(self.0[l].is_nan())))
    }

    /// Lanes that are neither infinite nor NaN.
    #[inline(always)]
    pub fn is_finite(self) -> Mask {
        Mask(array(|l| bits(self.0[l].abs() < f64::INFINITY)))
    }

    /// `a` where `m`, else `b`.
    #[inline(always)]
    pub fn select(m: Mask, a: F, b: F) -> Self {
        // A bitwise blend: the same result as choosing lane by lane, as vector instructions.
        F(array(|l| {
            let k = m.0[l];
            f64::from_bits((a.0[l].to_bits() & k) | (b.0[l].to_bits() & !k))
        }))
    }

    /// Sum of the first `n` lanes, in lane order.
    #[inline(always)]
    pub fn sum(self, n: usize) -> f64 {
        let mut s = 0.0;
        for &x in &self.0[..n] {
            s += x;
        }
        s
    }

    /// Minimum of the first `n` lanes (+∞ for none).
    #[inline(always)]
    pub fn min_of(self, n: usize) -> f64 {
        self.0[..n].iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Maximum of the first `n` lanes (−∞ for none).
    #[inline(always)]
    pub fn max_of(self, n: usize) -> f64 {
        self.0[..n]
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

impl Mask {
    /// Every lane set.
    #[inline(always)]
    pub const fn all_set() -> Mask {
        Mask([SET; W])
    }

    /// The first `n` lanes set.
    #[inline(always)]
    pub fn first(n: usize) -> Mask {
        Mask(array(|l| bits(l < n)))
    }

    /// Whether lane `l` is set.
    #[inline(always)]
    pub fn lane(self, l: usize) -> bool {
        self.0[l] != 0
    }

    /// Sets lane `l` to `on`.
    #[inline(always)]
    pub fn set(&mut self, l: usize, on: bool) {
        self.0[l] = bits(on);
    }

    /// 1.0 where set, 0.0 elsewhere.
    #[inline(always)]
    pub fn ones(self) -> F {
        F(array(|l| f64::from_bits(self.0[l] & 1.0f64.to_bits())))
    }

    /// Lane-wise and.
    #[inline(always)]
    pub fn and(self, b: Mask) -> Mask {
        Mask(array(|l| self.0[l] & b.0[l]))
    }

    /// Lane-wise not.
    #[inline(always)]
    pub fn not(self) -> Mask {
        Mask(self.0.map(|b| !b))
    }

    /// Lane-wise or.
    #[inline(always)]
    pub fn or(self, b: Mask) -> Mask {
        Mask(array(|l| self.0[l] | b.0[l]))
    }

    /// Whether any of the first `n` lanes is set.
    #[inline(always)]
    pub fn any(self, n: usize) -> bool {
        self.0[..n].iter().any(|&b| b != 0)
    }

    /// Whether all of the first `n` lanes are set.
    #[inline(always)]
    pub fn all(self, n: usize) -> bool {
        self.0[..n].iter().all(|&b| b != 0)
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt, $atr:ident, $af:ident) => {
        impl $tr for F {
            type Output = F;
            #[inline(always)]
            fn $f(self, b: F) -> F {
                let mut o = self.0;
                for l in 0..W {
                    o[l] = o[l] $op b.0[l];
                }
                F(o)
            }
        }
        impl $tr<f64> for F {
            type Output = F;
            #[inline(always)]
            fn $f(self, b: f64) -> F {
                let mut o = self.0;
                for l in 0..W {
                    o[l] = o[l] $op b;
                }
                F(o)
            }
        }
        impl $tr<F> for f64 {
            type Output = F;
            #[inline(always)]
            fn $f(self, b: F) -> F {
                let mut o = b.0;
                for l in 0..W {
                    o[l] = self $op o[l];
                }
                F(o)
            }
        }
        impl $atr for F {
            #[inline(always)]
            fn $af(&mut self, b: F) {
                for l in 0..W {
                    self.0[l] = self.0[l] $op b.0[l];
                }
            }
        }
        impl $atr<f64> for F {
            #[inline(always)]
            fn $af(&mut self, b: f64) {
                for l in 0..W {
                    self.0[l] = self.0[l] $op b;
                }
            }
        }
    };
}

lane_op!(Add, add, +, AddAssign, add_assign);
lane_op!(Sub, sub, -, SubAssign, sub_assign);
lane_op!(Mul, mul, *, MulAssign, mul_assign);

impl Div for F {
    type Output = F;
    #[inline(always)]
    fn div(self, b: F) -> F {
        let mut o = self.0;
        for l in 0..W {
            o[l] /= b.0[l];
        }
        F(o)
    }
}

impl Div<f64> for F {
    type Output = F;
    #[inline(always)]
    fn div(self, b: f64) -> F {
        let mut o = self.0;
        for l in 0..W {
            o[l] /= b;
        }
        F(o)
    }
}

impl Div<F> for f64 {
    type Output = F;
    #[inline(always)]
    fn div(self, b: F) -> F {
        let mut o = b.0;
        for l in 0..W {
            o[l] = self / o[l];
        }
        F(o)
    }
}

impl Neg for F {
    type Output = F;
    #[inline(always)]
    fn neg(self) -> F {
        let mut o = self.0;
        for x in o.iter_mut() {
            *x = -*x;
        }
        F(o)
    }
}

/// A kernel to run compiled for the machine's best instruction set.
pub(crate) trait Kernel {
    /// What the kernel returns.
    type Output;
    /// The kernel's body; must be `#[inline(always)]`, as everything it calls.
    fn run(self) -> Self::Output;
}

/// A closure run as a kernel (see [`Isa::run_fn`]).
struct Closure<C>(C);

impl<R, C: FnOnce() -> R> Kernel for Closure<C> {
    type Output = R;
    #[inline(always)]
    fn run(self) -> R {
        (self.0)()
    }
}

/// Adapts a [`Kernel`] to pulp's dispatch.
struct Dispatched<K>(K);

impl<K: Kernel> pulp::WithSimd for Dispatched<K> {
    type Output = K::Output;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> K::Output {
        self.0.run()
    }
}

/// The instruction set kernels run with, detected once.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Isa {
    /// x86-64-v3: AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    V3(pulp::x86::V3),
    /// The target's baseline (SSE2 on x86-64).
    Baseline,
}

impl Isa {
    /// The best instruction set of this machine.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if let Some(v3) = pulp::x86::V3::try_new() {
            return Isa::V3(v3);
        }
        Isa::Baseline
    }

    /// The baseline instruction set (for the tests that compare against it).
    #[cfg(test)]
    pub fn baseline() -> Self {
        Isa::Baseline
    }

    /// Runs `k` compiled for this instruction set.
    #[inline(always)]
    pub fn run<K: Kernel>(self, k: K) -> K::Output {
        match self {
            // The trait's vectorize (the inherent one takes closures): `Dispatched` runs the
            // kernel inside pulp's function compiled with the x86-64-v3 target features.
            #[cfg(target_arch = "x86_64")]
            Isa::V3(v3) => pulp::Simd::vectorize(v3, Dispatched(k)),
            Isa::Baseline => k.run(),
        }
    }
}

impl Isa {
    /// Runs the closure `f` compiled for this instruction set (what it calls must be
    /// `#[inline(always)]` to be compiled for it too).
    #[inline(always)]
    pub fn run_fn<R>(self, f: impl FnOnce() -> R) -> R {
        self.run(Closure(f))
    }
}

impl Default for Isa {
    fn default() -> Self {
        Isa::detect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Norms<'a>(&'a [[F; 3]]);

    impl Kernel for Norms<'_> {
        type Output = Vec<F>;
        #[inline(always)]
        fn run(self) -> Vec<F> {
            self.0
                .iter()
                .map(|v| ((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) / (v[0] * v[0] + 1.0)).sqrt())
                .collect()
        }
    }

    #[test]
    fn every_instruction_set_gives_the_baseline_bits() {
        let data: Vec<[F; 3]> = (0..50)
            .map(|i| array(|k| F(array(|l| ((i * 7 + k * 3 + l) as f64 * 0.37).sin() * 10.0))))
            .collect();
        let best = Isa::detect().run(Norms(&data));
        let base = Isa::baseline().run(Norms(&data));
        for (a, b) in best.iter().zip(&base) {
            for l in 0..W {
                assert_eq!(a.0[l].to_bits(), b.0[l].to_bits());
            }
        }
        // And each lane is the scalar formula.
        for (v, r) in data.iter().zip(&best) {
            for l in 0..W {
                let x = [v[0].0[l], v[1].0[l], v[2].0[l]];
                let s = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
                assert_eq!(r.0[l], (s / (x[0] * x[0] + 1.0)).sqrt());
            }
        }
    }

    #[test]
    fn reductions_use_only_the_active_lanes() {
        let f = F([1.0, 2.0, 3.0, f64::NAN]);
        assert_eq!(f.sum(3), 6.0);
        assert_eq!(f.min_of(3), 1.0);
        assert_eq!(f.max_of(3), 3.0);
        let m = f.gt(F::splat(1.5));
        assert!(m.any(3) && !m.all(3));
        assert_eq!(F::select(m, F::splat(9.0), f).0[..3], [1.0, 9.0, 9.0]);
    }
}
