//! raycsg: an exact constructive-solid-geometry kernel.
//!
//! Solids are trees of analytic primitives (sphere, box, cylinder, cone)
//! under union, intersection, difference and affine transforms. Rays are
//! classified against the tree by interval algebra: each primitive returns
//! the whole span where the ray is inside it, and the booleans combine span
//! lists. Point classification, ray segments and volume are built on that.
//!
//! A tour: read a model, cast a ray, classify a point, measure the volume.
//!
//! ```
//! use glam::DVec3;
//! use raycsg::csg::Solid;
//! use raycsg::load::{Format, parse_model};
//! use raycsg::query::Class;
//! use raycsg::ray::Ray;
//!
//! // A 2×2×2 cube with a cylindrical hole through it, in OpenSCAD's syntax.
//! let text = "difference() { cube(2, center = true); cylinder(h = 3, r = 0.5, center = true); }";
//! let solid = Solid::build(&parse_model("doc.scad", text, Format::Scad)?)?;
//!
//! // Along x through the centre the ray crosses the wall, the hole, the wall.
//! let ray = Ray::new(DVec3::new(-5.0, 0.0, 0.0), DVec3::X);
//! let spans: Vec<(f64, f64)> = solid.segments(&ray).iter().map(|s| (s.t_in(), s.t_out())).collect();
//! assert_eq!(spans, vec![(4.0, 4.5), (5.5, 6.0)]);
//!
//! // The hole's wall faces into the hole: its normal is flipped.
//! let exit = solid.segments(&ray)[0].exit;
//! assert!((solid.normal(&ray, &exit) - DVec3::X).length() < 1e-12);
//!
//! assert_eq!(solid.classify(DVec3::new(0.8, 0.0, 0.0)), Class::In);
//! assert_eq!(solid.classify(DVec3::ZERO), Class::Out);
//! assert_eq!(solid.classify(DVec3::new(1.0, 0.3, 0.0)), Class::On);
//!
//! let v = solid.volume(1e-6);
//! let exact = 8.0 - std::f64::consts::PI * 0.25 * 2.0;
//! assert!((v.volume - exact).abs() <= v.error_bound);
//! # Ok::<(), raycsg::error::Error>(())
//! ```
#![warn(missing_docs)]
// `!(a > b)` is used on purpose: it is true for NaN, which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod aabb;
pub mod bench;
pub mod cli;
pub mod csg;
pub mod error;
pub mod export;
pub mod fuzzing;
pub mod integrate;
pub mod load;
pub mod mesh;
pub mod model;
pub mod query;
pub mod ray;
pub mod render;
pub mod rng;
pub mod scene;
pub mod shape;
pub mod span;
pub mod tol;
pub mod transform;
