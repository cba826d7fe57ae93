//! raycsg: an exact constructive-solid-geometry kernel and ray tracer.
#![warn(missing_docs)]

pub mod aabb;
pub mod error;
pub mod model;
pub mod ray;
pub mod scene;
pub mod tol;
pub mod transform;
pub mod csg;
pub mod shape;
pub mod span;
pub mod integrate;
pub mod query;
pub mod load;
pub mod bench;
pub mod cli;
