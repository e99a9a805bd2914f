//! Objects to grasp: shape, mass and centre of mass, with the surface queries hands need.
//!
//! Every object lives in its own frame: origin at the geometric centre, long axis along x.
//! The queries are exact for the primitive shapes (no meshes): where a line first enters the
//! surface (how a finger closing along a line finds its contact), the outward surface normal
//! there, and a signed distance (negative inside) for tests.

/// The geometric primitive of an object, in the object frame (origin at its centre).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A box with half-extents (x, y, z). A "bar" is a long thin box.
    Box {
        /// Half of the side lengths.
        half_extents: [f64; 3],
    },
    /// A solid cylinder ("rod") along x.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Half of the length along x.
        half_length: f64,
    },
    /// A solid sphere.
    Sphere {
        /// Radius.
        radius: f64,
    },
    /// A bar (cylinder along x) with a disc (coaxial cylinder) flush at each end.
    Barbell {
        /// Radius of the bar.
        bar_radius: f64,
        /// Half of the total length along x.
        half_length: f64,
        /// Radius of each disc (larger than the bar's).
        disc_radius: f64,
        /// Half of each disc's thickness along x.
        disc_half_thickness: f64,
    },
}

/// A rigid object: shape, mass and centre of mass.
#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    /// The geometry in the object frame.
    pub shape: Shape,
    /// Mass in kilograms.
    pub mass: f64,
    /// Centre of mass in the object frame (need not be the geometric centre: an unevenly
    /// loaded barbell, a box with its contents to one side).
    pub com: [f64; 3],
}

/// Where a line enters an object's surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Line parameter of the entry point: point = origin + t·direction.
    pub t: f64,
    /// The entry point (object frame).
    pub point: [f64; 3],
    /// Unit outward surface normal at the entry point (object frame).
    pub outward_normal: [f64; 3],
}

/// Below this a direction component counts as zero (the line is parallel to a face).
const PARALLEL: f64 = 1e-14;

impl Object {
    /// A box with full side lengths `size` (x, y, z) in metres and `mass` in kilograms,
    /// centre of mass at the centre.
    pub fn box_(size: [f64; 3], mass: f64) -> Self {
        Self::new(
            Shape::Box {
                half_extents: [size[0] / 2.0, size[1] / 2.0, size[2] / 2.0],
            },
            mass,
        )
    }

    /// A bar: a box of `length` along x with a square `width` × `width` cross-section.
    pub fn bar(length: f64, width: f64, mass: f64) -> Self {
        Self::box_([length, width, width], mass)
    }

    /// A rod (solid cylinder) along x with the given radius and full length.
    pub fn cylinder(radius: f64, length: f64, mass: f64) -> Self {
        Self::new(
            Shape::Cylinder {
                radius,
                half_length: length / 2.0,
            },
            mass,
        )
    }

    /// Alias of [`Object::cylinder`].
    pub fn rod(radius: f64, length: f64, mass: f64) -> Self {
        Self::cylinder(radius, length, mass)
    }

    /// A solid sphere.
    pub fn sphere(radius: f64, mass: f64) -> Self {
        Self::new(Shape::Sphere { radius }, mass)
    }

    /// A barbell of full `length` along x: a bar of `bar_radius` with a disc of
    /// `disc_radius` and full `disc_thickness` flush at each end.
    pub fn barbell(
        bar_radius: f64,
        length: f64,
        disc_radius: f64,
        disc_thickness: f64,
        mass: f64,
    ) -> Self {
        Self::new(
            Shape::Barbell {
                bar_radius,
                half_length: length / 2.0,
                disc_radius,
                disc_half_thickness: disc_thickness / 2.0,
            },
            mass,
        )
    }

    /// An object of the given shape and mass with its centre of mass at the origin.
    pub fn new(shape: Shape, mass: f64) -> Self {
        Self {
            shape,
            mass,
            com: [0.0; 3],
        }
    }

    /// The same object with its centre of mass moved to `com` (object frame).
    pub fn with_com(mut self, com: [f64; 3]) -> Self {
        self.com = com;
        self
    }

    /// A short lowercase name of the shape kind (`box`, `cylinder`, `sphere`, `barbell`).
    pub fn kind(&self) -> &'static str {
        match self.shape {
            Shape::Box { .. } => "box",
            Shape::Cylinder { .. } => "cylinder",
            Shape::Sphere { .. } => "sphere",
            Shape::Barbell { .. } => "barbell",
        }
    }

    /// Half-extents of the axis-aligned bounding box in the object frame.
    pub fn half_extents(&self) -> [f64; 3] {
        match self.shape {
            Shape::Box { half_extents } => half_extents,
            Shape::Cylinder {
                radius,
                half_length,
            } => [half_length, radius, radius],
            Shape::Sphere { radius } => [radius; 3],
            Shape::Barbell {
                bar_radius,
                half_length,
                disc_radius,
                ..
            } => [
                half_length,
                bar_radius.max(disc_radius),
                bar_radius.max(disc_radius),
            ],
        }
    }

    /// Where the line `origin + t·direction` first enters the object travelling along
    /// `direction` (the smallest t on the surface), or `None` if it misses. `direction` need
    /// not be unit length but must not be zero. Deterministic and allocation-free.
    pub fn entry(&self, origin: [f64; 3], direction: [f64; 3]) -> Option<Hit> {
        let (t, n) = match self.shape {
            Shape::Box { half_extents } => box_entry(half_extents, origin, direction)?,
            Shape::Cylinder {
                radius,
                half_length,
            } => cylinder_entry(0.0, radius, half_length, origin, direction)?,
            Shape::Sphere { radius } => sphere_entry(radius, origin, direction)?,
            Shape::Barbell {
                bar_radius,
                half_length,
                disc_radius,
                disc_half_thickness,
            } => {
                let c = half_length - disc_half_thickness;
                [
                    cylinder_entry(0.0, bar_radius, half_length, origin, direction),
                    cylinder_entry(c, disc_radius, disc_half_thickness, origin, direction),
                    cylinder_entry(-c, disc_radius, disc_half_thickness, origin, direction),
                ]
                .into_iter()
                .flatten()
                .min_by(|a, b| a.0.total_cmp(&b.0))?
            }
        };
        let point = [
            origin[0] + t * direction[0],
            origin[1] + t * direction[1],
            origin[2] + t * direction[2],
        ];
        Some(Hit {
            t,
            point,
            outward_normal: n,
        })
    }

    /// Signed distance from `p` (object frame) to the surface: negative inside, zero on the
    /// surface, positive outside (exact outside for the convex shapes; for the barbell the
    /// minimum over its parts, which has the right sign everywhere).
    pub fn signed_distance(&self, p: [f64; 3]) -> f64 {
        match self.shape {
            Shape::Box { half_extents } => box_sdf(half_extents, p),
            Shape::Cylinder {
                radius,
                half_length,
            } => cylinder_sdf(0.0, radius, half_length, p),
            Shape::Sphere { radius } => norm(p) - radius,
            Shape::Barbell {
                bar_radius,
                half_length,
                disc_radius,
                disc_half_thickness,
            } => {
                let c = half_length - disc_half_thickness;
                cylinder_sdf(0.0, bar_radius, half_length, p)
                    .min(cylinder_sdf(c, disc_radius, disc_half_thickness, p))
                    .min(cylinder_sdf(-c, disc_radius, disc_half_thickness, p))
            }
        }
    }

    /// Approximate inertia tensor about the centre of mass in the object frame (diagonal:
    /// Ixx, Iyy, Izz), for uniform density about the geometric centre. Only the inertial
    /// part of [`crate::grasp::object_wrench`] uses it.
    pub fn inertia_diagonal(&self) -> [f64; 3] {
        let m = self.mass;
        match self.shape {
            Shape::Box { half_extents: h } => [
                m / 3.0 * (h[1] * h[1] + h[2] * h[2]),
                m / 3.0 * (h[0] * h[0] + h[2] * h[2]),
                m / 3.0 * (h[0] * h[0] + h[1] * h[1]),
            ],
            Shape::Cylinder {
                radius,
                half_length,
            } => cylinder_inertia(m, radius, half_length, 0.0),
            Shape::Sphere { radius } => [0.4 * m * radius * radius; 3],
            Shape::Barbell {
                bar_radius,
                half_length,
                disc_radius,
                disc_half_thickness,
            } => {
                let v_bar = bar_radius * bar_radius * half_length;
                let v_disc = disc_radius * disc_radius * disc_half_thickness;
                let total = v_bar + 2.0 * v_disc;
                let m_bar = m * v_bar / total;
                let m_disc = m * v_disc / total;
                let c = half_length - disc_half_thickness;
                let b = cylinder_inertia(m_bar, bar_radius, half_length, 0.0);
                let d = cylinder_inertia(m_disc, disc_radius, disc_half_thickness, c);
                [b[0] + 2.0 * d[0], b[1] + 2.0 * d[1], b[2] + 2.0 * d[2]]
            }
        }
    }
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Inertia of a solid cylinder along x, centred at x = `cx`, about the origin's axes.
fn cylinder_inertia(m: f64, r: f64, h: f64, cx: f64) -> [f64; 3] {
    let across = m * (3.0 * r * r + 4.0 * h * h) / 12.0 + m * cx * cx;
    [0.5 * m * r * r, across, across]
}

/// Entry interval of the slab |p_k + t d_k| ≤ h along one axis: (t_in, t_out), or `None`
/// if the line is parallel to the slab and outside it. A parallel line inside gives ±∞.
fn slab(h: f64, p: f64, d: f64) -> Option<(f64, f64)> {
    if d.abs() < PARALLEL {
        if p.abs() > h {
            None
        } else {
            Some((f64::NEG_INFINITY, f64::INFINITY))
        }
    } else {
        let a = (-h - p) / d;
        let b = (h - p) / d;
        Some((a.min(b), a.max(b)))
    }
}

/// Slab-method entry into an axis-aligned box; the entered face's outward normal.
fn box_entry(h: [f64; 3], p: [f64; 3], d: [f64; 3]) -> Option<(f64, [f64; 3])> {
    let mut t_in = f64::NEG_INFINITY;
    let mut t_out = f64::INFINITY;
    let mut axis = 0;
    for k in 0..3 {
        let (a, b) = slab(h[k], p[k], d[k])?;
        if a > t_in {
            t_in = a;
            axis = k;
        }
        t_out = t_out.min(b);
    }
    if t_in > t_out || !t_in.is_finite() {
        return None;
    }
    let mut n = [0.0; 3];
    n[axis] = -d[axis].signum();
    Some((t_in, n))
}

/// Entry into the solid sphere of radius r at the origin. Computed from the point of the
/// line closest to the centre, which avoids the cancellation of the textbook quadratic
/// when the line starts far away.
fn sphere_entry(r: f64, p: [f64; 3], d: [f64; 3]) -> Option<(f64, [f64; 3])> {
    let a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    if a == 0.0 {
        return None;
    }
    let tc = -(p[0] * d[0] + p[1] * d[1] + p[2] * d[2]) / a;
    let q = [p[0] + tc * d[0], p[1] + tc * d[1], p[2] + tc * d[2]];
    let h2 = r * r - (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
    if h2 < 0.0 {
        return None;
    }
    let t = tc - (h2 / a).sqrt();
    let e = [p[0] + t * d[0], p[1] + t * d[1], p[2] + t * d[2]];
    let l = norm(e);
    Some((t, [e[0] / l, e[1] / l, e[2] / l]))
}

/// Entry into the solid cylinder along x of radius r, centred at x = cx, half-length h.
fn cylinder_entry(cx: f64, r: f64, h: f64, p: [f64; 3], d: [f64; 3]) -> Option<(f64, [f64; 3])> {
    // The infinite cylinder y² + z² ≤ r², from the point closest to its axis (stable).
    let a = d[1] * d[1] + d[2] * d[2];
    let (s_in, s_out) = if a < PARALLEL * PARALLEL {
        if p[1] * p[1] + p[2] * p[2] > r * r {
            return None;
        }
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        let tc = -(p[1] * d[1] + p[2] * d[2]) / a;
        let (qy, qz) = (p[1] + tc * d[1], p[2] + tc * d[2]);
        let h2 = r * r - (qy * qy + qz * qz);
        if h2 < 0.0 {
            return None;
        }
        let half = (h2 / a).sqrt();
        (tc - half, tc + half)
    };
    let (x_in, x_out) = slab(h, p[0] - cx, d[0])?;
    let t_in = s_in.max(x_in);
    if t_in > s_out.min(x_out) || !t_in.is_finite() {
        return None;
    }
    if x_in >= s_in {
        Some((t_in, [-d[0].signum(), 0.0, 0.0]))
    } else {
        let y = p[1] + t_in * d[1];
        let z = p[2] + t_in * d[2];
        let l = (y * y + z * z).sqrt();
        Some((t_in, [0.0, y / l, z / l]))
    }
}

fn box_sdf(h: [f64; 3], p: [f64; 3]) -> f64 {
    let q = [p[0].abs() - h[0], p[1].abs() - h[1], p[2].abs() - h[2]];
    let outside = norm([q[0].max(0.0), q[1].max(0.0), q[2].max(0.0)]);
    outside + q[0].max(q[1]).max(q[2]).min(0.0)
}

fn cylinder_sdf(cx: f64, r: f64, h: f64, p: [f64; 3]) -> f64 {
    let dx = (p[0] - cx).abs() - h;
    let dr = (p[1] * p[1] + p[2] * p[2]).sqrt() - r;
    let outside = (dx.max(0.0).powi(2) + dr.max(0.0).powi(2)).sqrt();
    outside + dx.max(dr).min(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_entry_finds_the_near_face() {
        let b = Object::box_([0.2, 0.1, 0.1], 1.0);
        let h = b.entry([0.0, -1.0, 0.0], [0.0, 1.0, 0.0]).unwrap();
        assert!((h.point[1] + 0.05).abs() < 1e-15);
        assert_eq!(h.outward_normal, [0.0, -1.0, 0.0]);
        assert!(b.entry([0.0, -1.0, 0.2], [0.0, 1.0, 0.0]).is_none());
    }

    #[test]
    fn cylinder_entry_hits_side_and_cap() {
        let c = Object::cylinder(0.02, 0.3, 1.0);
        let side = c.entry([0.0, 0.0, 1.0], [0.0, 0.0, -1.0]).unwrap();
        assert!((side.point[2] - 0.02).abs() < 1e-15);
        assert_eq!(side.outward_normal, [0.0, 0.0, 1.0]);
        let cap = c.entry([-1.0, 0.0, 0.01], [1.0, 0.0, 0.0]).unwrap();
        assert!((cap.point[0] + 0.15).abs() < 1e-15);
        assert_eq!(cap.outward_normal, [-1.0, 0.0, 0.0]);
    }

    #[test]
    fn barbell_entry_prefers_the_disc_in_front() {
        let b = Object::barbell(0.015, 0.5, 0.06, 0.03, 5.0);
        // Along x from the left: the left disc's outer face.
        let h = b.entry([-1.0, 0.0, 0.04], [1.0, 0.0, 0.0]).unwrap();
        assert!((h.point[0] + 0.25).abs() < 1e-15);
        // Down onto the middle of the bar.
        let h = b.entry([0.0, 0.0, 1.0], [0.0, 0.0, -1.0]).unwrap();
        assert!((h.point[2] - 0.015).abs() < 1e-15);
        // Down onto a disc.
        let h = b.entry([0.24, 0.0, 1.0], [0.0, 0.0, -1.0]).unwrap();
        assert!((h.point[2] - 0.06).abs() < 1e-15);
    }
}
