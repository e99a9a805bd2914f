//! The conic form of each objective, for the primal–dual method.

use crate::solver::objective::{MaxForce, MaxNormal, SumForce, SumSquares};

/// An objective's cones.
pub(crate) trait Conic {}

impl Conic for MaxForce {}
impl Conic for MaxNormal {}
impl Conic for SumForce {}
impl Conic for SumSquares {}
