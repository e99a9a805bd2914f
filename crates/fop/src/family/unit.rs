//! Unit wrench sets that positively span R⁶, and the frame shift between torque origins.
//!
//! Force closure (§II-F) asks whether every wrench can be resisted. Because the FOP's feasible
//! set is a convex cone in w, it suffices to resist a finite set of wrenches that positively
//! spans R⁶: the 12 signed axes ±e_k, or the 7 vertices of a regular simplex. Any w is then a
//! non-negative combination Σ λ_j u_j, and the same combination of their forces resists w.

/// Which positively spanning set of unit wrenches a family uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum UnitWrenches {
    /// The 12 wrenches +e_0, −e_0, +e_1, −e_1, …, +e_5, −e_5 (this order).
    #[default]
    Axes,
    /// The 7 unit vertices of a regular simplex centred at the origin of R⁶.
    Simplex,
}

/// Entry j of row k of the 6×7 Helmert matrix.
fn helmert(k: usize, j: usize) -> f64 {
    // Row k (1-based, k = 1..6) of the Helmert matrix: k ones, then −k, then zeros, over
    // sqrt(k(k+1)). Its rows are orthonormal and orthogonal to the all-ones vector of R⁷.
    let norm = ((k * (k + 1)) as f64).sqrt();
    if j < k {
        1.0 / norm
    } else if j == k {
        -(k as f64) / norm
    } else {
        0.0
    }
}

impl UnitWrenches {
    /// How many wrenches the set has (12 or 7).
    pub fn len(self) -> usize {
        match self {
            UnitWrenches::Axes => 12,
            UnitWrenches::Simplex => 7,
        }
    }

    /// Never empty; present for the `len` convention.
    pub fn is_empty(self) -> bool {
        false
    }

    /// Wrench `j` of the set, unit Euclidean length.
    ///
    /// Simplex: column j of V = H·(sqrt(7/6)) with H the 6×7 Helmert matrix, so VVᵀ = (7/6)I,
    /// Σ_j v_j = 0 and VᵀV = (7/6)(I − 11ᵀ/7): every column has length 1.
    pub fn wrench(self, j: usize) -> [f64; 6] {
        let mut w = [0.0; 6];
        match self {
            UnitWrenches::Axes => {
                w[j / 2] = if j.is_multiple_of(2) { 1.0 } else { -1.0 };
            }
            UnitWrenches::Simplex => {
                let s = (7.0f64 / 6.0).sqrt();
                for (k, x) in w.iter_mut().enumerate() {
                    *x = s * helmert(k + 1, j);
                }
            }
        }
        w
    }

    /// All wrenches of the set, in order.
    pub fn wrenches(self) -> Vec<[f64; 6]> {
        (0..self.len()).map(|j| self.wrench(j)).collect()
    }

    /// Non-negative coefficients λ with Σ_j λ_j u_j = w, written into `out[..self.len()]`.
    ///
    /// Axes: λ_{2k} = (w_k)₊, λ_{2k+1} = (w_k)₋, so Σλ = ‖w‖₁. Simplex: with U the unit
    /// columns, UUᵀ = (7/6)I and U1 = 0, so λ = (6/7)(Uᵀw − min_j(u_jᵀw)·1) ≥ 0 works.
    pub fn coefficients(self, w: &[f64; 6], out: &mut [f64]) {
        match self {
            UnitWrenches::Axes => {
                for k in 0..6 {
                    out[2 * k] = w[k].max(0.0);
                    out[2 * k + 1] = (-w[k]).max(0.0);
                }
            }
            UnitWrenches::Simplex => {
                let mut min = f64::INFINITY;
                for (j, o) in out.iter_mut().enumerate().take(7) {
                    let u = self.wrench(j);
                    *o = (0..6).map(|k| u[k] * w[k]).sum::<f64>();
                    min = min.min(*o);
                }
                for o in out.iter_mut().take(7) {
                    *o = (6.0 / 7.0) * (*o - min);
                }
            }
        }
    }
}

/// Re-expresses a wrench whose torque is about `origin` as a wrench with torque about the
/// global origin: τ₀ = τ_c + c × f.
pub fn wrench_to_global(w: &[f64; 6], origin: &[f64; 3]) -> [f64; 6] {
    let f = [w[0], w[1], w[2]];
    let cf = cross(origin, &f);
    [w[0], w[1], w[2], w[3] + cf[0], w[4] + cf[1], w[5] + cf[2]]
}

/// Re-expresses a wrench with torque about the global origin as one with torque about
/// `origin`: τ_c = τ₀ − c × f.
pub fn wrench_from_global(w: &[f64; 6], origin: &[f64; 3]) -> [f64; 6] {
    let f = [w[0], w[1], w[2]];
    let cf = cross(origin, &f);
    [w[0], w[1], w[2], w[3] - cf[0], w[4] - cf[1], w[5] - cf[2]]
}

pub(crate) fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Centroid of the contact positions (the origin that makes closure figures frame-fair).
pub fn contact_centroid(contacts: &[crate::Contact]) -> [f64; 3] {
    let mut c = [0.0; 3];
    for k in contacts {
        for (a, p) in c.iter_mut().zip(k.position) {
            *a += p;
        }
    }
    let n = contacts.len().max(1) as f64;
    c.map(|x| x / n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dot(a: &[f64; 6], b: &[f64; 6]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    #[test]
    fn simplex_is_regular_and_unit() {
        let s = UnitWrenches::Simplex;
        let mut sum = [0.0; 6];
        for i in 0..7 {
            let ui = s.wrench(i);
            assert!((dot(&ui, &ui) - 1.0).abs() < 1e-14);
            for j in 0..7 {
                if i != j {
                    // Regular simplex: all pairwise inner products −1/6.
                    assert!((dot(&ui, &s.wrench(j)) + 1.0 / 6.0).abs() < 1e-14);
                }
            }
            for k in 0..6 {
                sum[k] += ui[k];
            }
        }
        assert!(sum.iter().all(|x| x.abs() < 1e-14));
    }

    #[test]
    fn coefficients_reconstruct_the_wrench() {
        let w = [0.3, -1.2, 2.0, -0.01, 0.5, -0.7];
        for set in [UnitWrenches::Axes, UnitWrenches::Simplex] {
            let mut l = vec![0.0; set.len()];
            set.coefficients(&w, &mut l);
            assert!(l.iter().all(|x| *x >= 0.0));
            let mut r = [0.0; 6];
            for (j, lj) in l.iter().enumerate() {
                let u = set.wrench(j);
                for k in 0..6 {
                    r[k] += lj * u[k];
                }
            }
            for k in 0..6 {
                assert!((r[k] - w[k]).abs() < 1e-12, "{set:?} {r:?}");
            }
        }
    }

    #[test]
    fn frame_shift_round_trips() {
        let w = [1.0, 2.0, 3.0, 0.1, 0.2, 0.3];
        let c = [0.5, -0.2, 0.1];
        let g = wrench_to_global(&w, &c);
        let back = wrench_from_global(&g, &c);
        for k in 0..6 {
            assert!((back[k] - w[k]).abs() < 1e-15);
        }
    }
}
