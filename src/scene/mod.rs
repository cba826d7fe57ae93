//! Readers for model files: the RON DSL and the CSG subset of OpenSCAD.

pub mod ron;
pub mod scad;
