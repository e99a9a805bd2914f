//! Problem description: contacts, wrench, objective — plain data in the user's frame and units.
//!
//! Conventions follow `docs/problem-format.md`: positions in the global frame, normals
//! pointing into the object, the wrench is the external wrench on the object (force, then torque
//! about the global origin), and each contact force is expressed in its local frame
//! (tangent x, tangent y = normal × x, normal z), with a fourth component τ (torque about the
//! normal) for soft contacts.

use std::fmt;

/// One contact point between hand and object.
#[derive(Clone, Debug, PartialEq)]
pub struct Contact {
    /// Contact point p in the global frame.
    pub position: [f64; 3],
    /// Surface normal pointing into the object; need not be unit length, must not be zero.
    pub normal: [f64; 3],
    /// Optional local x axis, projected onto the plane orthogonal to the normal.
    pub tangent: Option<[f64; 3]>,
    /// Coulomb friction coefficient μ > 0.
    pub mu: f64,
    /// Soft contact (elliptic model): γ > 0 in metres, |τ| ≤ γ f_z without tangential force.
    pub torsion: Option<f64>,
    /// Upper bound on the normal force f_z (actuator limit).
    pub max_normal: Option<f64>,
    /// Lower bound on the normal force f_z (keep-in-contact).
    pub min_normal: Option<f64>,
}

impl Contact {
    /// A point contact with friction coefficient `mu` and no optional fields.
    pub fn point(position: [f64; 3], normal: [f64; 3], mu: f64) -> Self {
        Self {
            position,
            normal,
            tangent: None,
            mu,
            torsion: None,
            max_normal: None,
            min_normal: None,
        }
    }

    /// A soft contact (elliptic model) with torsional coefficient `torsion` (γ, metres).
    pub fn soft(position: [f64; 3], normal: [f64; 3], mu: f64, torsion: f64) -> Self {
        Self {
            torsion: Some(torsion),
            ..Self::point(position, normal, mu)
        }
    }

    /// Whether this contact can transmit a torque about its normal.
    pub fn is_soft(&self) -> bool {
        self.torsion.is_some()
    }

    /// Number of force components in the local frame: 3 (point) or 4 (soft).
    pub fn dim(&self) -> usize {
        if self.is_soft() { 4 } else { 3 }
    }
}

/// What the optimizer minimises; ‖f_i‖ is the Euclidean norm of the whole local force vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Objective {
    /// max_i ‖f_i‖ (the paper's FOP).
    #[default]
    MaxForce,
    /// Σ_i ‖f_i‖.
    SumForce,
    /// Σ_i ‖f_i‖².
    SumSquares,
    /// max_i f_z,i.
    MaxNormal,
}

impl Objective {
    /// The name used in problem files (`max_force`, `sum_force`, `sum_squares`, `max_normal`).
    pub fn name(self) -> &'static str {
        match self {
            Objective::MaxForce => "max_force",
            Objective::SumForce => "sum_force",
            Objective::SumSquares => "sum_squares",
            Objective::MaxNormal => "max_normal",
        }
    }

    /// Parses a problem-file objective name.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "max_force" => Some(Objective::MaxForce),
            "sum_force" => Some(Objective::SumForce),
            "sum_squares" => Some(Objective::SumSquares),
            "max_normal" => Some(Objective::MaxNormal),
            _ => None,
        }
    }

    /// All objectives, in file-format order.
    pub const ALL: [Objective; 4] = [
        Objective::MaxForce,
        Objective::SumForce,
        Objective::SumSquares,
        Objective::MaxNormal,
    ];
}

impl fmt::Display for Objective {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A force optimization problem.
#[derive(Debug, PartialEq, Default)]
pub struct Problem {
    /// The contacts; at least one.
    pub contacts: Vec<Contact>,
    /// External wrench on the object (f_x, f_y, f_z, τ_x, τ_y, τ_z), torque about the origin.
    pub wrench: [f64; 6],
    /// What to minimise.
    pub objective: Objective,
}

impl Clone for Problem {
    fn clone(&self) -> Self {
        Self {
            contacts: self.contacts.clone(),
            wrench: self.wrench,
            objective: self.objective,
        }
    }

    /// Reuses the contacts' buffer (the batch solver refills one problem per worker).
    fn clone_from(&mut self, source: &Self) {
        self.contacts.clone_from(&source.contacts);
        self.wrench = source.wrench;
        self.objective = source.objective;
    }
}

/// Which field of the input is wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// `contacts` as a whole.
    Contacts,
    /// `contacts[i].position`.
    Position,
    /// `contacts[i].normal`.
    Normal,
    /// `contacts[i].tangent`.
    Tangent,
    /// `contacts[i].mu`.
    Mu,
    /// `contacts[i].torsion`.
    Torsion,
    /// `contacts[i].max_normal`.
    MaxNormal,
    /// `contacts[i].min_normal`.
    MinNormal,
    /// `wrench`.
    Wrench,
    /// A solver setting.
    Setting,
}

impl Field {
    /// The field's name in the problem format.
    pub fn name(self) -> &'static str {
        match self {
            Field::Contacts => "contacts",
            Field::Position => "position",
            Field::Normal => "normal",
            Field::Tangent => "tangent",
            Field::Mu => "mu",
            Field::Torsion => "torsion",
            Field::MaxNormal => "max_normal",
            Field::MinNormal => "min_normal",
            Field::Wrench => "wrench",
            Field::Setting => "settings",
        }
    }
}

/// Invalid input, rejected before any solve. Names the contact (if any) and the field.
#[derive(Clone, Debug, PartialEq)]
pub struct SetupError {
    /// Index of the offending contact, if the error is about one contact.
    pub contact: Option<usize>,
    /// The offending field.
    pub field: Field,
    /// What is wrong with it.
    pub reason: &'static str,
}

impl SetupError {
    pub(crate) fn contact(index: usize, field: Field, reason: &'static str) -> Self {
        Self {
            contact: Some(index),
            field,
            reason,
        }
    }

    pub(crate) fn global(field: Field, reason: &'static str) -> Self {
        Self {
            contact: None,
            field,
            reason,
        }
    }
}

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.contact {
            Some(i) => write!(f, "contacts[{i}].{}: {}", self.field.name(), self.reason),
            None => write!(f, "{}: {}", self.field.name(), self.reason),
        }
    }
}

impl std::error::Error for SetupError {}

/// Largest magnitude accepted for any input number; beyond it products overflow long before
/// any answer could mean anything.
pub(crate) const MAX_MAGNITUDE: f64 = 1e15;

fn check_vec(v: &[f64], i: Option<usize>, field: Field) -> Result<(), SetupError> {
    let err = |reason| SetupError {
        contact: i,
        field,
        reason,
    };
    if v.iter().any(|x| !x.is_finite()) {
        return Err(err("must be finite (no NaN or infinity)"));
    }
    if v.iter().any(|x| x.abs() > MAX_MAGNITUDE) {
        return Err(err("magnitude above 1e15 is outside any meaningful scale"));
    }
    Ok(())
}

/// Checks one contact's fields; the frame itself is validated when it is built.
pub(crate) fn validate_contact(i: usize, c: &Contact) -> Result<(), SetupError> {
    check_vec(&c.position, Some(i), Field::Position)?;
    check_vec(&c.normal, Some(i), Field::Normal)?;
    let n2: f64 = c.normal.iter().map(|x| x * x).sum();
    if n2.sqrt() <= 1e-12 * (1.0 + c.normal.iter().fold(0.0f64, |m, x| m.max(x.abs()))) || n2 == 0.0
    {
        return Err(SetupError::contact(i, Field::Normal, "must not be zero"));
    }
    if let Some(t) = &c.tangent {
        check_vec(t, Some(i), Field::Tangent)?;
    }
    let positive = |x: f64, field, what| -> Result<(), SetupError> {
        if !x.is_finite() {
            Err(SetupError::contact(
                i,
                field,
                "must be finite (no NaN or infinity)",
            ))
        } else if x <= 0.0 {
            Err(SetupError::contact(i, field, what))
        } else if x > MAX_MAGNITUDE {
            Err(SetupError::contact(
                i,
                field,
                "magnitude above 1e15 is outside any meaningful scale",
            ))
        } else {
            Ok(())
        }
    };
    positive(c.mu, Field::Mu, "must be positive")?;
    if let Some(g) = c.torsion {
        positive(g, Field::Torsion, "must be positive")?;
    }
    if let Some(m) = c.max_normal {
        positive(m, Field::MaxNormal, "must be positive")?;
    }
    if let Some(m) = c.min_normal {
        if !m.is_finite() {
            return Err(SetupError::contact(
                i,
                Field::MinNormal,
                "must be finite (no NaN or infinity)",
            ));
        }
        if m < 0.0 {
            return Err(SetupError::contact(
                i,
                Field::MinNormal,
                "must not be negative",
            ));
        }
        if m > MAX_MAGNITUDE {
            return Err(SetupError::contact(
                i,
                Field::MinNormal,
                "magnitude above 1e15 is outside any meaningful scale",
            ));
        }
        if let Some(hi) = c.max_normal
            && m >= hi
        {
            return Err(SetupError::contact(
                i,
                Field::MinNormal,
                "must be less than max_normal (equal bounds leave no interior)",
            ));
        }
    }
    Ok(())
}

/// Checks a wrench.
pub(crate) fn validate_wrench(w: &[f64; 6]) -> Result<(), SetupError> {
    check_vec(w, None, Field::Wrench)
}
