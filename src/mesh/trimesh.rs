//! A closed triangle mesh as a leaf: a bounding-volume hierarchy over its
//! triangles, and ray crossings counted exactly once.
//!
//! # Crossings
//! A ray is tested against each triangle with the watertight method of Woop,
//! Benthin and Wald (2013): the vertices are moved to the ray's origin and
//! sheared so that the ray runs along the third axis, and the ray crosses
//! the triangle where the three 2-D edge functions of the sheared triangle
//! have one sign. Two properties make every crossing count exactly once:
//!
//! * a shared vertex is sheared to the same numbers in every triangle, and
//!   the sign of each edge function is exact ([`robust::orient2d`]), so the
//!   two triangles on an edge see it from opposite sides, always;
//! * an edge function that is exactly zero (the ray meets an edge or a
//!   vertex) takes the sign it would have if the ray were moved by
//!   (ε, ε²) in the sheared plane (simulation of simplicity). Both triangles
//!   on the edge then agree where that moved ray is, so one of them takes
//!   the crossing and the other does not; at a vertex exactly one of the
//!   triangles around it does.
//!
//! Whether a crossing enters or leaves is the sign of the sheared
//! triangle's area, which is the facet's orientation seen along the ray.
//! Sorted along the ray, the crossings give the winding number, and the
//! ray is inside where it is not zero.

use glam::DVec3;
use smallvec::SmallVec;

use crate::aabb::Aabb;
use crate::error::GeomError;
use crate::tol::{COPLANAR_SIN, MESH_BOX_REL};

/// Triangles per BVH leaf.
const LEAF_TRIS: usize = 4;

/// A closed, consistently oriented triangle mesh, outward facing.
#[derive(Clone, Debug)]
pub struct TriMesh {
    vertices: Vec<DVec3>,
    /// In BVH order.
    tris: Vec<[u32; 3]>,
    /// For each triangle, the index of the face of the file it came from.
    face_of: Vec<u32>,
    nodes: Vec<Node>,
    /// For each triangle, the flat patch it belongs to (see [`TriMesh::patch`]).
    patch_of: Vec<u32>,
    bounds: Aabb,
    volume: f64,
}

/// A BVH node: an inner node's children are `first` and `first + 1`; a
/// leaf (count > 0) holds triangles `first .. first + count`.
#[derive(Clone, Copy, Debug)]
struct Node {
    bounds: Aabb,
    first: u32,
    count: u32,
}

/// Where a ray crosses the mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    /// The ray parameter.
    pub t: f64,
    /// Whether the ray enters the solid there (crosses the facet against
    /// its outward normal).
    pub enters: bool,
    /// The triangle crossed.
    pub tri: u32,
}

/// An interval where a ray is inside the mesh: entry and exit parameters
/// and the triangles crossed there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshSpan {
    /// Entry parameter.
    pub t0: f64,
    /// Triangle crossed on entry.
    pub tri0: u32,
    /// Exit parameter.
    pub t1: f64,
    /// Triangle crossed on exit.
    pub tri1: u32,
}

impl TriMesh {
    /// Builds the mesh from triangles over `vertices` that have been checked
    /// to be closed (see [`crate::mesh::topology`]); `face_of[k]` is the face
    /// of the file triangle k came from. A mesh whose signed volume is
    /// negative faces inwards as a whole and is turned outward.
    ///
    /// # Errors
    /// If there are no triangles, a coordinate is not finite, or the mesh
    /// encloses no volume.
    ///
    /// # Panics
    /// If an index is out of range or `face_of` is shorter than `tris`.
    pub fn new(vertices: Vec<DVec3>, mut tris: Vec<[u32; 3]>, face_of: Vec<u32>) -> Result<Self, GeomError> {
        assert!(face_of.len() >= tris.len(), "every triangle needs its face");
        // Keep only the vertices the triangles use (files may list others),
        // so that support points and bounds are the surface's.
        let mut remap = vec![u32::MAX; vertices.len()];
        let mut used = Vec::new();
        for t in &mut tris {
            for i in t.iter_mut() {
                let r = &mut remap[*i as usize];
                if *r == u32::MAX {
                    *r = used.len() as u32;
                    used.push(vertices[*i as usize]);
                }
                *i = *r;
            }
        }
        let vertices = used;
        if tris.is_empty() {
            return Err(GeomError("the mesh has no triangles".into()));
        }
        if let Some(v) = vertices.iter().find(|v| !v.is_finite()) {
            return Err(GeomError(format!("the mesh has a vertex that is not finite: {v}")));
        }
        let signed = signed_volume(&vertices, &tris);
        if !(signed.abs() > 0.0) {
            return Err(GeomError("the mesh encloses no volume".into()));
        }
        if signed < 0.0 {
            for t in &mut tris {
                t.swap(1, 2);
            }
        }
        let bounds = tris.iter().flatten().fold(Aabb::EMPTY, |b, &i| {
            let p = vertices[i as usize];
            b.union(&Aabb::new(p, p))
        });
        let mut mesh = Self {
            vertices,
            tris,
            face_of,
            nodes: Vec::new(),
            patch_of: Vec::new(),
            bounds,
            volume: signed.abs(),
        };
        mesh.build_bvh();
        mesh.find_patches();
        Ok(mesh)
    }

    /// The vertex positions.
    #[must_use]
    pub fn vertices(&self) -> &[DVec3] {
        &self.vertices
    }

    /// The triangles, outward facing (counter-clockwise seen from outside).
    #[must_use]
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.tris
    }

    /// The face of the file that triangle `tri` came from.
    #[must_use]
    pub fn face_of(&self, tri: u32) -> u32 {
        self.face_of[tri as usize]
    }

    /// The flat patch of triangle `tri`: triangles joined across edges into
    /// one plane (the two halves of a quad, say) share a patch. A ray's
    /// inside length changes smoothly while its crossings stay on the same
    /// patches, which the volume integration relies on.
    #[must_use]
    pub fn patch(&self, tri: u32) -> u32 {
        self.patch_of[tri as usize]
    }

    /// Joins edge-sharing triangles whose normals are parallel within
    /// [`COPLANAR_SIN`] into patches (union-find over the edges).
    fn find_patches(&mut self) {
        let n = self.tris.len();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn root(parent: &mut [u32], mut i: u32) -> u32 {
            while parent[i as usize] != i {
                let up = parent[parent[i as usize] as usize];
                parent[i as usize] = up;
                i = up;
            }
            i
        }
        let mut edges: std::collections::HashMap<(u32, u32), u32> = std::collections::HashMap::new();
        for (k, t) in self.tris.iter().enumerate() {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                let key = (a.min(b), a.max(b));
                let Some(&other) = edges.get(&key) else {
                    edges.insert(key, k as u32);
                    continue;
                };
                let (n1, n2) = (self.normal(k as u32), self.normal(other));
                let flat =
                    n1.dot(n2) > 0.0 && n1.cross(n2).length() <= COPLANAR_SIN * n1.length() * n2.length();
                if flat {
                    let (r1, r2) = (root(&mut parent, k as u32), root(&mut parent, other));
                    parent[r1.max(r2) as usize] = r1.min(r2);
                }
            }
        }
        self.patch_of = (0..n as u32).map(|i| root(&mut parent, i)).collect();
    }

    /// The bounding box of the vertices.
    #[must_use]
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// The enclosed volume (exact up to rounding, by the divergence theorem).
    #[must_use]
    pub fn volume(&self) -> f64 {
        self.volume
    }

    /// The outward normal of triangle `tri` (not normalized).
    #[must_use]
    pub fn normal(&self, tri: u32) -> DVec3 {
        let [a, b, c] = self.corners(tri);
        (b - a).cross(c - a)
    }

    /// A vertex farthest along `v`.
    #[must_use]
    pub fn support(&self, v: DVec3) -> DVec3 {
        self.vertices.iter().copied().max_by(|a, b| a.dot(v).total_cmp(&b.dot(v))).unwrap_or(DVec3::ZERO)
    }

    fn corners(&self, tri: u32) -> [DVec3; 3] {
        self.tris[tri as usize].map(|i| self.vertices[i as usize])
    }

    /// Median-split BVH over the triangle centroids, built without
    /// recursion; reorders the triangles into leaf order.
    fn build_bvh(&mut self) {
        let grow = MESH_BOX_REL * self.bounds.diagonal();
        let centroid = |t: &[u32; 3]| t.iter().map(|&i| self.vertices[i as usize]).sum::<DVec3>() / 3.0;
        let mut items: Vec<(DVec3, u32)> =
            self.tris.iter().enumerate().map(|(k, t)| (centroid(t), k as u32)).collect();
        let mut nodes = vec![Node { bounds: Aabb::EMPTY, first: 0, count: 0 }];
        // (node, range of `items`)
        let mut work = vec![(0usize, 0usize, items.len())];
        let mut order: Vec<u32> = Vec::with_capacity(items.len());
        while let Some((at, lo, hi)) = work.pop() {
            let slice = &mut items[lo..hi];
            let bounds = slice
                .iter()
                .flat_map(|&(_, k)| self.tris[k as usize])
                .fold(Aabb::EMPTY, |b, i| {
                    let p = self.vertices[i as usize];
                    b.union(&Aabb::new(p, p))
                })
                .inflate(grow);
            if slice.len() <= LEAF_TRIS {
                nodes[at] = Node { bounds, first: order.len() as u32, count: slice.len() as u32 };
                order.extend(slice.iter().map(|&(_, k)| k));
                continue;
            }
            let cb = slice.iter().fold(Aabb::EMPTY, |b, &(c, _)| b.union(&Aabb::new(c, c)));
            let ext = cb.max - cb.min;
            let axis = if ext.x >= ext.y && ext.x >= ext.z {
                0
            } else if ext.y >= ext.z {
                1
            } else {
                2
            };
            let mid = slice.len() / 2;
            slice.select_nth_unstable_by(mid, |a, b| a.0[axis].total_cmp(&b.0[axis]));
            let left = nodes.len();
            nodes.push(Node { bounds: Aabb::EMPTY, first: 0, count: 0 });
            nodes.push(Node { bounds: Aabb::EMPTY, first: 0, count: 0 });
            nodes[at] = Node { bounds, first: left as u32, count: 0 };
            work.push((left + 1, lo + mid, hi));
            work.push((left, lo, lo + mid));
        }
        self.tris = order.iter().map(|&k| self.tris[k as usize]).collect();
        self.face_of = order.iter().map(|&k| self.face_of[k as usize]).collect();
        self.nodes = nodes;
    }

    /// Appends every crossing of the line `o + t d` (any t) with the mesh,
    /// unsorted.
    pub fn crossings(&self, o: DVec3, d: DVec3, out: &mut impl Extend<Crossing>) {
        let Some(shear) = Shear::new(d) else { return };
        let inv = d.recip();
        self.walk(
            |b| line_meets(b, o, inv),
            |tri| {
                let [a, b, c] = self.corners(tri);
                if let Some((t, enters)) = shear.cross(a - o, b - o, c - o) {
                    out.extend([Crossing { t, enters, tri }]);
                }
            },
        );
    }

    /// Visits the BVH without recursion: a node's subtree is skipped when
    /// `enter` refuses its box, and `leaf` sees every triangle of the
    /// leaves reached, left child first.
    fn walk(&self, enter: impl Fn(&Aabb) -> bool, mut leaf: impl FnMut(u32)) {
        let mut stack: SmallVec<[u32; 64]> = SmallVec::new();
        stack.push(0);
        while let Some(i) = stack.pop() {
            let n = &self.nodes[i as usize];
            if !enter(&n.bounds) {
                continue;
            }
            if n.count == 0 {
                stack.push(n.first + 1);
                stack.push(n.first);
                continue;
            }
            (n.first..n.first + n.count).for_each(&mut leaf);
        }
    }

    /// The intervals where the line `o + t d` is inside the mesh (winding
    /// number not zero), sorted.
    pub fn spans(&self, o: DVec3, d: DVec3, out: &mut SmallVec<[MeshSpan; 4]>) {
        let mut xs: SmallVec<[Crossing; 16]> = SmallVec::new();
        self.crossings(o, d, &mut xs);
        // Entries before exits at equal t: touching pieces stay joined.
        xs.sort_unstable_by(|a, b| a.t.total_cmp(&b.t).then(b.enters.cmp(&a.enters)));
        let mut winding = 0i32;
        let mut open: Option<(f64, u32)> = None;
        for x in xs {
            winding += if x.enters { 1 } else { -1 };
            match open {
                None if winding != 0 => open = Some((x.t, x.tri)),
                Some((t0, tri0)) if winding == 0 => {
                    out.push(MeshSpan { t0, tri0, t1: x.t, tri1: x.tri });
                    open = None;
                }
                _ => {}
            }
        }
        debug_assert!(open.is_none(), "a closed mesh leaves every line it enters");
    }

    /// The distance from `p` to the nearest point of the surface.
    #[must_use]
    pub fn distance(&self, p: DVec3) -> f64 {
        let best = std::cell::Cell::new(f64::INFINITY);
        self.walk(
            |b| (b.min - p).max(p - b.max).max(DVec3::ZERO).length() < best.get(),
            |tri| {
                let [a, b, c] = self.corners(tri);
                best.set(best.get().min((closest_on_triangle(p, a, b, c) - p).length()));
            },
        );
        best.get()
    }
}

/// The signed volume of a triangle mesh, by the divergence theorem about
/// one of its own vertices (about the world origin, a mesh far from it
/// would lose every digit to cancellation).
fn signed_volume(v: &[DVec3], tris: &[[u32; 3]]) -> f64 {
    let r = tris.first().map_or(DVec3::ZERO, |t| v[t[0] as usize]);
    tris.iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| v[i as usize] - r);
            a.dot(b.cross(c))
        })
        .sum::<f64>()
        / 6.0
}

/// Whether the whole line `o + t d` meets the box (`inv` = 1 / d). Boxes
/// are grown by [`MESH_BOX_REL`], so a line that can cross a triangle inside
/// never lies exactly in a box's face plane, where 0 · ∞ would be NaN.
#[inline]
fn line_meets(b: &Aabb, o: DVec3, inv: DVec3) -> bool {
    let ta = (b.min - o) * inv;
    let tb = (b.max - o) * inv;
    ta.min(tb).max_element() <= ta.max(tb).min_element()
}

/// The shear that maps a ray direction onto the third axis.
#[derive(Clone, Copy, Debug)]
struct Shear {
    kx: usize,
    ky: usize,
    kz: usize,
    sx: f64,
    sy: f64,
    sz: f64,
}

impl Shear {
    fn new(d: DVec3) -> Option<Self> {
        let a = d.abs();
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        if !(a[kz] > 0.0) {
            return None;
        }
        let (mut kx, mut ky) = ((kz + 1) % 3, (kz + 2) % 3);
        // Keep the sheared frame right-handed, so that orientation is kept.
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        Some(Self { kx, ky, kz, sx: d[kx] / d[kz], sy: d[ky] / d[kz], sz: 1.0 / d[kz] })
    }

    /// A vertex relative to the ray origin, sheared: (x, y) in the plane
    /// across the ray, and the scaled distance along it.
    #[inline]
    fn apply(&self, p: DVec3) -> (f64, f64, f64) {
        (p[self.kx] - self.sx * p[self.kz], p[self.ky] - self.sy * p[self.kz], self.sz * p[self.kz])
    }

    /// Where the ray from the origin crosses triangle (a, b, c), given
    /// relative to the ray origin: the ray parameter and whether it enters.
    #[inline]
    fn cross(&self, a: DVec3, b: DVec3, c: DVec3) -> Option<(f64, bool)> {
        let (a, b, c) = (self.apply(a), self.apply(b), self.apply(c));
        let (u, su) = edge(c, b);
        let (v, sv) = edge(a, c);
        let (w, sw) = edge(b, a);
        if su == 0 || su != sv || sv != sw {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let t = (u * a.2 + v * b.2 + w * c.2) / det;
        // The ray runs along the sheared frame's +z. Positive edge values
        // put the origin left of c→b, b→a and a→c: (a, b, c) winds
        // clockwise seen from +z, so the facet's normal points against the
        // ray, which enters there.
        Some((t, su > 0))
    }
}

/// The edge function `p × q` of two sheared points (relative to the ray)
/// and its sign: exact, and when zero, the sign it takes with the ray moved
/// by (ε, ε²) (simulation of simplicity). The sign is 0 only when p and q
/// coincide in the plane, where the triangle covers no area.
#[inline]
fn edge(p: (f64, f64, f64), q: (f64, f64, f64)) -> (f64, i8) {
    let o = robust::Coord { x: 0.0, y: 0.0 };
    let value = robust::orient2d(robust::Coord { x: p.0, y: p.1 }, robust::Coord { x: q.0, y: q.1 }, o);
    let sign = |x: f64| -> i8 {
        if x > 0.0 {
            1
        } else if x < 0.0 {
            -1
        } else {
            0
        }
    };
    let s = sign(value);
    if s != 0 {
        return (value, s);
    }
    // d/dε of (p − δ) × (q − δ) at δ = (ε, ε²): (p.y − q.y), then (q.x − p.x).
    let s = if p.1 != q.1 { sign(p.1 - q.1) } else { sign(q.0 - p.0) };
    (0.0, s)
}

/// The point of triangle (a, b, c) closest to `p` (Ericson, Real-Time
/// Collision Detection, 5.1.5).
fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The box [lo, hi] as 12 outward triangles.
    fn cube(lo: DVec3, hi: DVec3) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let v: Vec<DVec3> = (0..8)
            .map(|i| {
                DVec3::new(
                    if i & 1 == 0 { lo.x } else { hi.x },
                    if i & 2 == 0 { lo.y } else { hi.y },
                    if i & 4 == 0 { lo.z } else { hi.z },
                )
            })
            .collect();
        // Quads counter-clockwise seen from outside.
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let tris = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        (v, tris)
    }

    fn mesh(v: Vec<DVec3>, t: Vec<[u32; 3]>) -> TriMesh {
        let n = t.len();
        TriMesh::new(v, t, (0..n as u32).collect()).expect("a closed mesh")
    }

    fn spans(m: &TriMesh, o: DVec3, d: DVec3) -> Vec<(f64, f64)> {
        let mut out = SmallVec::new();
        m.spans(o, d, &mut out);
        out.iter().map(|s| (s.t0, s.t1)).collect()
    }

    fn balance(m: &TriMesh, o: DVec3, d: DVec3) -> (usize, usize) {
        let mut xs: Vec<Crossing> = Vec::new();
        m.crossings(o, d, &mut xs);
        (xs.iter().filter(|x| x.enters).count(), xs.iter().filter(|x| !x.enters).count())
    }

    #[test]
    fn volume_and_orientation() {
        let (v, t) = cube(DVec3::ZERO, DVec3::new(1.0, 2.0, 3.0));
        assert_eq!(mesh(v.clone(), t.clone()).volume(), 6.0);
        // Inside out: turned outward, same spans.
        let flipped: Vec<[u32; 3]> = t.iter().map(|&[a, b, c]| [a, c, b]).collect();
        let m = mesh(v, flipped);
        assert_eq!(m.volume(), 6.0);
        assert_eq!(spans(&m, DVec3::new(-1.0, 0.5, 0.5), DVec3::X), vec![(1.0, 2.0)]);
        let n = m.normal(0);
        let c = m.corners(0).iter().sum::<DVec3>() / 3.0 - DVec3::new(0.5, 1.0, 1.5);
        assert!(n.dot(c) > 0.0, "normals face out");
    }

    #[test]
    fn far_from_the_origin_and_with_unused_vertices() {
        let far = DVec3::new(1e6, -2e6, 3e6);
        let (mut v, t) = cube(far, far + DVec3::new(1.0, 2.0, 3.0));
        v.push(DVec3::splat(1e9));
        let m = mesh(v, t);
        assert!((m.volume() - 6.0).abs() < 1e-6, "{}", m.volume());
        assert_eq!(m.vertices().len(), 8);
        assert_eq!(m.support(DVec3::ONE), far + DVec3::new(1.0, 2.0, 3.0));
        let n = m.normal(0);
        let c = m.corners(0).iter().sum::<DVec3>() / 3.0 - (far + DVec3::new(0.5, 1.0, 1.5));
        assert!(n.dot(c) > 0.0, "normals face out");
    }

    #[test]
    fn crossings_say_which_way_they_go() {
        let (v, t) = cube(DVec3::ZERO, DVec3::ONE);
        let m = mesh(v, t);
        for (o, d) in [
            (DVec3::new(-1.0, 0.3, 0.6), DVec3::X),
            (DVec3::new(2.0, 0.3, 0.6), DVec3::NEG_X),
            (DVec3::new(0.3, 0.6, -1.0), DVec3::Z),
            (DVec3::new(0.3, 0.6, 2.0), DVec3::NEG_Z),
            (DVec3::new(0.3, -1.0, 0.6), DVec3::new(0.1, 1.0, 0.2)),
        ] {
            let mut xs: Vec<Crossing> = Vec::new();
            m.crossings(o, d, &mut xs);
            xs.sort_by(|a, b| a.t.total_cmp(&b.t));
            assert_eq!(xs.iter().map(|x| x.enters).collect::<Vec<_>>(), vec![true, false], "o {o} d {d}");
            for x in &xs {
                assert_eq!(x.enters, m.normal(x.tri).dot(d) < 0.0, "entries cross against the normal");
            }
        }
    }

    /// Two cubes sharing a face (non-manifold edges): touching pieces stay
    /// joined, one span.
    #[test]
    fn touching_pieces_give_one_span() {
        let (mut v, mut t) = cube(DVec3::ZERO, DVec3::ONE);
        let (v2, t2) = cube(DVec3::X, DVec3::new(2.0, 1.0, 1.0));
        let base = v.len() as u32;
        v.extend(v2);
        t.extend(t2.iter().map(|tri| tri.map(|i| base + i)));
        let m = mesh(v, t);
        let s = spans(&m, DVec3::new(-1.0, 0.3, 0.6), DVec3::X);
        assert!(s.len() == 1 && (s[0].0 - 1.0).abs() < 1e-12 && (s[0].1 - 3.0).abs() < 1e-12, "{s:?}");
    }

    #[test]
    fn rays_through_vertices_and_edges_cross_once() {
        let (v, t) = cube(DVec3::ZERO, DVec3::ONE);
        let m = mesh(v, t);
        // Corner to corner, through two vertices.
        assert_eq!(spans(&m, DVec3::splat(-1.0), DVec3::ONE), vec![(1.0, 2.0)]);
        // Through two edges.
        assert_eq!(spans(&m, DVec3::new(-1.0, 0.3, -1.0), DVec3::new(1.0, 0.0, 1.0)), vec![(1.0, 2.0)]);
        // Through the diagonals that split the faces into triangles.
        assert_eq!(spans(&m, DVec3::new(0.5, 0.5, -2.0), DVec3::Z), vec![(2.0, 3.0)]);
        assert_eq!(spans(&m, DVec3::new(0.25, 0.25, 5.0), DVec3::NEG_Z), vec![(4.0, 5.0)]);
    }

    #[test]
    fn octahedron_apex() {
        let v = vec![DVec3::X, DVec3::NEG_X, DVec3::Y, DVec3::NEG_Y, DVec3::Z, DVec3::NEG_Z];
        let mut t = Vec::new();
        for (i, j) in [(0, 2), (2, 1), (1, 3), (3, 0)] {
            t.push([i, j, 4]);
            t.push([j, i, 5]);
        }
        let m = mesh(v, t);
        assert!((m.volume() - 4.0 / 3.0).abs() < 1e-15);
        assert_eq!(spans(&m, DVec3::new(0.0, 0.0, -3.0), DVec3::Z), vec![(2.0, 4.0)]);
        assert_eq!(spans(&m, DVec3::new(-3.0, 0.0, 0.0), DVec3::X), vec![(2.0, 4.0)]);
        // Along the edge from +y to +x (t = 1 to 2): the ray moved by (ε, ε²)
        // runs either just inside or just outside, never half of each.
        let (o, d) = (DVec3::new(-1.0, 2.0, 0.0), DVec3::new(1.0, -1.0, 0.0));
        let s = spans(&m, o, d);
        assert!(s.is_empty() || s == vec![(1.0, 2.0)], "{s:?}");
        let (ins, outs) = balance(&m, o, d);
        assert_eq!(ins, outs);
    }

    /// Rays on a coarse grid of origins and directions meet vertices, edges
    /// and face planes exactly. Every one crosses the surface as often
    /// inwards as outwards, and its spans are those of the slab test.
    #[test]
    fn grid_rays_agree_with_the_slab_test() {
        let (lo, hi) = (DVec3::ZERO, DVec3::splat(2.0));
        let (v, t) = cube(lo, hi);
        let m = mesh(v, t);
        let steps = [-1.0, 0.0, 0.5, 1.0, 2.0, 3.0];
        let dirs = [-1.0, 0.0, 1.0, 2.0];
        let mut checked = 0;
        for &ox in &steps {
            for &oy in &steps {
                for &oz in &[-1.0, 0.0, 1.0] {
                    for &dx in &dirs {
                        for &dy in &dirs {
                            for &dz in &dirs {
                                let (o, d) = (DVec3::new(ox, oy, oz), DVec3::new(dx, dy, dz));
                                if d == DVec3::ZERO {
                                    continue;
                                }
                                let (ins, outs) = balance(&m, o, d);
                                assert_eq!(ins, outs, "o {o} d {d}");
                                assert!(ins <= 1, "a convex mesh is entered once: o {o} d {d}");
                                let got = spans(&m, o, d);
                                let want = slab(lo, hi, o, d);
                                match want {
                                    // A ray that meets the box in a point or in its
                                    // boundary only: the mesh may see it either way.
                                    Some((a, b)) if b - a > 1e-9 && !in_face_plane(lo, hi, o, d) => {
                                        assert_eq!(got, vec![(a, b)], "o {o} d {d}");
                                    }
                                    _ => assert!(
                                        got.iter().all(|s| s.1 - s.0 <= 1e-12 || in_face_plane(lo, hi, o, d)),
                                        "o {o} d {d}: {got:?}"
                                    ),
                                }
                                checked += 1;
                            }
                        }
                    }
                }
            }
        }
        assert!(checked > 5000);
    }

    fn slab(lo: DVec3, hi: DVec3, o: DVec3, d: DVec3) -> Option<(f64, f64)> {
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        for k in 0..3 {
            if d[k] == 0.0 {
                if o[k] < lo[k] || o[k] > hi[k] {
                    return None;
                }
            } else {
                let (a, b) = ((lo[k] - o[k]) / d[k], (hi[k] - o[k]) / d[k]);
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
        }
        (t0 <= t1).then_some((t0, t1))
    }

    fn in_face_plane(lo: DVec3, hi: DVec3, o: DVec3, d: DVec3) -> bool {
        (0..3).any(|k| d[k] == 0.0 && (o[k] == lo[k] || o[k] == hi[k]))
    }

    #[test]
    fn a_cavity_splits_the_span() {
        let (mut v, mut t) = cube(DVec3::ZERO, DVec3::splat(3.0));
        let (vi, ti) = cube(DVec3::ONE, DVec3::splat(2.0));
        let base = v.len() as u32;
        v.extend(vi);
        t.extend(ti.iter().map(|&[a, b, c]| [base + a, base + c, base + b]));
        let m = mesh(v, t);
        assert_eq!(m.volume(), 26.0);
        assert_eq!(spans(&m, DVec3::new(-1.0, 1.5, 1.5), DVec3::X), vec![(1.0, 2.0), (3.0, 4.0)]);
        // Grazing the cavity's edge: the two walls either fuse or touch.
        let s = spans(&m, DVec3::new(-1.0, 1.0, 1.0), DVec3::X);
        assert!(s == vec![(1.0, 4.0)] || s == vec![(1.0, 2.0), (3.0, 4.0)], "{s:?}");
        assert_eq!(m.distance(DVec3::splat(1.5)), 0.5);
        assert_eq!(m.distance(DVec3::new(-1.0, 1.5, 1.5)), 1.0);
        assert_eq!(m.support(DVec3::new(1.0, 1.0, 1.0)), DVec3::splat(3.0));
    }
}
