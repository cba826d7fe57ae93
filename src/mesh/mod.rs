//! Closed triangle meshes as CSG leaves.
//!
//! A mesh file (STL, OFF, OBJ) or an OpenSCAD `polyhedron` is read into a
//! [`PolygonSoup`] ([`read`]), its polygons are triangulated in their own
//! planes ([`triangulate`]), the result is checked to bound a solid
//! ([`topology`]), and [`trimesh::TriMesh`] answers rays with every span.
//!
//! # Which meshes are solids
//! A mesh is accepted when every edge is used as often in one direction as
//! in the other (it is closed) and by exactly two faces (it is manifold).
//! Open edges and neighbouring faces that disagree in orientation are always
//! errors, naming the edges. Edges shared by four or more faces (two cubes
//! touching along an edge) are errors too, unless the mesh is accepted with
//! `allow_non_manifold`: with balanced edges the winding number is still
//! defined everywhere off the surface, and the solid is where it is not
//! zero. A mesh turned inside out as a whole (negative signed volume, as
//! OpenSCAD's clockwise `polyhedron` faces give) is turned outward.
//!
//! The steps are [`read::read_mesh_file`] (or one of the `parse_*`
//! functions), [`triangulate::triangulate`], [`topology::check`] and
//! [`topology::require_solid`] (all in [`from_soup`] and [`load_file`]);
//! each error names the file and the line and column of the face or token
//! at fault.

use std::path::Path;

use glam::DVec3;

use crate::error::{Error, SourcePos};
use crate::mesh::trimesh::TriMesh;

pub mod read;
pub mod topology;
pub mod triangulate;
pub mod trimesh;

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

/// Triangulates, checks and builds the mesh of `soup`, read from `source`.
///
/// # Errors
/// A polygon that cannot be triangulated, an open or misoriented mesh, a
/// non-manifold one unless `allow_non_manifold`, or one enclosing no volume.
pub fn from_soup(soup: &PolygonSoup, allow_non_manifold: bool, source: &str) -> Result<TriMesh, Error> {
    let t = triangulate::triangulate(soup, source)?;
    let check = topology::check(&t);
    topology::require_solid(&t, &check, allow_non_manifold, soup, source)?;
    let pos = soup.faces.first().map(|f| f.pos).unwrap_or_default();
    TriMesh::new(t.vertices, t.tris, t.face_of).map_err(|e| Error::at(source, pos, e.0))
}

/// Reads a mesh file (STL, OFF or OBJ, by extension) and builds its mesh.
///
/// # Errors
/// If the path is not a readable regular file, or as [`read::read_mesh_file`]
/// and [`from_soup`].
pub fn load_file(path: &Path, allow_non_manifold: bool) -> Result<TriMesh, Error> {
    let meta = std::fs::metadata(path).map_err(|source| Error::Io { path: path.to_owned(), source })?;
    if !meta.is_file() {
        return Err(Error::Usage(format!("{}: not a regular file", path.display())));
    }
    let soup = read::read_mesh_file(path)?;
    from_soup(&soup, allow_non_manifold, &path.display().to_string())
}
