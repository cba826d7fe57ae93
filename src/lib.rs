//! raycsg: an exact constructive-solid-geometry kernel and ray tracer.
#![warn(missing_docs)]

pub mod aabb;
pub mod bench;
pub mod cli;
pub mod csg;
pub mod error;
pub mod integrate;
pub mod load;
pub mod model;
pub mod query;
pub mod ray;
pub mod scene;
pub mod shape;
pub mod span;
pub mod tol;
pub mod transform;
