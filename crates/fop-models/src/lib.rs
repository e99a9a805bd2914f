//! Grasp geometry and problem files for fop.

pub mod format;
