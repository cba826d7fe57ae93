//! Closed triangle meshes as CSG leaves.
//!
//! A mesh file (STL, OFF, OBJ) or an OpenSCAD `polyhedron` is read into a
//! [`PolygonSoup`] ([`read`]), its polygons are triangulated in their own
//! planes ([`triangulate`]), and the result is checked to bound a solid
//! ([`topology`]).
//!
//! The steps are [`read::read_mesh_file`] (or one of the `parse_*`
//! functions), [`triangulate::triangulate`], [`topology::check`] and
//! [`topology::require_solid`]; each error names the file and the line and
//! column of the face or token at fault.

use glam::DVec3;

use crate::error::SourcePos;

pub mod read;
pub mod topology;
pub mod triangulate;

/// Polygons over shared vertex positions, as read from a file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PolygonSoup {
    /// Vertex positions.
    pub vertices: Vec<DVec3>,
    /// Faces: each a loop of indices into `vertices`, counter-clockwise
    /// seen from outside (or all clockwise: orientation is fixed globally
    /// later).
    pub faces: Vec<Face>,
}

/// One polygon of a [`PolygonSoup`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Face {
    /// Indices into [`PolygonSoup::vertices`], at least three.
    pub indices: Vec<u32>,
    /// Where the face was written (line 0 when the format has no lines,
    /// as binary STL).
    pub pos: SourcePos,
}
