//! Seeded random grasps for cross-checks and benchmarks: contacts on a 5 cm sphere with
//! roughly inward normals, random μ, optional soft contacts and normal-force bounds, and a
//! random wrench of gravity scale that some grasps cannot resist.

use fop::{Contact, Objective, Problem};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Which contact models a random grasp uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Model {
    /// Point contacts only.
    Point,
    /// Soft contacts only.
    Soft,
    /// Alternating point and soft contacts.
    Mixed,
}

/// A random unit vector (rejection-sampled from the cube, so uniform on the sphere).
pub fn random_unit(rng: &mut ChaCha8Rng) -> [f64; 3] {
    loop {
        let v: [f64; 3] = [
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ];
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if (0.1..=1.0).contains(&n) {
            return [v[0] / n, v[1] / n, v[2] / n];
        }
    }
}

/// A contact on the 5 cm sphere around the origin: the normal points to the centre, tilted
/// by up to ~17°; μ drawn from `mu`; soft contacts get γ ∈ [2, 20] mm.
pub fn sphere_contact(rng: &mut ChaCha8Rng, mu: std::ops::Range<f64>, soft: bool) -> Contact {
    let d = random_unit(rng);
    let tilt = random_unit(rng);
    let normal = [
        -d[0] + 0.3 * tilt[0],
        -d[1] + 0.3 * tilt[1],
        -d[2] + 0.3 * tilt[2],
    ];
    let position = [0.05 * d[0], 0.05 * d[1], 0.05 * d[2]];
    let mu = rng.random_range(mu);
    if soft {
        Contact::soft(position, normal, mu, rng.random_range(0.002..0.02))
    } else {
        Contact::point(position, normal, mu)
    }
}

/// M contacts on a sphere of radius 5 cm with normals pointing roughly to the centre, a
/// random wrench of gravity scale (some grasps cannot resist it), optional normal bounds.
pub fn random_problem(
    rng: &mut ChaCha8Rng,
    m: usize,
    model: Model,
    obj: Objective,
    bounds: bool,
) -> Problem {
    let mut contacts = Vec::with_capacity(m);
    for i in 0..m {
        let soft = match model {
            Model::Point => false,
            Model::Soft => true,
            Model::Mixed => i % 2 == 0,
        };
        let mut c = sphere_contact(rng, 0.2..1.0, soft);
        if bounds {
            if rng.random_bool(0.5) {
                c.max_normal = Some(rng.random_range(5.0..60.0));
            }
            if rng.random_bool(0.3) {
                c.min_normal = Some(rng.random_range(0.0..1.0));
            }
        }
        contacts.push(c);
    }
    let f = random_unit(rng);
    let t = random_unit(rng);
    let fs = rng.random_range(1.0..20.0);
    let ts = fs * rng.random_range(0.0..0.05);
    Problem {
        contacts,
        wrench: [
            fs * f[0],
            fs * f[1],
            fs * f[2],
            ts * t[0],
            ts * t[1],
            ts * t[2],
        ],
        objective: obj,
    }
}
