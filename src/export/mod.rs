//! Writers that turn a model or scene back into text for other programs:
//! [`scad`] writes the CSG subset of OpenSCAD that [`crate::scene::scad`]
//! reads back, [`pov`] writes POV-Ray 3.7 scene description language.
//!
//! Both walk the model with an explicit stack, so models nested hundreds of
//! thousands of levels deep export without recursion. Numbers are written
//! with Rust's shortest round-trip formatting, so every `f64` reads back
//! exactly.
//!
//! [`mesh`] writes a solid as a binary STL triangle mesh for 3D printing,
//! by dual contouring of its own ray spans.
//!
//! ```
//! use raycsg::csg::Solid;
//! use raycsg::export::scad::to_scad;
//! use raycsg::load::{Format, parse_model};
//!
//! let model = parse_model("a.scad", "translate([1, 0, 0]) sphere(r = 0.1);", Format::Scad)?;
//! let text = to_scad(&model);
//! assert!(text.contains("sphere(r = 0.1);"));
//! let back = Solid::build(&parse_model("b.scad", &text, Format::Scad)?)?;
//! assert_eq!(back.bounds(), Solid::build(&model)?.bounds());
//! # Ok::<(), raycsg::error::Error>(())
//! ```

use std::fmt;

use glam::DVec3;

pub mod mesh;
pub mod pov;
pub mod scad;

/// The deepest indentation written, in levels: deeper blocks are written at
/// this depth, so a 100 000-level model does not grow quadratically.
const MAX_INDENT: usize = 32;

/// Two spaces per level, up to [`MAX_INDENT`] levels.
fn indent(depth: usize) -> &'static str {
    const SPACES: &str = "                                                                ";
    &SPACES[..2 * depth.min(MAX_INDENT)]
}

/// An `f64` in the shortest form that parses back to the same value
/// (`1.0`, `0.1`, `1e-5`, `-2.5e20`), which both OpenSCAD and POV-Ray read.
#[derive(Clone, Copy)]
struct Num(f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}", self.0)
    }
}

/// A vector's three components, comma-separated.
struct Xyz(DVec3);

impl fmt::Display for Xyz {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}, {}, {}", Num(self.0.x), Num(self.0.y), Num(self.0.z))
    }
}

/// A name made safe for a one-line comment.
fn comment_text(s: &str) -> String {
    s.chars().map(|c| if c.is_control() { ' ' } else { c }).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_round_trip() {
        for x in [0.0, -0.0, 1.0, 0.1, 1e-5, -2.5e20, 1.0 / 3.0, f64::MIN_POSITIVE, f64::MAX] {
            let s = Num(x).to_string();
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
        }
    }

    #[test]
    fn indentation_is_capped() {
        assert_eq!(indent(1), "  ");
        assert_eq!(indent(100_000).len(), 2 * MAX_INDENT);
    }
}
