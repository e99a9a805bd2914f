//! Hands: a set of fingers (and a palm), each closing along a line until it touches.
//!
//! Hand frame convention (shared by all presets): the origin is the grasp centre (place it
//! at the part of the object to be held); +z is the approach direction, the palm sits on the
//! −z side and pushes along +z; the thumb pushes along +y, the opposing fingers along −y,
//! tilted slightly towards the palm so they press the object into it; fingers are spread
//! along x. A finger is a line in the hand frame: it slides along its direction until it
//! first touches the object, and that surface point is its contact. This makes the contacts
//! a cheap, deterministic function of the hand pose (what contact search by hill climbing
//! over the pose needs).

/// One finger (or the palm): the line it closes along, in the hand frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Finger {
    /// A label for reports (`thumb`, `index`, `palm`, …).
    pub name: String,
    /// A point on the closing line (hand frame). Only the line matters, not where on it.
    pub origin: [f64; 3],
    /// The direction the finger pushes (hand frame; need not be unit length, not zero).
    pub direction: [f64; 3],
}

impl Finger {
    /// A finger closing along `direction` through `origin`.
    pub fn new(name: &str, origin: [f64; 3], direction: [f64; 3]) -> Self {
        Self {
            name: name.to_string(),
            origin,
            direction,
        }
    }
}

/// A hand: its fingers and the contact model of their pads.
#[derive(Clone, Debug, PartialEq)]
pub struct Hand {
    /// A label (`parallel_jaw`, `three_finger_palm`, `four_finger_palm`, or your own).
    pub name: String,
    /// The fingers, palm included; contacts come out in this order.
    pub fingers: Vec<Finger>,
    /// Coulomb friction coefficient of every pad.
    pub mu: f64,
    /// Torsional coefficient γ (metres) for soft pads; `None` for point contacts.
    pub torsion: Option<f64>,
    /// Actuator limit on each normal force, if any.
    pub max_normal: Option<f64>,
}

/// Default distance between neighbouring fingers along the hand's x axis (metres).
pub const FINGER_SPREAD: f64 = 0.03;
/// Default tilt of the fingers towards the palm (radians, 15°).
pub const FINGER_TILT: f64 = 15.0 * std::f64::consts::PI / 180.0;
/// Friction coefficient of the presets: the paper's μ = 0.5.
pub const DEFAULT_MU: f64 = 0.5;
/// Torsional coefficient of the parallel-jaw pads (metres): a 1 cm soft patch.
pub const JAW_TORSION: f64 = 0.01;

impl Hand {
    /// A parallel-jaw gripper: two soft pads (γ = [`JAW_TORSION`]) closing along ±y
    /// through the grasp centre. With point pads two contacts could not resist a torque
    /// about the line joining them, so the preset uses soft pads; set `torsion = None`
    /// to study that.
    pub fn parallel_jaw() -> Self {
        Self {
            name: "parallel_jaw".to_string(),
            fingers: vec![
                Finger::new("left_jaw", [0.0; 3], [0.0, 1.0, 0.0]),
                Finger::new("right_jaw", [0.0; 3], [0.0, -1.0, 0.0]),
            ],
            mu: DEFAULT_MU,
            torsion: Some(JAW_TORSION),
            max_normal: None,
        }
    }

    /// Three fingers and a palm (M = 4, point contacts): a thumb pushing +y at x = 0
    /// opposing two fingers at x = ±[`FINGER_SPREAD`]/2, and the palm pushing +z.
    pub fn three_finger_palm() -> Self {
        let s = FINGER_SPREAD / 2.0;
        Self {
            name: "three_finger_palm".to_string(),
            fingers: vec![
                thumb(),
                opposing("index", -s),
                opposing("middle", s),
                palm(),
            ],
            mu: DEFAULT_MU,
            torsion: None,
            max_normal: None,
        }
    }

    /// Four fingers and a palm (M = 5, point contacts), the hand of the paper's 10⁴-FOP
    /// experiment: a thumb pushing +y at x = 0 opposing three fingers at
    /// x = −[`FINGER_SPREAD`], 0, +[`FINGER_SPREAD`], and the palm pushing +z.
    pub fn four_finger_palm() -> Self {
        let s = FINGER_SPREAD;
        Self {
            name: "four_finger_palm".to_string(),
            fingers: vec![
                thumb(),
                opposing("index", -s),
                opposing("middle", 0.0),
                opposing("ring", s),
                palm(),
            ],
            mu: DEFAULT_MU,
            torsion: None,
            max_normal: None,
        }
    }

    /// The preset with this name (`parallel_jaw`, `three_finger_palm`, `four_finger_palm`).
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "parallel_jaw" => Some(Self::parallel_jaw()),
            "three_finger_palm" => Some(Self::three_finger_palm()),
            "four_finger_palm" => Some(Self::four_finger_palm()),
            _ => None,
        }
    }

    /// The same hand with friction coefficient `mu`.
    pub fn with_mu(mut self, mu: f64) -> Self {
        self.mu = mu;
        self
    }

    /// The same hand with soft pads of torsional coefficient γ (`None`: point contacts).
    pub fn with_torsion(mut self, torsion: Option<f64>) -> Self {
        self.torsion = torsion;
        self
    }

    /// The same hand with an actuator limit on each normal force.
    pub fn with_max_normal(mut self, max_normal: Option<f64>) -> Self {
        self.max_normal = max_normal;
        self
    }
}

fn thumb() -> Finger {
    let (s, c) = FINGER_TILT.sin_cos();
    Finger::new("thumb", [0.0; 3], [0.0, c, -s])
}

fn opposing(name: &str, x: f64) -> Finger {
    let (s, c) = FINGER_TILT.sin_cos();
    Finger::new(name, [x, 0.0, 0.0], [0.0, -c, -s])
}

fn palm() -> Finger {
    Finger::new("palm", [0.0; 3], [0.0, 0.0, 1.0])
}
