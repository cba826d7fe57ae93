//! Triangulating a [`PolygonSoup`]: each polygon is cut into triangles in
//! its own plane, keeping its orientation.
//!
//! First the soup's vertices are welded (bitwise-identical positions become
//! one vertex), so that faces written with repeated points share indices.
//! Consecutive repeats within a face are dropped, and a face left with
//! fewer than three vertices encloses nothing and is dropped too.
//! Triangles pass through. A larger polygon, convex or not, is projected
//! onto the plane of its Newell normal and triangulated by a constrained
//! Delaunay triangulation ([`spade`]) whose constraints are the polygon's
//! edges; the triangles whose centroid the polygon winds around are kept.
//! A simple n-gon gives n − 2 triangles, wound like the polygon.
//!
//! ```
//! use glam::DVec3;
//! use raycsg::mesh::triangulate::triangulate;
//! use raycsg::mesh::{Face, PolygonSoup};
//!
//! // An L-shaped hexagon in the plane z = 0.
//! let corners = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 2.0), (0.0, 2.0)];
//! let soup = PolygonSoup {
//!     vertices: corners.iter().map(|&(x, y)| DVec3::new(x, y, 0.0)).collect(),
//!     faces: vec![Face { indices: (0..6).collect(), pos: Default::default() }],
//! };
//! let t = triangulate(&soup, "l.off")?;
//! assert_eq!(t.tris.len(), 4);
//! # Ok::<(), raycsg::error::Error>(())
//! ```

use glam::DVec3;
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};

use crate::error::Error;
use crate::mesh::PolygonSoup;
use crate::mesh::read::Welder;

/// Triangles over shared vertices, each remembering the soup face it came
/// from.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Triangles {
    /// Welded vertex positions.
    pub vertices: Vec<DVec3>,
    /// Triangles as indices into `vertices`, wound like their source face.
    pub tris: Vec<[u32; 3]>,
    /// `face_of[k]` is the index in [`PolygonSoup::faces`] of the face that
    /// triangle `k` came from.
    pub face_of: Vec<u32>,
}

/// Relative slack of the area check: the kept triangles' area must equal
/// the polygon's (shoelace) area within this fraction of it. Reason: both
/// are sums of products of projected coordinates, each rounded to a few
/// ulps; a polygon that folds over itself misses by a whole region, far
/// more than this.
const AREA_CHECK_REL: f64 = 1e-9;

/// Absolute slack of the area check, in ulps per polygon vertex, for
/// coordinates scaled to the unit box. Reason: a sliver polygon's area can
/// be below its rounding noise, which grows with the number of terms.
const AREA_CHECK_ULPS: f64 = 64.0;

/// A polygon's Newell normal (twice its vector area, for coordinates scaled
/// to the unit box) counts as zero below this many ulps per vertex. Reason:
/// each of its terms is a cross product rounded by a few ulps, so a smaller
/// normal has no reliable direction: the polygon is flat as far as f64 can
/// tell, and its triangles would be wound at random.
const NEWELL_ZERO_ULPS: f64 = 64.0;

/// Triangulates every face of `soup`.
///
/// # Errors
///
/// [`Error::At`] at a face's position, naming the face, when it has fewer
/// than three indices, an index out of range or a non-finite vertex, when
/// it has zero area (its Newell normal vanishes or all its points lie on a
/// line), or when it intersects or overlaps itself.
pub fn triangulate(soup: &PolygonSoup, source: &str) -> Result<Triangles, Error> {
    let mut welder = Welder::with_capacity(soup.vertices.len());
    let remap: Vec<u32> = soup.vertices.iter().map(|&p| welder.index(p)).collect();
    let vertices = welder.vertices;
    let mut out = Triangles { vertices, tris: Vec::new(), face_of: Vec::new() };
    // The welded loop, and the soup's own index at each place of it (for
    // messages, which should name what the file says).
    let mut ring = Vec::new();
    let mut names = Vec::new();
    for (f, face) in soup.faces.iter().enumerate() {
        let fail = |message: String| Error::at(source, face.pos, format!("face {f}: {message}"));
        if face.indices.len() < 3 {
            return Err(fail(format!("expected at least 3 vertices, found {}", face.indices.len())));
        }
        ring.clear();
        names.clear();
        for &i in &face.indices {
            let Some(&w) = remap.get(i as usize) else {
                return Err(fail(format!(
                    "vertex index {i} out of range: there are {} vertices",
                    soup.vertices.len()
                )));
            };
            if !out.vertices[w as usize].is_finite() {
                return Err(fail(format!("vertex {i} is not finite: {}", soup.vertices[i as usize])));
            }
            if ring.last() != Some(&w) {
                ring.push(w);
                names.push(i);
            }
        }
        while ring.len() > 1 && ring.first() == ring.last() {
            ring.pop();
            names.pop();
        }
        let face_index = f as u32;
        match ring.len() {
            0..=2 => {}
            3 => {
                out.tris.push([ring[0], ring[1], ring[2]]);
                out.face_of.push(face_index);
            }
            _ => {
                let tris = triangulate_polygon(&out.vertices, &ring, &names).map_err(fail)?;
                out.face_of.extend(std::iter::repeat_n(face_index, tris.len()));
                out.tris.extend(tris);
            }
        }
    }
    Ok(out)
}

/// Triangulates one polygon of four or more distinct consecutive vertices,
/// returning triangles wound like `ring`, or what is wrong with it (naming
/// vertices by `names`, the soup's indices for the places of `ring`).
fn triangulate_polygon(vertices: &[DVec3], ring: &[u32], names: &[u32]) -> Result<Vec<[u32; 3]>, String> {
    // Scale into the unit box around the polygon: the Newell sum and the
    // projected coordinates then neither overflow nor underflow.
    let pts: Vec<DVec3> = ring.iter().map(|&i| vertices[i as usize]).collect();
    let (lo, hi) = pts.iter().fold((pts[0], pts[0]), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    let centre = lo * 0.5 + hi * 0.5;
    let extent = (hi * 0.5 - lo * 0.5).max_element();
    if !(extent > 0.0) || !extent.is_finite() {
        return Err("has zero area (all its vertices coincide)".into());
    }
    let local: Vec<DVec3> = pts.iter().map(|&p| (p - centre) / extent).collect();
    let n = ring.len();
    let newell: DVec3 = (0..n).map(|k| local[k].cross(local[(k + 1) % n])).sum();
    // In the unit box each cross product is rounded by a few ulps.
    let noise = NEWELL_ZERO_ULPS * f64::EPSILON * n as f64;
    let Some(normal) = newell.try_normalize().filter(|_| newell.length() > noise) else {
        return Err("has zero area (its Newell normal vanishes)".into());
    };
    // u × v = normal, so the polygon projects counter-clockwise.
    let u = normal.any_orthonormal_vector();
    let v = normal.cross(u);
    let flat: Vec<Point2<f64>> =
        local.iter().map(|q| spade::mitigate_underflow(Point2::new(q.dot(u), q.dot(v)))).collect();

    let mut cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::new();
    let mut handles = Vec::with_capacity(n);
    // The place in `ring` of each spade vertex; spade merges points that
    // project to the same position, which this must notice.
    let mut place_of: Vec<usize> = Vec::with_capacity(n);
    for (k, &p) in flat.iter().enumerate() {
        let h = cdt.insert(p).map_err(|e| format!("vertex {} cannot be triangulated: {e:?}", names[k]))?;
        if h.index() == place_of.len() {
            place_of.push(k);
        } else if ring[place_of[h.index()]] != ring[k] {
            return Err(format!(
                "vertices {} and {} coincide in the face's plane (the face folds onto itself)",
                names[place_of[h.index()]],
                names[k]
            ));
        }
        handles.push(h);
    }
    if cdt.all_vertices_on_line() {
        return Err("has zero area (its vertices lie on one line)".into());
    }
    for k in 0..n {
        let (a, b) = (handles[k], handles[(k + 1) % n]);
        if a == b || cdt.exists_constraint(a, b) {
            continue;
        }
        if !cdt.can_add_constraint(a, b) {
            return Err(format!(
                "intersects itself: its edge from vertex {} to vertex {} crosses another of its edges",
                names[k],
                names[(k + 1) % n]
            ));
        }
        cdt.add_constraint(a, b);
    }

    let coord = |p: Point2<f64>| robust::Coord { x: p.x, y: p.y };
    let windings = region_windings(&cdt, &flat);
    let mut tris = Vec::with_capacity(n - 2);
    let mut kept_area = 0.0;
    for face in cdt.inner_faces() {
        match windings[face.fix().index()] {
            0 => continue,
            1 => {}
            w => return Err(format!("overlaps itself: it winds {w} times around part of its area")),
        }
        // Spade lists an inner face's vertices counter-clockwise, as the
        // polygon runs in this projection.
        let [h0, h1, h2] = face.vertices().map(|h| ring[place_of[h.fix().index()]]);
        tris.push([h0, h1, h2]);
        let [p0, p1, p2] = face.positions();
        kept_area += robust::orient2d(coord(p0), coord(p1), coord(p2)) / 2.0;
    }
    let area = shoelace(&flat);
    let slack = AREA_CHECK_REL * area.abs() + AREA_CHECK_ULPS * f64::EPSILON * n as f64;
    if tris.is_empty() || (kept_area - area).abs() > slack {
        return Err(format!(
            "overlaps or intersects itself: its triangles cover {kept_area:e} but it encloses {area:e} \
             (in units of its own size)"
        ));
    }
    Ok(tris)
}

/// The winding number of `ring` around each face of `cdt`, indexed by
/// face (the outer face's entry is unused).
///
/// Every edge of `ring` is a constraint, so the winding number is constant
/// on each region of faces joined across unconstrained edges: it is
/// computed once per region, at the centroid of the region's first face.
/// A convex polygon is one region inside and none outside; the cost grows
/// with the number of concave pockets times the number of vertices.
fn region_windings(cdt: &ConstrainedDelaunayTriangulation<Point2<f64>>, ring: &[Point2<f64>]) -> Vec<i32> {
    const UNSEEN: i32 = i32::MIN;
    let mut winding = vec![UNSEEN; cdt.num_all_faces()];
    let mut stack = Vec::new();
    for start in cdt.inner_faces() {
        if winding[start.fix().index()] != UNSEEN {
            continue;
        }
        let [p0, p1, p2] = start.positions();
        let centroid = Point2::new((p0.x + p1.x + p2.x) / 3.0, (p0.y + p1.y + p2.y) / 3.0);
        let w = winding_number(ring, centroid);
        winding[start.fix().index()] = w;
        stack.push(start);
        while let Some(face) = stack.pop() {
            for edge in face.adjacent_edges() {
                if edge.as_undirected().data().is_constraint_edge() {
                    continue;
                }
                if let Some(next) = edge.rev().face().as_inner()
                    && winding[next.fix().index()] == UNSEEN
                {
                    winding[next.fix().index()] = w;
                    stack.push(next);
                }
            }
        }
    }
    winding
}

/// The signed area of a closed 2-D polygon, positive counter-clockwise.
fn shoelace(ring: &[Point2<f64>]) -> f64 {
    let n = ring.len();
    (0..n).map(|k| ring[k].x * ring[(k + 1) % n].y - ring[(k + 1) % n].x * ring[k].y).sum::<f64>() / 2.0
}

/// How many times the closed polygon `ring` winds counter-clockwise around
/// `p` (Sunday's crossing rule, with exact orientation tests).
fn winding_number(ring: &[Point2<f64>], p: Point2<f64>) -> i32 {
    let c = |q: Point2<f64>| robust::Coord { x: q.x, y: q.y };
    let n = ring.len();
    let mut w = 0;
    for k in 0..n {
        let (a, b) = (ring[k], ring[(k + 1) % n]);
        if a.y <= p.y {
            if b.y > p.y && robust::orient2d(c(a), c(b), c(p)) > 0.0 {
                w += 1;
            }
        } else if b.y <= p.y && robust::orient2d(c(a), c(b), c(p)) < 0.0 {
            w -= 1;
        }
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::SourcePos;
    use crate::mesh::Face;

    fn soup(points: &[[f64; 3]], faces: &[&[u32]]) -> PolygonSoup {
        PolygonSoup {
            vertices: points.iter().map(|&p| DVec3::from_array(p)).collect(),
            faces: faces
                .iter()
                .enumerate()
                .map(|(k, f)| Face { indices: f.to_vec(), pos: SourcePos::new(k as u32 + 1, 1) })
                .collect(),
        }
    }

    fn message(r: Result<Triangles, Error>) -> (SourcePos, String) {
        match r {
            Err(Error::At { pos, message, .. }) => (pos, message),
            other => panic!("expected a located error, got {other:?}"),
        }
    }

    #[test]
    fn winding_number_of_a_square() {
        let sq: Vec<_> = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
            .iter()
            .map(|&(x, y)| Point2::new(x, y))
            .collect();
        assert_eq!(winding_number(&sq, Point2::new(0.5, 0.5)), 1);
        assert_eq!(winding_number(&sq, Point2::new(1.5, 0.5)), 0);
        let rev: Vec<_> = sq.iter().rev().copied().collect();
        assert_eq!(winding_number(&rev, Point2::new(0.5, 0.5)), -1);
        assert_eq!(shoelace(&sq), 1.0);
    }

    #[test]
    fn welding_and_repeats() {
        // Vertex 3 repeats vertex 0; face 1 has a consecutive repeat; face 2 collapses.
        let s = soup(
            &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-0.0, 0.0, 0.0]],
            &[&[0, 1, 2], &[3, 1, 1, 2, 2], &[0, 3, 1, 1]],
        );
        let t = triangulate(&s, "w").unwrap();
        assert_eq!(t.vertices.len(), 3);
        assert_eq!(t.tris, vec![[0, 1, 2], [0, 1, 2]]);
        assert_eq!(t.face_of, vec![0, 1]);
    }

    #[test]
    fn bow_tie_is_rejected() {
        // Lopsided, so that its Newell normal does not vanish.
        let s = soup(&[[0.0, 0.0, 0.0], [2.0, 2.0, 0.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[&[0, 1, 2, 3]]);
        let (pos, m) = message(triangulate(&s, "b"));
        assert_eq!(pos, SourcePos::new(1, 1));
        assert!(m.starts_with("face 0: intersects itself"), "{m}");
    }

    #[test]
    fn messages_name_the_soups_own_indices() {
        // Vertex 4 repeats vertex 0 and is welded to it, but the file said 4.
        let s = soup(
            &[[0.0, 0.0, 0.0], [2.0, 2.0, 0.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]],
            &[&[4, 1, 2, 3]],
        );
        let m = message(triangulate(&s, "n")).1;
        assert!(m.contains("from vertex 2 to vertex 3") || m.contains("from vertex 4 to vertex 1"), "{m}");
        assert!(!m.contains("vertex 0"), "{m}");
    }

    #[test]
    fn symmetric_bow_tie_has_no_area() {
        let s = soup(&[[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[&[0, 1, 2, 3]]);
        assert!(message(triangulate(&s, "b")).1.contains("Newell normal vanishes"));
    }

    #[test]
    fn collinear_quad_is_rejected() {
        let s = soup(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0]], &[&[0, 1, 2, 3]]);
        assert!(message(triangulate(&s, "c")).1.contains("zero area"));
    }

    #[test]
    fn double_loop_is_rejected() {
        // A square traced twice.
        let s = soup(
            &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
            &[&[0, 1, 2, 3, 0, 1, 2, 3]],
        );
        let m = message(triangulate(&s, "d")).1;
        assert!(m.contains("overlaps itself"), "{m}");
    }

    #[test]
    fn keyhole_polygon_with_a_bridge() {
        // A 3×3 square with a 1×1 hole, joined by a bridge edge walked both ways.
        let p = [
            [0.0, 0.0, 0.0],
            [3.0, 0.0, 0.0],
            [3.0, 3.0, 0.0],
            [0.0, 3.0, 0.0],
            [1.0, 1.0, 0.0],
            [1.0, 2.0, 0.0],
            [2.0, 2.0, 0.0],
            [2.0, 1.0, 0.0],
        ];
        let s = soup(&p, &[&[0, 1, 2, 3, 0, 4, 5, 6, 7, 4]]);
        let t = triangulate(&s, "k").unwrap();
        let area: f64 = t
            .tris
            .iter()
            .map(|&[a, b, c]| {
                let [a, b, c] = [a, b, c].map(|i| t.vertices[i as usize]);
                (b - a).cross(c - a).z / 2.0
            })
            .sum();
        assert_eq!(t.tris.len(), 8);
        assert!((area - 8.0).abs() < 1e-12, "{area}");
    }

    #[test]
    fn bad_indices_are_errors() {
        let s = soup(&[[0.0, 0.0, 0.0]], &[&[0, 1, 2]]);
        assert!(message(triangulate(&s, "i")).1.contains("vertex index 1 out of range"));
    }
}
