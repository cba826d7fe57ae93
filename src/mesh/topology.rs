//! Checking that triangles bound a solid.
//!
//! A triangle mesh bounds a solid when every point off the surface has a
//! well-defined winding number, and that holds exactly when the mesh is
//! closed as a chain: for every undirected edge `{a, b}`, the triangles use
//! it as `a → b` as often as `b → a`. [`check`] counts directed edge uses
//! and sorts the faulty edges into three kinds:
//!
//! * **open**: used by one triangle, or unbalanced (a hole in the surface);
//! * **misoriented**: used by exactly two triangles in the same direction
//!   (two neighbouring faces disagree on which side is outside);
//! * **non-manifold**: balanced but used by more than two triangles (two
//!   cubes sharing an edge).
//!
//! [`require_solid`] turns the faults into an error that names the edges and
//! the faces using them.

use std::collections::HashMap;
use std::fmt::Write as _;

use crate::error::{Error, SourcePos};
use crate::mesh::PolygonSoup;
use crate::mesh::triangulate::Triangles;

/// The most faulty edges an error message lists before "and N more".
const MAX_LISTED_EDGES: usize = 8;

/// One faulty edge of a mesh.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct EdgeFault {
    /// The edge's first vertex, in the direction of its first use.
    pub a: u32,
    /// The edge's second vertex.
    pub b: u32,
    /// The soup faces whose triangles use the edge, in order of first use.
    pub faces: Vec<u32>,
}

/// The faulty edges of a mesh, each list in order of the edges' first use.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Check {
    /// Edges used once, or more often in one direction than the other.
    pub open: Vec<EdgeFault>,
    /// Balanced edges used by more than two triangles.
    pub non_manifold: Vec<EdgeFault>,
    /// Edges used by exactly two triangles, both in the same direction.
    pub misoriented: Vec<EdgeFault>,
}

impl Check {
    /// Whether the mesh is closed, consistently oriented and manifold.
    #[must_use]
    pub fn is_clean(&self) -> bool {
        self.open.is_empty() && self.non_manifold.is_empty() && self.misoriented.is_empty()
    }
}

/// How one undirected edge is used.
struct EdgeUse {
    first: (u32, u32),
    /// Uses from the smaller vertex to the larger, and back.
    up: u32,
    down: u32,
    faces: Vec<u32>,
}

/// Counts the directed uses of every edge of `t` and reports the faulty ones.
/// Edges from a vertex to itself (degenerate triangles) are not counted.
#[must_use]
pub fn check(t: &Triangles) -> Check {
    let mut order: Vec<(u32, u32)> = Vec::new();
    let mut uses: HashMap<(u32, u32), EdgeUse> = HashMap::with_capacity(t.tris.len() * 3 / 2);
    for (k, tri) in t.tris.iter().enumerate() {
        let face = t.face_of.get(k).copied().unwrap_or(k as u32);
        for e in 0..3 {
            let (a, b) = (tri[e], tri[(e + 1) % 3]);
            if a == b {
                continue;
            }
            let key = (a.min(b), a.max(b));
            let entry = uses.entry(key).or_insert_with(|| {
                order.push(key);
                EdgeUse { first: (a, b), up: 0, down: 0, faces: Vec::new() }
            });
            if a < b {
                entry.up += 1;
            } else {
                entry.down += 1;
            }
            if !entry.faces.contains(&face) {
                entry.faces.push(face);
            }
        }
    }
    let mut out = Check::default();
    for key in order {
        let Some(u) = uses.remove(&key) else { continue };
        let fault = || EdgeFault { a: u.first.0, b: u.first.1, faces: u.faces.clone() };
        if u.up + u.down == 2 && (u.up == 2 || u.down == 2) {
            out.misoriented.push(fault());
        } else if u.up != u.down {
            out.open.push(fault());
        } else if u.up + u.down > 2 {
            out.non_manifold.push(fault());
        }
    }
    out
}

/// Requires that `t` bounds a solid, given its [`check`].
///
/// Open and misoriented edges are always errors. Non-manifold edges are
/// errors unless `allow_non_manifold`: accepting them is sound because,
/// with every edge balanced, the surface is a closed chain and the winding
/// number of every point off it is well defined, so "inside" means a
/// nonzero winding number even where several sheets meet along an edge
/// (two cubes touching along an edge bound their union).
///
/// # Errors
///
/// [`Error::At`] when the mesh has no triangles, or at the position of a
/// face using the first faulty edge, with a message listing up to
/// eight faulty edges (indices into the welded [`Triangles::vertices`],
/// coordinates, and where each face using it was written) and how many
/// more there are.
pub fn require_solid(
    t: &Triangles,
    check: &Check,
    allow_non_manifold: bool,
    soup: &PolygonSoup,
    source: &str,
) -> Result<(), Error> {
    if t.tris.is_empty() {
        return Err(Error::at(
            source,
            SourcePos::default(),
            "expected a closed surface, found a mesh without triangles",
        ));
    }
    // Each kind with its faults and what it means.
    let mut groups: Vec<(&str, &[EdgeFault], &str)> = Vec::new();
    if !check.open.is_empty() {
        groups.push((
            "open",
            &check.open,
            "an open edge borders a hole: one triangle uses it, or more use it one way than the other",
        ));
    }
    if !check.misoriented.is_empty() {
        groups.push((
            "misoriented",
            &check.misoriented,
            "a misoriented edge is used twice in the same direction: its two faces disagree on which side is outside",
        ));
    }
    if !allow_non_manifold && !check.non_manifold.is_empty() {
        groups.push((
            "non-manifold",
            &check.non_manifold,
            "a non-manifold edge is used by more than two triangles (allowing non-manifold edges accepts it: the winding number stays well defined)",
        ));
    }
    let Some(first) = groups.first().and_then(|(_, g, _)| g.first()) else { return Ok(()) };
    let face_pos = |f: u32| soup.faces.get(f as usize).map(|face| face.pos).unwrap_or_default();
    let pos = first.faces.first().map(|&f| face_pos(f)).unwrap_or_default();
    let point = |i: u32| match t.vertices.get(i as usize) {
        Some(v) => format!("({}, {}, {})", v.x, v.y, v.z),
        None => "(no such vertex)".to_owned(),
    };
    let face = |f: u32| {
        let at = face_pos(f);
        if at.line == 0 { format!("face {f}") } else { format!("face {f} at {source}:{at}") }
    };

    let total: usize = groups.iter().map(|(_, g, _)| g.len()).sum();
    let mut message = format!(
        "expected a closed, consistently oriented surface, found {total} faulty edge{}:",
        if total == 1 { "" } else { "s" }
    );
    for (kind, fault) in
        groups.iter().flat_map(|(kind, g, _)| g.iter().map(move |f| (kind, f))).take(MAX_LISTED_EDGES)
    {
        let faces: Vec<String> = fault.faces.iter().map(|&f| face(f)).collect();
        let _ = write!(
            message,
            "\n  {kind} edge {}-{} from {} to {}, used by {}",
            fault.a,
            fault.b,
            point(fault.a),
            point(fault.b),
            faces.join(", ")
        );
    }
    if total > MAX_LISTED_EDGES {
        let _ = write!(message, "\n  and {} more", total - MAX_LISTED_EDGES);
    }
    for (_, _, meaning) in &groups {
        let _ = write!(message, "\n({meaning})");
    }
    Err(Error::at(source, pos, message))
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;

    fn tris(tris: &[[u32; 3]]) -> Triangles {
        let n = tris.iter().flatten().max().map_or(0, |&m| m + 1);
        Triangles {
            vertices: (0..n).map(|i| DVec3::splat(f64::from(i))).collect(),
            tris: tris.to_vec(),
            face_of: (0..tris.len() as u32).collect(),
        }
    }

    const TETRA: [[u32; 3]; 4] = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]];

    #[test]
    fn tetrahedron_is_clean() {
        assert!(check(&tris(&TETRA)).is_clean());
    }

    #[test]
    fn missing_face_opens_three_edges() {
        let c = check(&tris(&TETRA[..3]));
        let edges: Vec<_> = c.open.iter().map(|f| (f.a, f.b, f.faces.clone())).collect();
        assert_eq!(edges, vec![(0, 2, vec![0]), (3, 0, vec![1]), (2, 3, vec![2])]);
        assert!(c.misoriented.is_empty() && c.non_manifold.is_empty());
    }

    #[test]
    fn flipped_face_is_misoriented() {
        let mut t = TETRA;
        t[3] = [0, 2, 3];
        let c = check(&tris(&t));
        assert_eq!(c.misoriented.len(), 3);
        assert!(c.open.is_empty());
    }

    #[test]
    fn doubled_face_is_non_manifold() {
        // A tetrahedron plus a face used both ways: every edge of it stays balanced.
        let mut t = TETRA.to_vec();
        t.push([0, 1, 2]);
        t.push([0, 2, 1]);
        let c = check(&tris(&t));
        assert_eq!(c.non_manifold.len(), 3);
        assert!(c.open.is_empty() && c.misoriented.is_empty());
    }

    #[test]
    fn empty_mesh_is_not_a_solid() {
        let t = Triangles::default();
        let e = require_solid(&t, &check(&t), true, &PolygonSoup::default(), "e.stl").unwrap_err();
        assert!(e.to_string().contains("without triangles"), "{e}");
    }
}
