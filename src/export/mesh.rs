//! Triangle meshes for 3D printing, by dual contouring of the solid's own
//! ray spans.
//!
//! The solid is sampled on a grid of cubic cells, `resolution` cells along
//! the longest side of its bounds. The grid's corners sit half a cell off
//! the bounds' low corner, and the grid reaches one and a half cells beyond
//! them on every side, so every corner on the grid's outer faces is outside
//! the solid, and a box whose sides are whole numbers of cells has its
//! faces midway between corner planes, where no tie-break is needed.
//!
//! **Rays.** One ray runs along each grid line in x, y and z (the lines
//! through the cell corners), and [`Solid::spans`] classifies it over the
//! whole grid. Every span end is an exact crossing of the surface with a
//! grid line, and [`Solid::normal`] gives its exact normal there.
//!
//! **Signs.** A corner is inside iff it lies in a span of its *x* line,
//! spans taken half-open, `[t_in, t_out)`: a corner exactly at an entry is
//! inside, one exactly at an exit is outside. Every corner's sign is read
//! from one line only, so the sign field is consistent, and the sign changes
//! of edges are derived from it, on all three axes alike. A span shorter
//! than a cell that holds no corner leaves no sign change: features thinner
//! than a cell may vanish or break up.
//!
//! **Hermite data.** An edge whose corners differ takes its crossing from the
//! span ends of its own line that lie on it. When there are several (a thin
//! wall or gap inside the edge), the one nearest the edge's midpoint among
//! the ends of the kind the sign change asks for (an entry when the edge
//! goes from outside to inside along its axis, else an exit) is kept. When
//! the edge's own line has no end on the edge (the signs come from x lines,
//! and a y or z line within rounding of a tangency or a corner on the
//! surface may see it differently), the nearest end of that line is moved
//! onto the edge; a line with no ends at all gives the edge's midpoint with
//! the axis as normal. [`MeshStats::inconsistent_edges`] counts these.
//!
//! **Vertices.** Each cell with a sign-changing edge gets one vertex, the
//! minimizer of the quadratic error function of its edges' planes
//! (point, normal), solved relative to the mass point (the crossings' mean)
//! by an eigen decomposition of the 3×3 normal matrix; directions whose
//! singular value is below [`QEF_CUTOFF`] of the largest are left at the
//! mass point. So a box corner or edge inside a cell is reproduced exactly,
//! and a curved surface is met near its tangent planes. The result is
//! clamped to the closed cell ([`MeshStats::clamped`] counts clamped
//! vertices), so every vertex lies within a cell diagonal of a crossing.
//!
//! **Faces.** Each sign-changing edge gives one quad between the vertices of
//! the four cells around it, split along its shorter diagonal, oriented so
//! that it faces from the inside corner to the outside one. The quads bound
//! the union of the dual cells of the inside corners, so the mesh is closed:
//! every directed edge is matched by a reversed one. Dual contouring does
//! not promise a manifold: a cell whose corners admit two separate sheets
//! (two surfaces within a cell, thin walls, touching parts) gets one vertex
//! for both, which then is a non-manifold vertex, and an edge shared by two
//! such cells may bound four faces; thin features may also fold or
//! self-intersect. Such meshes need repair before slicing.
//!
//! **Work.** Rays are cast in parallel (rayon), rows of lines per task, and
//! edges, vertices and triangles are found in parallel per corner plane.
//! Nothing recurses. Memory is linear in the number of sign changes (the
//! edges with their Hermite data, the vertices and the triangles: a peak of
//! about 90 bytes per triangle, 685 MB for the 7.9 million triangles of
//! `bracket.scad` at resolution 1024), plus the span ends of every grid
//! line (three grid slices of line headers).
//!
//! ```
//! use raycsg::csg::Solid;
//! use raycsg::export::mesh::{mesh_solid, mesh_volume};
//! use raycsg::load::{Format, parse_model};
//!
//! let model = parse_model("a.scad", "cube([2, 1, 0.5]);", Format::Scad)?;
//! let mesh = mesh_solid(&Solid::build(&model)?, 16)?;
//! // The box is reproduced exactly, so its volume is too.
//! assert!((mesh_volume(mesh.triangle_points()) - 1.0).abs() < 1e-12);
//! # Ok::<(), raycsg::error::Error>(())
//! ```

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::{DMat3, DVec3};
use rayon::prelude::*;
use smallvec::SmallVec;

use crate::csg::{Scratch, Solid};
use crate::error::{Error, Result};
use crate::ray::Ray;
use crate::span::Hit;

/// Cells along the longest side of the bounds when none is asked for.
pub const DEFAULT_RESOLUTION: u32 = 128;
/// The coarsest resolution: two cells still hold an inside corner.
pub const MIN_RESOLUTION: u32 = 2;
/// The finest resolution. Reason: memory grows with the square of the
/// resolution (about 90 bytes per triangle; a sphere at 2048 has some 40
/// million triangles), and so does the file (50 bytes per triangle).
pub const MAX_RESOLUTION: u32 = 2048;

/// Singular values of the QEF's normal matrix below this fraction of the
/// largest are treated as zero. Reason: the planes of a smooth surface
/// within one cell differ by a few degrees, and fitting their intersection
/// would throw the vertex far along the surface; 0.1 keeps creases sharper
/// than about 11° (two planes at angle θ give singular values
/// `√(1 ± cos θ)`), and smooths gentler ones.
pub const QEF_CUTOFF: f64 = 0.1;

/// Jacobi sweeps for the 3×3 eigen decomposition: each sweep squares the
/// off-diagonal size, so a handful reach rounding; this caps the loop.
const JACOBI_SWEEPS: usize = 32;

/// An indexed triangle mesh, outward-facing (counter-clockwise seen from
/// outside).
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Vertex positions, one per cell with a sign change.
    pub vertices: Vec<DVec3>,
    /// Triangles, as indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
    /// How the mesh was made.
    pub stats: MeshStats,
}

/// Counts and timings of one meshing run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MeshStats {
    /// Cells along the longest side of the bounds, as asked.
    pub resolution: u32,
    /// Cells per axis, padding included.
    pub grid: [u32; 3],
    /// The side of a cell.
    pub cell_size: f64,
    /// Rays cast (one per grid line).
    pub rays: u64,
    /// Edges with a sign change (each gives a quad).
    pub edges: usize,
    /// Edges whose own line had no span end on them (see the module docs).
    pub inconsistent_edges: usize,
    /// Vertices the QEF placed outside their cell, clamped into it.
    pub clamped: usize,
    /// Wall-clock seconds for the mesh.
    pub seconds: f64,
}

impl Mesh {
    /// The triangles as three positions each.
    pub fn triangle_points(&self) -> impl Iterator<Item = [DVec3; 3]> + '_ {
        self.triangles.iter().map(|t| t.map(|i| self.vertices[i as usize]))
    }
}

/// The volume enclosed by a closed, outward-facing triangle mesh, by the
/// divergence theorem: the sum of the signed volumes of the tetrahedra the
/// triangles span with a reference point (the first vertex, which keeps
/// the terms small for a mesh far from the origin).
#[must_use]
pub fn mesh_volume(tris: impl IntoIterator<Item = [DVec3; 3]>) -> f64 {
    let mut origin = None;
    let mut six = 0.0;
    for [a, b, c] in tris {
        let o = *origin.get_or_insert(a);
        six += (a - o).dot((b - o).cross(c - o));
    }
    six / 6.0
}

/// The cell grid: corner `i` along axis `a` is at `origin[a] + i · h`.
#[derive(Clone, Copy, Debug)]
struct Grid {
    origin: DVec3,
    h: f64,
    /// Cells per axis (corners per axis are one more).
    n: [u32; 3],
}

/// The two other axes of `a`, in cyclic order, so that `(b, c, a)` is
/// right-handed.
fn others(a: usize) -> (usize, usize) {
    ((a + 1) % 3, (a + 2) % 3)
}

impl Grid {
    fn coord(&self, a: usize, i: u32) -> f64 {
        self.origin[a] + f64::from(i) * self.h
    }

    fn corner(&self, at: [u32; 3]) -> DVec3 {
        DVec3::new(self.coord(0, at[0]), self.coord(1, at[1]), self.coord(2, at[2]))
    }

    /// The smallest corner index `i` along `a` with `coord(a, i) >= t`
    /// (`n + 1` when there is none).
    fn ceil_index(&self, a: usize, t: f64) -> u32 {
        let top = self.n[a] + 1;
        let guess = ((t - self.origin[a]) / self.h).ceil();
        let mut i = if guess.is_nan() || guess <= 0.0 {
            0
        } else if guess >= f64::from(top) {
            top
        } else {
            guess as u32
        };
        while i > 0 && self.coord(a, i - 1) >= t {
            i -= 1;
        }
        while i < top && self.coord(a, i) < t {
            i += 1;
        }
        i
    }

    /// The ray along axis `a` through the corners `(u, v)` of the other two
    /// axes. Its origin has coordinate 0 along `a`, so `t` is that coordinate.
    fn line(&self, a: usize, u: u32, v: u32) -> Ray {
        let (b, c) = others(a);
        let mut origin = DVec3::ZERO;
        origin[b] = self.coord(b, u);
        origin[c] = self.coord(c, v);
        let mut dir = DVec3::ZERO;
        dir[a] = 1.0;
        Ray::from_unit(origin, dir)
    }
}

/// The span ends of every grid line along one axis, entries and exits
/// alternating, stored flat.
struct Lines {
    axis: usize,
    /// Corners per row (along the first other axis).
    per_row: usize,
    /// Line `u + per_row · v` owns `hits[offsets[l] .. offsets[l + 1]]`.
    offsets: Vec<usize>,
    hits: Vec<Hit>,
}

impl Lines {
    fn cast(solid: &Solid, grid: &Grid, a: usize) -> Self {
        let (b, c) = others(a);
        let (nu, nv) = (grid.n[b] + 1, grid.n[c] + 1);
        let (lo, hi) = (grid.coord(a, 0), grid.coord(a, grid.n[a]));
        let rows: Vec<(Vec<Hit>, Vec<usize>)> = (0..nv)
            .into_par_iter()
            .map_init(Scratch::default, |scratch, v| {
                let mut hits = Vec::new();
                let mut counts = Vec::with_capacity(nu as usize);
                for u in 0..nu {
                    let before = hits.len();
                    for s in solid.spans_with(&grid.line(a, u, v), lo, hi, scratch).as_slice() {
                        hits.push(s.enter);
                        hits.push(s.exit);
                    }
                    counts.push(hits.len() - before);
                }
                (hits, counts)
            })
            .collect();
        let mut offsets = Vec::with_capacity((nu * nv) as usize + 1);
        offsets.push(0);
        let mut all = Vec::with_capacity(rows.iter().map(|r| r.0.len()).sum());
        for (hits, counts) in rows {
            for n in counts {
                offsets.push(offsets.last().copied().unwrap_or(0) + n);
            }
            all.extend(hits);
        }
        Self { axis: a, per_row: nu as usize, offsets, hits: all }
    }

    fn line(&self, u: u32, v: u32) -> &[Hit] {
        let l = u as usize + self.per_row * v as usize;
        &self.hits[self.offsets[l]..self.offsets[l + 1]]
    }
}

/// A run of inside corners `first .. end` along an x line.
#[derive(Clone, Copy, Debug)]
struct Run {
    first: u32,
    end: u32,
}

type Runs = SmallVec<[Run; 4]>;

/// The runs of inside corners of an x line: each span `[t_in, t_out)` holds
/// the corners from the first at or after `t_in` to the last before `t_out`.
fn runs(grid: &Grid, hits: &[Hit]) -> Runs {
    let mut out = Runs::new();
    for pair in hits.chunks_exact(2) {
        let (first, end) = (grid.ceil_index(0, pair[0].t), grid.ceil_index(0, pair[1].t));
        if first == end {
            continue;
        }
        match out.last_mut() {
            Some(last) if last.end == first => last.end = end,
            _ => out.push(Run { first, end }),
        }
    }
    out
}

fn run_contains(runs: &[Run], i: u32) -> bool {
    let k = runs.partition_point(|r| r.end <= i);
    runs.get(k).is_some_and(|r| r.first <= i)
}

/// Calls `f(i, inside_in_a)` for every corner index where `a` and `b` differ.
fn differences(a: &[Run], b: &[Run], mut f: impl FnMut(u32, bool)) {
    let mut cuts: SmallVec<[u32; 16]> = a.iter().chain(b).flat_map(|r| [r.first, r.end]).collect();
    cuts.sort_unstable();
    cuts.dedup();
    for w in cuts.windows(2) {
        let (ia, ib) = (run_contains(a, w[0]), run_contains(b, w[0]));
        if ia != ib {
            for i in w[0]..w[1] {
                f(i, ia);
            }
        }
    }
}

/// A grid edge with a sign change, and its Hermite data.
#[derive(Clone, Copy, Debug)]
struct Edge {
    /// The lower corner.
    at: [u32; 3],
    axis: u8,
    /// Whether the lower corner is the inside one.
    inside_low: bool,
    /// Whether the crossing came from a span end on the edge itself.
    exact: bool,
    point: DVec3,
    normal: DVec3,
}

/// The sign-changing edges of one corner plane `z = k`: its x and y edges,
/// and the z edges from it to the next plane.
#[derive(Default)]
struct PlaneEdges {
    xy: Vec<Edge>,
    z: Vec<Edge>,
}

struct Sampler<'a> {
    solid: &'a Solid,
    grid: Grid,
    lines: [Lines; 3],
}

impl Sampler<'_> {
    /// The runs of the x line through corners `(·, j, k)`.
    fn x_runs(&self, j: u32, k: u32) -> Runs {
        runs(&self.grid, self.lines[0].line(j, k))
    }

    /// The Hermite data of the edge from corner `at` along `a`.
    fn edge(&self, a: usize, at: [u32; 3], inside_low: bool) -> Edge {
        let (b, c) = others(a);
        let lines = &self.lines[a];
        debug_assert_eq!(lines.axis, a);
        let hits = lines.line(at[b], at[c]);
        let ray = self.grid.line(a, at[b], at[c]);
        let (lo, hi) = (self.grid.coord(a, at[a]), self.grid.coord(a, at[a] + 1));
        let mid = 0.5 * (lo + hi);
        // Entries sit at even places; an edge from outside to inside wants one.
        let wanted = hits
            .iter()
            .enumerate()
            .filter(|(n, h)| (n % 2 == 0) != inside_low && (lo..=hi).contains(&h.t))
            .map(|(_, h)| h)
            .min_by(|x, y| (x.t - mid).abs().total_cmp(&(y.t - mid).abs()));
        let edge = |point, normal, exact| Edge { at, axis: a as u8, inside_low, exact, point, normal };
        if let Some(h) = wanted {
            return edge(ray.at(h.t), self.normal(&ray, h, a, inside_low), true);
        }
        let gap = |t: f64| (lo - t).max(t - hi).max(0.0);
        match hits.iter().min_by(|x, y| gap(x.t).total_cmp(&gap(y.t))) {
            Some(h) => edge(ray.at(h.t.clamp(lo, hi)), self.normal(&ray, h, a, inside_low), false),
            None => edge(ray.at(mid), axis_normal(a, inside_low), false),
        }
    }

    fn normal(&self, ray: &Ray, h: &Hit, a: usize, inside_low: bool) -> DVec3 {
        let n = self.solid.normal(ray, h);
        if n == DVec3::ZERO { axis_normal(a, inside_low) } else { n }
    }

    /// The sign-changing edges of corner plane `k`.
    fn plane(&self, k: u32) -> PlaneEdges {
        let [_, ny, nz] = self.grid.n;
        let mut out = PlaneEdges::default();
        let here: Vec<Runs> = (0..=ny).map(|j| self.x_runs(j, k)).collect();
        for (j, r) in (0..).zip(&here) {
            for run in r {
                // Corners 0 and n are outside, so a run starts after 0 and ends by n.
                out.xy.push(self.edge(0, [run.first - 1, j, k], false));
                out.xy.push(self.edge(0, [run.end - 1, j, k], true));
            }
        }
        for (j, w) in (0..).zip(here.windows(2)) {
            differences(&w[0], &w[1], |i, inside| out.xy.push(self.edge(1, [i, j, k], inside)));
        }
        if k < nz {
            for (j, r) in (0..).zip(&here) {
                let next = self.x_runs(j, k + 1);
                differences(r, &next, |i, inside| out.z.push(self.edge(2, [i, j, k], inside)));
            }
        }
        out
    }
}

fn axis_normal(a: usize, inside_low: bool) -> DVec3 {
    let mut n = DVec3::ZERO;
    n[a] = if inside_low { 1.0 } else { -1.0 };
    n
}

/// The vertices of one layer of cells (`z` index `k`), by cell.
#[derive(Default)]
struct Layer {
    /// `i + nx · j` of each cell with a vertex, ascending.
    keys: Vec<u32>,
    vertices: Vec<DVec3>,
    clamped: usize,
}

/// The cells (2-D keys within their layer) each edge of a layer touches.
fn layer_cells(grid: &Grid, k: u32, planes: &[PlaneEdges]) -> Vec<(u32, usize, usize)> {
    let nx = grid.n[0];
    let key = |i: u32, j: u32| i + nx * j;
    let mut cells = Vec::new();
    // (plane, which list, index): x and y edges of planes k and k + 1, z edges of k.
    for p in [k, k + 1] {
        for (n, e) in planes[p as usize].xy.iter().enumerate() {
            let [i, j, _] = e.at;
            let tag = (p as usize) << 1;
            if e.axis == 0 {
                cells.extend([(key(i, j - 1), tag, n), (key(i, j), tag, n)]);
            } else {
                cells.extend([(key(i - 1, j), tag, n), (key(i, j), tag, n)]);
            }
        }
    }
    for (n, e) in planes[k as usize].z.iter().enumerate() {
        let [i, j, _] = e.at;
        let tag = ((k as usize) << 1) | 1;
        cells.extend([key(i - 1, j - 1), key(i, j - 1), key(i - 1, j), key(i, j)].map(|c| (c, tag, n)));
    }
    cells
}

fn edge_of(planes: &[PlaneEdges], tag: usize, n: usize) -> &Edge {
    let p = &planes[tag >> 1];
    if tag & 1 == 0 { &p.xy[n] } else { &p.z[n] }
}

fn layer(grid: &Grid, k: u32, planes: &[PlaneEdges]) -> Layer {
    let mut cells = layer_cells(grid, k, planes);
    cells.sort_unstable_by_key(|c| c.0);
    let mut out = Layer::default();
    let nx = grid.n[0];
    let mut group: SmallVec<[(DVec3, DVec3); 12]> = SmallVec::new();
    for chunk in cells.chunk_by(|x, y| x.0 == y.0) {
        let key = chunk[0].0;
        group.clear();
        group.extend(chunk.iter().map(|&(_, tag, n)| {
            let e = edge_of(planes, tag, n);
            (e.point, e.normal)
        }));
        let lo = grid.corner([key % nx, key / nx, k]);
        let hi = grid.corner([key % nx + 1, key / nx + 1, k + 1]);
        let (v, clamped) = place_vertex(&group, lo, hi);
        out.keys.push(key);
        out.vertices.push(v);
        out.clamped += usize::from(clamped);
    }
    out
}

/// The QEF minimizer of the planes `(point, normal)`, relative to their mass
/// point, clamped to the box `[lo, hi]`; and whether it was clamped.
fn place_vertex(planes: &[(DVec3, DVec3)], lo: DVec3, hi: DVec3) -> (DVec3, bool) {
    let mass = planes.iter().map(|p| p.0).sum::<DVec3>() / planes.len() as f64;
    let mut m = [[0.0; 3]; 3];
    let mut r = DVec3::ZERO;
    for &(p, n) in planes {
        for (row, ni) in m.iter_mut().zip(n.to_array()) {
            for (x, nj) in row.iter_mut().zip(n.to_array()) {
                *x += ni * nj;
            }
        }
        r += n * n.dot(p - mass);
    }
    let x = mass + pseudo_solve(m, r);
    let y = x.clamp(lo, hi);
    (y, y != x)
}

/// `A⁺ r` for a symmetric 3×3 `A`, dropping eigen directions whose singular
/// value is below [`QEF_CUTOFF`] of the largest.
fn pseudo_solve(a: [[f64; 3]; 3], r: DVec3) -> DVec3 {
    let (values, vectors) = symmetric_eigen(a);
    let largest = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if largest == 0.0 {
        return DVec3::ZERO;
    }
    let mut x = DVec3::ZERO;
    for (&l, v) in values.iter().zip(vectors.to_cols_array_2d()) {
        let v = DVec3::from_array(v);
        if l > QEF_CUTOFF * QEF_CUTOFF * largest {
            x += v * (v.dot(r) / l);
        }
    }
    x
}

/// The eigenvalues and eigenvectors (the columns) of a symmetric 3×3
/// matrix, by cyclic Jacobi rotations.
fn symmetric_eigen(mut a: [[f64; 3]; 3]) -> ([f64; 3], DMat3) {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let scale: f64 = a.iter().flatten().map(|x| x * x).sum();
    for _ in 0..JACOBI_SWEEPS {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        if off <= f64::EPSILON * f64::EPSILON * scale {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + theta.mul_add(theta, 1.0).sqrt());
            let c = 1.0 / t.mul_add(t, 1.0).sqrt();
            let s = t * c;
            for row in &mut a {
                let (kp, kq) = (row[p], row[q]);
                row[p] = c * kp - s * kq;
                row[q] = s * kp + c * kq;
            }
            let (row_p, row_q) = (a[p], a[q]);
            a[p] = std::array::from_fn(|k| c * row_p[k] - s * row_q[k]);
            a[q] = std::array::from_fn(|k| s * row_p[k] + c * row_q[k]);
            for row in &mut v {
                let (kp, kq) = (row[p], row[q]);
                row[p] = c * kp - s * kq;
                row[q] = s * kp + c * kq;
            }
        }
    }
    // `v` is stored by rows: its columns are the eigenvectors.
    let vectors = DMat3::from_cols_array_2d(&v).transpose();
    ([a[0][0], a[1][1], a[2][2]], vectors)
}

/// Meshes `solid` by dual contouring on a grid of `resolution` cells along
/// the longest side of its bounds (see the module docs).
///
/// # Errors
/// If `resolution` is outside `MIN_RESOLUTION ..= MAX_RESOLUTION`, if the
/// solid is empty, or if no part of it holds a grid corner (everything is
/// thinner than a cell).
pub fn mesh_solid(solid: &Solid, resolution: u32) -> Result<Mesh> {
    let start = Instant::now();
    if !(MIN_RESOLUTION..=MAX_RESOLUTION).contains(&resolution) {
        return Err(Error::Usage(format!(
            "the resolution must be from {MIN_RESOLUTION} to {MAX_RESOLUTION} cells along the longest side, found {resolution}"
        )));
    }
    let b = solid.bounds();
    if b.is_empty() {
        return Err(Error::Usage(format!(
            "{}: the solid is empty: there is nothing to mesh",
            solid.source()
        )));
    }
    // The bounds are grown by the tolerance; the grid is laid on the solid's own.
    let tol = solid.tolerance().linear;
    let (lo, hi) = (b.min + DVec3::splat(tol), b.max - DVec3::splat(tol));
    let extent = (hi - lo).max(DVec3::ZERO);
    let h = extent.max_element() / f64::from(resolution);
    let n = (extent / h + 3.0).ceil().to_array().map(|x| x as u32);
    let grid = Grid { origin: lo - DVec3::splat(1.5 * h), h, n };

    let [x, y, z] = [0, 1, 2].map(|a| Lines::cast(solid, &grid, a));
    let sampler = Sampler { solid, grid, lines: [x, y, z] };
    let planes: Vec<PlaneEdges> = (0..=n[2]).into_par_iter().map(|k| sampler.plane(k)).collect();
    let layers: Vec<Layer> = (0..n[2]).into_par_iter().map(|k| layer(&grid, k, &planes)).collect();

    let mut first = Vec::with_capacity(layers.len());
    let mut vertices = Vec::with_capacity(layers.iter().map(|l| l.vertices.len()).sum());
    for l in &layers {
        first.push(u32::try_from(vertices.len()).map_err(|_| too_big(resolution))?);
        vertices.extend_from_slice(&l.vertices);
    }
    u32::try_from(vertices.len()).map_err(|_| too_big(resolution))?;
    let vertex = |c: [u32; 3]| -> u32 {
        let l = &layers[c[2] as usize];
        let at = l
            .keys
            .binary_search(&(c[0] + n[0] * c[1]))
            .expect("every cell around a sign change has a vertex");
        first[c[2] as usize] + at as u32
    };
    let triangles: Vec<[u32; 3]> = planes
        .par_iter()
        .flat_map_iter(|p| p.xy.iter().chain(&p.z))
        .flat_map_iter(|e| quad(e, &vertex, &vertices))
        .collect();
    if triangles.is_empty() {
        return Err(Error::Usage(format!(
            "{}: no part of the solid holds a grid corner at resolution {resolution} (cells {h:.3e} wide): \
             every part is thinner than a cell",
            solid.source()
        )));
    }
    let stats = MeshStats {
        resolution,
        grid: n,
        cell_size: h,
        rays: sampler.lines.iter().map(|l| l.offsets.len() as u64 - 1).sum(),
        edges: planes.iter().map(|p| p.xy.len() + p.z.len()).sum(),
        inconsistent_edges: planes.iter().flat_map(|p| p.xy.iter().chain(&p.z)).filter(|e| !e.exact).count(),
        clamped: layers.iter().map(|l| l.clamped).sum(),
        seconds: start.elapsed().as_secs_f64(),
    };
    Ok(Mesh { vertices, triangles, stats })
}

fn too_big(resolution: u32) -> Error {
    Error::Usage(format!("the mesh at resolution {resolution} has more than 2^32 vertices"))
}

/// The two triangles of the quad around edge `e`, facing from its inside
/// corner to its outside one.
fn quad(e: &Edge, vertex: &impl Fn([u32; 3]) -> u32, positions: &[DVec3]) -> [[u32; 3]; 2] {
    let a = e.axis as usize;
    let (b, c) = others(a);
    // The four cells around the edge, counter-clockwise seen from +a.
    let cell = |db: u32, dc: u32| {
        let mut at = e.at;
        at[b] -= db;
        at[c] -= dc;
        vertex(at)
    };
    let mut q = [cell(1, 1), cell(0, 1), cell(0, 0), cell(1, 0)];
    if !e.inside_low {
        q.reverse();
    }
    let p = |i: usize| positions[q[i] as usize];
    if p(0).distance_squared(p(2)) <= p(1).distance_squared(p(3)) {
        [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]
    } else {
        [[q[0], q[1], q[3]], [q[1], q[2], q[3]]]
    }
}

/// Writes `mesh` as binary STL: an 80-byte header (`header`, cut or padded
/// with spaces), the triangle count, and per triangle its unit normal and
/// three vertices as little-endian `f32`, and a zero attribute word.
///
/// # Errors
/// Any error of `w`, or more than `u32::MAX` triangles.
pub fn write_stl(mesh: &Mesh, header: &str, w: &mut impl Write) -> std::io::Result<()> {
    let mut head = [b' '; 80];
    let text = header.as_bytes();
    head[..text.len().min(80)].copy_from_slice(&text[..text.len().min(80)]);
    w.write_all(&head)?;
    let count = u32::try_from(mesh.triangles.len())
        .map_err(|_| std::io::Error::other("more than 2^32 triangles do not fit in binary STL"))?;
    w.write_all(&count.to_le_bytes())?;
    let mut record = [0u8; 50];
    for [p0, p1, p2] in mesh.triangle_points() {
        let normal = (p1 - p0).cross(p2 - p0).normalize_or_zero();
        for (slot, v) in record.chunks_exact_mut(12).zip([normal, p0, p1, p2]) {
            for (bytes, x) in slot.chunks_exact_mut(4).zip(v.as_vec3().to_array()) {
                bytes.copy_from_slice(&x.to_le_bytes());
            }
        }
        w.write_all(&record)?;
    }
    Ok(())
}

/// `MODEL.stl` in the current folder, for a model file `.../MODEL.ext`.
#[must_use]
pub fn default_output(model: &Path) -> PathBuf {
    let mut name = model.file_stem().map_or_else(|| "mesh".into(), |s| s.to_os_string());
    name.push(".stl");
    PathBuf::from(name)
}

/// Meshes `solid` and writes it as binary STL to `path` (atomically);
/// returns the one-line summary.
///
/// # Errors
/// Those of [`mesh_solid`], and any error of writing the file.
pub fn export_stl(solid: &Solid, resolution: u32, path: &Path) -> Result<String> {
    let start = Instant::now();
    let mesh = mesh_solid(solid, resolution)?;
    let header = format!("raycsg export-mesh {} resolution {resolution}", solid.source());
    crate::render::film::write_atomically(path, |w| write_stl(&mesh, &header, w))?;
    let s = &mesh.stats;
    Ok(format!(
        "wrote {}: {} triangles, {} cells with vertices, grid {}x{}x{} (cell {:.3e}), mesh volume {}, {:.3} s",
        path.display(),
        mesh.triangles.len(),
        mesh.vertices.len(),
        s.grid[0],
        s.grid[1],
        s.grid[2],
        s.cell_size,
        mesh_volume(mesh.triangle_points()),
        start.elapsed().as_secs_f64()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_decomposition_reconstructs() {
        let a = [[4.0, 1.0, -2.0], [1.0, 2.0, 0.5], [-2.0, 0.5, 3.0]];
        let (values, v) = symmetric_eigen(a);
        let back = v * DMat3::from_diagonal(DVec3::from_array(values)) * v.transpose();
        let m = DMat3::from_cols_array_2d(&a);
        assert!((back - m).to_cols_array().iter().all(|x| x.abs() < 1e-12), "{back} vs {m}");
        assert!((v.transpose() * v - DMat3::IDENTITY).to_cols_array().iter().all(|x| x.abs() < 1e-12));
    }

    #[test]
    fn three_planes_meet_at_their_corner() {
        let corner = DVec3::new(0.3, 0.7, 0.2);
        let planes =
            [(corner + DVec3::Y * 0.1, DVec3::X), (corner, DVec3::Y), (corner - DVec3::X * 0.2, DVec3::Z)];
        let (v, clamped) = place_vertex(&planes, DVec3::ZERO, DVec3::ONE);
        assert!(!clamped);
        assert!(v.distance(corner) < 1e-15, "{v}");
    }

    #[test]
    fn nearly_parallel_planes_stay_near_the_mass_point() {
        let n1 = DVec3::new(0.01, 0.0, 1.0).normalize();
        let n2 = DVec3::new(-0.01, 0.0, 1.0).normalize();
        let planes = [(DVec3::new(0.2, 0.5, 0.5), n1), (DVec3::new(0.8, 0.5, 0.5), n2)];
        let (v, _) = place_vertex(&planes, DVec3::ZERO, DVec3::ONE);
        assert!((v.x - 0.5).abs() < 1e-9 && (v.z - 0.5).abs() < 1e-2, "{v}");
    }

    #[test]
    fn ceil_index_is_exact_at_corners() {
        let g = Grid { origin: DVec3::splat(-0.15), h: 0.1, n: [10, 10, 10] };
        for i in 0..=10 {
            let t = g.coord(0, i);
            assert_eq!(g.ceil_index(0, t), i);
            assert_eq!(g.ceil_index(0, t.next_up()), i + 1);
        }
        assert_eq!(g.ceil_index(0, -1e9), 0);
        assert_eq!(g.ceil_index(0, 1e9), 11);
    }
}
