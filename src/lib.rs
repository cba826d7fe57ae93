//! raycsg: an exact constructive-solid-geometry kernel and ray tracer.
#![warn(missing_docs)]

pub mod aabb;
pub mod error;
pub mod model;
pub mod ray;
pub mod scene;
pub mod tol;
pub mod transform;
