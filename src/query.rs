//! Queries built on ray classification: points, ray segments and volume.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use glam::DVec3;

use crate::csg::{Leaf, Scratch, Solid};
use crate::integrate::{Pieces, Sample, integrate, integrate_pieces, mix};
use crate::model::Primitive;
use crate::ray::Ray;
use crate::span::{Hit, Part, SpanList};
use crate::tol::COPLANAR_SIN;

/// Where a point lies relative to a solid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Class {
    /// In the interior, farther than the tolerance from the boundary.
    In,
    /// Outside, farther than the tolerance from the boundary.
    Out,
    /// Within the model tolerance of the boundary.
    On,
}

impl Class {
    /// `in`, `out` or `on`.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Self::In => "in",
            Self::Out => "out",
            Self::On => "on",
        }
    }
}

/// A part of a ray inside the solid, for `t >= 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// Where the ray enters, or `None` when its origin is already inside.
    pub enter: Option<Hit>,
    /// Where it leaves.
    pub exit: Hit,
}

impl Segment {
    /// The entry parameter (0 when the origin is inside).
    #[must_use]
    pub fn t_in(&self) -> f64 {
        self.enter.map_or(0.0, |h| h.t.max(0.0))
    }

    /// The exit parameter.
    #[must_use]
    pub fn t_out(&self) -> f64 {
        self.exit.t
    }
}

/// A volume with its error bound.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Volume {
    /// The estimate.
    pub volume: f64,
    /// The true volume lies within `volume ± error_bound` (see
    /// [`Solid::volume`] for what this rests on).
    pub error_bound: f64,
    /// Rays cast.
    pub rays: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// What a span end crossed, as a number for the samples' signatures: the
/// leaf, its surface part (for a mesh, the flat patch of the facet) and the
/// side.
fn hit_key(leaves: &[Leaf], h: &Hit) -> u64 {
    let part = match (&leaves[h.leaf as usize].prim, h.part) {
        (Primitive::Mesh(m), Part::Facet(tri)) => Part::Facet(m.patch(tri)).key(),
        (_, p) => p.key(),
    };
    (u64::from(h.leaf) << 33) ^ (part << 1) ^ u64::from(h.flip)
}

/// Rays across each integration direction, per row (and squared for the
/// outer integral), that locate the solid for the sampling hints.
const CROSS_RAYS: usize = 8;
/// Climbs to the solid's extreme points start from at most this many
/// primitives' own extremes (and from the grid of cross rays).
const MAX_CLIMB_LEAVES: usize = 64;
/// A climb's first step, as a fraction of the extent across the climb.
const CLIMB_START: f64 = 1.0 / 16.0;
/// A climb stops when its step falls below this fraction of the diagonal.
const CLIMB_END: f64 = 1e-9;
/// A climb takes at most this many rounds of moves (each four rays): far
/// more than the halvings from [`CLIMB_START`] to [`CLIMB_END`] and the
/// moves between them need on a smooth tip, and a bound on a zigzag.
const CLIMB_MAX_MOVES: usize = 1024;
/// Discovery points closer than this fraction of the extent are merged.
const HINT_SPACING: f64 = 1e-3;
/// Besides the ends of each primitive's cross-section in a row, samples
/// are taken these fractions of the section's width inside them: a sliver
/// at an end is found if it is wider than the smallest.
const SECTION_END_OFFSETS: [f64; 3] = [1e-2, 1e-4, 1e-6];
/// Bisection steps that find a cross-section's end (each halves an angle
/// of at most π: 64 steps reach the f64 resolution of the angle).
const SECTION_END_STEPS: usize = 64;

/// Mesh leaves with at most this many triangles have every triangle
/// sampled in every row of the volume integration (beyond it, their spans'
/// signatures and the other hints must find them).
const MESH_HINT_TRIANGLES: usize = 4096;

/// The x of the middle of the segment where the plane `y = y0` cuts a
/// triangle, if it does.
fn cut_middle(t: &[DVec3; 3], y0: f64) -> Option<f64> {
    let mut xs = [0.0; 2];
    let mut n = 0;
    for e in 0..3 {
        let (p, q) = (t[e], t[(e + 1) % 3]);
        if (p.y < y0) != (q.y < y0) && n < 2 {
            xs[n] = p.x + (q.x - p.x) * (y0 - p.y) / (q.y - p.y);
            n += 1;
        }
    }
    (n == 2).then(|| 0.5 * (xs[0] + xs[1]))
}

/// The point of a convex leaf's cross-section by the plane `y = y0`
/// farthest along `s` x (s = ±1), or `None` if the plane misses the leaf.
///
/// The section's tangent there runs along z, so the leaf's supporting
/// plane at that point has a normal `(s cos θ, sin θ, 0)`; the support
/// point's y grows with θ, and bisection on θ finds the one in the plane.
fn section_end(leaf: &Leaf, y0: f64, s: f64) -> Option<DVec3> {
    let at = |theta: f64| leaf.support(DVec3::new(s * theta.cos(), theta.sin(), 0.0));
    let (mut lo, mut hi) = (-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
    if !(at(lo).y <= y0 && y0 <= at(hi).y) {
        return None;
    }
    for _ in 0..SECTION_END_STEPS {
        let mid = 0.5 * (lo + hi);
        if at(mid).y < y0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // Both ends lie on the supporting plane (on a flat face, at its two
    // edges): the point between them at y0 is on the section.
    let (a, c) = (at(lo), at(hi));
    let p = if c.y > a.y { a.lerp(c, (y0 - a.y) / (c.y - a.y)) } else { 0.5 * (a + c) };
    Some(DVec3::new(p.x, y0, p.z))
}

/// The points where the plane `y = y0` cuts the centre circle of a torus
/// leaf of major radius `major` (the circle is inside the torus, under any
/// affine map), if it does.
fn torus_core_points(leaf: &Leaf, major: f64, y0: f64) -> impl Iterator<Item = DVec3> {
    let m = &leaf.world_from_local;
    let (c, e1, e2) = (m.translation, m.matrix3.x_axis * major, m.matrix3.y_axis * major);
    // c.y + e1.y cos θ + e2.y sin θ = c.y + a cos(θ − φ) = y0.
    let a = e1.y.hypot(e2.y);
    let w = y0 - c.y;
    let hit = a > 0.0 && w.abs() <= a;
    let (phi, delta) = (e2.y.atan2(e1.y), (w / a).clamp(-1.0, 1.0).acos());
    [phi + delta, phi - delta]
        .into_iter()
        .filter(move |_| hit)
        .map(move |th| c + e1 * th.cos() + e2 * th.sin())
}

impl Solid {
    /// Classifies a point as inside, outside or on the boundary.
    ///
    /// Three rays through `p` along the axes are classified. The point is
    /// `on` when a span end lies within the tolerance of it, measured along
    /// the surface normal (an axis ray meets a plane within `√3` times the
    /// normal distance, so ends within `√3 · tol` along the ray are examined
    /// and projected on their normals).
    ///
    /// Booleans fuse coincident surfaces, so a point can lie on a leaf's
    /// surface with no span end near it: on the face two boxes share (inside
    /// their union), or where two spheres touch (on the boundary). For every
    /// leaf surface within the tolerance, two more rays run through `p` in its
    /// tangent plane: they stay inside along a shared face, and miss where
    /// solids only touch. The rays vote; a point they disagree on is `on`.
    #[must_use]
    pub fn classify(&self, p: DVec3) -> Class {
        let tol = self.tolerance().linear;
        let near =
            |t: f64, n: DVec3, dir: DVec3| t.abs() <= 3f64.sqrt() * tol && (t * n.dot(dir)).abs() <= tol;
        let mut scratch = Scratch::default();
        let mut votes = Vec::with_capacity(3);
        let mut cast = |dir: DVec3, votes: &mut Vec<bool>| -> bool {
            let ray = Ray::new(p, dir);
            let spans = self.spans_with(&ray, f64::NEG_INFINITY, f64::INFINITY, &mut scratch);
            let on = spans
                .as_slice()
                .iter()
                .flat_map(|s| [s.enter, s.exit])
                .any(|h| near(h.t, self.normal(&ray, &h), dir));
            votes.push(spans.as_slice().iter().any(|s| s.enter.t < 0.0 && 0.0 < s.exit.t));
            on
        };
        const AXES: [DVec3; 3] = [DVec3::X, DVec3::Y, DVec3::Z];
        // Normals this close to parallel give the same tangent plane (a
        // duplicate found along another axis); not a geometric tolerance.
        const SAME_PLANE_COS: f64 = 1.0 - 1e-12;
        for dir in AXES {
            if cast(dir, &mut votes) {
                return Class::On;
            }
        }
        // Leaf surfaces near p, fused away or not.
        let mut tangents: Vec<DVec3> = Vec::new();
        for (l, leaf) in self.leaves().iter().enumerate() {
            if !leaf.bounds.contains(p) {
                continue;
            }
            for dir in AXES {
                let ray = Ray::new(p, dir);
                for h in self.leaf_spans(l as u32, &ray).as_slice().iter().flat_map(|s| [s.enter, s.exit]) {
                    let n = leaf.normal(ray.at(h.t), h.part);
                    if near(h.t, n, dir) && !tangents.iter().any(|m| m.dot(n).abs() >= SAME_PLANE_COS) {
                        tangents.push(n);
                    }
                }
            }
        }
        // Near an apex, edge or corner no ray through p may have a span end
        // close to it: the primitives' own distance bounds tell.
        let near_surface = !tangents.is_empty()
            || self.leaves().iter().any(|l| l.bounds.contains(p) && l.surface_distance_bound(p) <= tol);
        for n in tangents {
            let (u, v) = n.any_orthonormal_pair();
            for dir in [u, v] {
                if cast(dir, &mut votes) {
                    return Class::On;
                }
            }
        }
        // Where faces of several operands meet at p (a corner between two
        // cutters, say), every ray through p may lie in a face. Points just
        // off p along the diagonals, 0.9 tolerances away, lie in none: if
        // they disagree, p is on the boundary.
        if near_surface && votes.iter().all(|&v| v == votes[0]) {
            let inside = votes[0];
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    for sz in [-1.0, 1.0] {
                        let q = p + DVec3::new(sx, sy, sz) * (0.9 * tol / 3f64.sqrt());
                        let mut off = Vec::with_capacity(3);
                        for dir in AXES {
                            let ray = Ray::new(q, dir);
                            let spans = self.spans_with(&ray, f64::NEG_INFINITY, f64::INFINITY, &mut scratch);
                            off.push(spans.as_slice().iter().any(|s| s.enter.t < 0.0 && 0.0 < s.exit.t));
                        }
                        if (off.iter().filter(|&&v| v).count() >= 2) != inside {
                            return Class::On;
                        }
                    }
                }
            }
        }
        match (votes.iter().all(|&v| v), votes.iter().all(|&v| !v)) {
            (true, _) => Class::In,
            (_, true) => Class::Out,
            _ => Class::On,
        }
    }

    /// Appends coordinate `axis` of the ends and middle of every span of `ray`
    /// (for `t >= 0`): places where the solid is, to sample.
    fn span_marks(&self, ray: &Ray, axis: usize, out: &mut Vec<f64>) {
        for s in self.spans(ray, 0.0, f64::INFINITY).as_slice() {
            let (p, q) = (ray.at(s.enter.t)[axis], ray.at(s.exit.t)[axis]);
            out.extend([p, 0.5 * (p + q), q]);
        }
    }

    /// The segments of `ray` inside the solid, for `t >= 0`, in order. A
    /// segment that starts before the origin (beyond the tolerance) starts at
    /// `t = 0` with no entry hit.
    #[must_use]
    pub fn segments(&self, ray: &Ray) -> Vec<Segment> {
        let eps = self.tolerance().for_ray(ray.origin);
        let spans = self.spans(ray, 0.0, f64::INFINITY);
        spans
            .as_slice()
            .iter()
            .filter(|s| s.exit.t > eps)
            .map(|s| Segment { enter: (s.enter.t >= -eps).then_some(s.enter), exit: s.exit })
            .collect()
    }

    /// The volume, integrated from exact span lengths to a relative error of
    /// about `rel_tol`.
    ///
    /// Rays run along z. Their total inside length `L(x, y)` is exact; it is
    /// integrated over x for each y, and that over y, with the
    /// structure-aware adaptive quadrature of [`crate::integrate`]: changes
    /// in the crossed surfaces are located by bisection and charged
    /// `width × bound` rigorously, smooth pieces use tanh-sinh. Every leaf's
    /// extent (its ends and middle) is sampled, so no primitive hides
    /// between samples. The bound rests on one assumption: that a feature
    /// the samples never touch is absent, which the leaf sampling makes
    /// true for every primitive that reaches the sampled lines.
    #[must_use]
    pub fn volume(&self, rel_tol: f64) -> Volume {
        let start = Instant::now();
        let b = self.bounds();
        if self.is_empty() || b.is_empty() {
            return Volume { volume: 0.0, error_bound: 0.0, rays: 0, seconds: 0.0 };
        }
        let ext = b.max - b.min;
        let zc = b.center().z;
        let leaves = self.leaves();
        let rays = AtomicU64::new(0);
        let z_ray = |x: f64, y: f64| Ray::new(DVec3::new(x, y, zc), DVec3::Z);
        let line_at = |x: f64, y: f64| -> Sample {
            let ray = z_ray(x, y);
            let spans: SpanList = self.spans(&ray, f64::NEG_INFINITY, f64::INFINITY);
            let sig = spans
                .as_slice()
                .iter()
                .fold(0x5EED, |h, s| mix(mix(h, hit_key(leaves, &s.enter)), hit_key(leaves, &s.exit)));
            Sample { value: spans.total_len(), err: 0.0, sig }
        };
        // A convex primitive holds the segment between its lowest and
        // highest points in y, so its point at height y is inside the
        // primitive's cross-section there, and a ray through it meets the
        // primitive. Those points are sampled in every row. (A torus's
        // segment crosses its hole: its rows sample the points of its
        // centre circle instead, below.)
        let spines: Vec<(DVec3, DVec3)> =
            leaves.iter().map(|l| (l.support(DVec3::NEG_Y), l.support(DVec3::Y))).collect();
        // A mesh is not convex, so its spine proves nothing: its triangles
        // in world space stand in (up to MESH_HINT_TRIANGLES of them), each
        // row sampling the middle of every triangle it cuts.
        let mesh_tris: Vec<[DVec3; 3]> = leaves
            .iter()
            .filter_map(|l| match &l.prim {
                Primitive::Mesh(m) if m.triangles().len() <= MESH_HINT_TRIANGLES => Some((l, m)),
                _ => None,
            })
            .flat_map(|(l, m)| {
                m.triangles()
                    .iter()
                    .map(|t| t.map(|i| l.world_from_local.transform_point3(m.vertices()[i as usize])))
            })
            .collect();
        // Booleans can leave a region that no primitive's spine point falls
        // in (a corner of an intersection). Lines along y, inside the
        // solid, find where it is: each line (x, z, [y0, y1]) is a hint for
        // the rows it crosses. They come from a grid over x and z, from the
        // primitives' extreme points in x and z, and from climbing to the
        // solid's own extreme points in y (its tips, where the cross-section
        // shrinks below any grid).
        let y_spans = |x: f64, z: f64| -> Vec<(f64, f64)> {
            rays.fetch_add(1, Ordering::Relaxed);
            let ray = Ray::new(DVec3::new(x, b.min.y - ext.y, z), DVec3::Y);
            let spans = self.spans(&ray, 0.0, f64::INFINITY);
            spans.as_slice().iter().map(|s| (ray.at(s.enter.t).y, ray.at(s.exit.t).y)).collect()
        };
        let mut starts: Vec<(f64, f64)> = Vec::new();
        for i in 0..CROSS_RAYS {
            for j in 0..CROSS_RAYS {
                let (fu, fv) = ((i as f64 + 0.5) / CROSS_RAYS as f64, (j as f64 + 0.5) / CROSS_RAYS as f64);
                starts.push((b.min.x + ext.x * fu, b.min.z + ext.z * fv));
            }
        }
        for l in leaves.iter().take(MAX_CLIMB_LEAVES) {
            for u in [DVec3::X, DVec3::NEG_X, DVec3::Z, DVec3::NEG_Z, DVec3::Y, DVec3::NEG_Y] {
                let p = l.support(u);
                starts.push((p.x, p.z));
            }
        }
        let mut lines: Vec<(f64, f64, f64, f64)> = Vec::new();
        for &(x, z) in &starts {
            let spans = y_spans(x, z);
            if spans.is_empty() {
                continue;
            }
            lines.extend(spans.iter().map(|&(y0, y1)| (x, z, y0, y1)));
            // Climb to the highest exit and the lowest entry near this line.
            for sign in [1.0, -1.0] {
                let reach = |x: f64, z: f64| -> f64 {
                    let sp = y_spans(x, z);
                    let far = if sign > 0.0 { sp.last().map(|s| s.1) } else { sp.first().map(|s| -s.0) };
                    far.unwrap_or(f64::NEG_INFINITY)
                };
                let (mut x, mut z, mut best) = (x, z, reach(x, z));
                let mut step = CLIMB_START * ext.x.max(ext.z);
                let resolution = CLIMB_END * ext.length();
                let mut moves_left = CLIMB_MAX_MOVES;
                while step > resolution && moves_left > 0 {
                    moves_left -= 1;
                    let moves = [(x + step, z), (x - step, z), (x, z + step), (x, z - step)];
                    // A gain below the climb's resolution is rounding, or a
                    // zigzag along a curved ridge (a tilted torus's rim):
                    // neither is worth a step.
                    match moves
                        .iter()
                        .map(|&(mx, mz)| (mx, mz, reach(mx, mz)))
                        .max_by(|a, b| a.2.total_cmp(&b.2))
                    {
                        Some((mx, mz, r)) if r > best + resolution => (x, z, best) = (mx, mz, r),
                        _ => step *= 0.5,
                    }
                }
                lines.extend(y_spans(x, z).iter().map(|&(y0, y1)| (x, z, y0, y1)));
            }
        }
        let mut supports: Vec<f64> = spines.iter().flat_map(|(lo, hi)| [lo.y, hi.y]).collect();
        // A mesh face perpendicular to y makes the row integral jump at its height.
        supports.extend(mesh_tris.iter().filter_map(|[a, b, c]| {
            let n = (*b - *a).cross(*c - *a);
            (n.x.hypot(n.z) <= COPLANAR_SIN * n.length()).then_some(a.y)
        }));
        let mut y_hints: Vec<f64> = spines.iter().map(|(lo, hi)| 0.5 * (lo.y + hi.y)).collect();
        y_hints.extend(lines.iter().flat_map(|l| [l.2, 0.5 * (l.2 + l.3), l.3]));
        // The discovery points only need to split the range finely enough to
        // isolate narrow regions: thin them to HINT_SPACING, but keep every
        // primitive's extreme y exactly, since the row integral jumps there.
        y_hints.sort_by(f64::total_cmp);
        let mut thinned: Vec<f64> = Vec::with_capacity(y_hints.len());
        for y in y_hints {
            if thinned.last().is_none_or(|&last| y - last >= HINT_SPACING * ext.y) {
                thinned.push(y);
            }
        }
        thinned.extend(supports);
        let y_hints = thinned;
        let solve = |tol: f64, trail: &[DVec3]| {
            let row = |y: f64| -> Sample {
                let mut x_hints: Vec<f64> = leaves
                    .iter()
                    .zip(&spines)
                    .filter(|(l, _)| l.bounds.min.y <= y && y <= l.bounds.max.y)
                    .flat_map(|(l, (lo, hi))| {
                        let s = if hi.y > lo.y { ((y - lo.y) / (hi.y - lo.y)).clamp(0.0, 1.0) } else { 0.5 };
                        [l.bounds.min.x, lo.x + (hi.x - lo.x) * s, l.bounds.max.x]
                    })
                    .collect();
                x_hints.extend(mesh_tris.iter().filter_map(|tri| cut_middle(tri, y)));
                // Across the row: at uniform heights, and through the spine
                // point of every primitive the row meets.
                let spine_z: Vec<f64> = spines
                    .iter()
                    .filter(|(lo, hi)| lo.y <= y && y <= hi.y)
                    .map(|(lo, hi)| {
                        lo.z + (hi.z - lo.z) * if hi.y > lo.y { (y - lo.y) / (hi.y - lo.y) } else { 0.5 }
                    })
                    .collect();
                let heights = (0..CROSS_RAYS).map(|k| b.min.z + ext.z * (k as f64 + 0.5) / CROSS_RAYS as f64);
                let on_lines: Vec<(f64, f64)> =
                    lines.iter().filter(|l| l.2 <= y && y <= l.3).map(|l| (l.0, l.1)).collect();
                x_hints.extend(on_lines.iter().map(|l| l.0));
                let heights = heights.chain(on_lines.iter().map(|l| l.1));
                // The trail: the nearest points found inside below and above
                // this row, and the point between them at its height. A horn
                // of the solid whose cross-section drifts from row to row
                // (the tip of an intersection) is followed this way.
                let k = trail.partition_point(|p| p.y < y);
                let near: Vec<DVec3> = match (k.checked_sub(1).map(|i| trail[i]), trail.get(k).copied()) {
                    (Some(a), Some(c)) if c.y > a.y => vec![a, c, a.lerp(c, (y - a.y) / (c.y - a.y))],
                    (a, c) => a.into_iter().chain(c).collect(),
                };
                x_hints.extend(near.iter().map(|p| p.x));
                let heights = heights.chain(near.iter().map(|p| p.z));
                // Where each primitive's cross-section ends in x: a sliver
                // of one primitive left by another (A − B where B nearly
                // covers A) holds an end of A's section, and a hole an end
                // of B's. Those ends are sampled, and rays across the row
                // run through them.
                // A torus's section ends in x lie on its convex hull, so its
                // support finds them too; the points of its centre circle in
                // the row are inside it.
                let mut ends_z: Vec<f64> = Vec::new();
                let in_row = |l: &&Leaf| l.bounds.min.y <= y && y <= l.bounds.max.y;
                for l in leaves.iter().filter(in_row).take(MAX_CLIMB_LEAVES) {
                    if let Primitive::Torus { major, .. } = l.prim {
                        for p in torus_core_points(l, major, y) {
                            x_hints.push(p.x);
                            ends_z.push(p.z);
                        }
                    }
                }
                for l in leaves
                    .iter()
                    .filter(|l| {
                        (l.prim.is_convex() || matches!(l.prim, Primitive::Torus { .. })) && in_row(l)
                    })
                    .take(MAX_CLIMB_LEAVES)
                {
                    let (Some(lo), Some(hi)) = (section_end(l, y, -1.0), section_end(l, y, 1.0)) else {
                        continue;
                    };
                    let w = hi.x - lo.x;
                    x_hints.extend([lo.x, hi.x]);
                    x_hints.extend(SECTION_END_OFFSETS.iter().flat_map(|f| [lo.x + f * w, hi.x - f * w]));
                    ends_z.extend([lo.z, hi.z]);
                }
                let mut across_rays = 0;
                for z in heights.chain(spine_z.iter().copied()).chain(ends_z) {
                    across_rays += 1;
                    self.span_marks(&Ray::new(DVec3::new(b.min.x - ext.x, y, z), DVec3::X), 0, &mut x_hints);
                }
                rays.fetch_add(across_rays, Ordering::Relaxed);
                let e = integrate(&|x| line_at(x, y), b.min.x, b.max.x, &x_hints, 0.25 * tol / ext.y, ext.z);
                rays.fetch_add(e.evals, Ordering::Relaxed);
                Sample { value: e.value, err: e.err, sig: e.sig }
            };
            // The row integral jumps only where a face perpendicular to y
            // starts or ends, which is at a primitive's extreme y: those are
            // the pieces' ends. Its kinks are found by halving.
            integrate_pieces(&row, b.min.y, b.max.y, &y_hints, 0.75 * tol, ext.x * ext.z, Pieces::AtPoints)
        };
        // A coarse midpoint estimate sets the first absolute target.
        const COARSE: usize = 24;
        let cell = DVec3::new(ext.x / COARSE as f64, ext.y / COARSE as f64, 0.0);
        let mut coarse = 0.0;
        // Points found inside, for the trail.
        let mut trail: Vec<DVec3> = Vec::new();
        for i in 0..COARSE {
            for j in 0..COARSE {
                let p = b.min + cell * DVec3::new(i as f64 + 0.5, j as f64 + 0.5, 0.0);
                let ray = z_ray(p.x, p.y);
                let spans = self.spans(&ray, f64::NEG_INFINITY, f64::INFINITY);
                coarse += spans.total_len() * cell.x * cell.y;
                trail.extend(spans.as_slice().iter().map(|s| ray.at(0.5 * (s.enter.t + s.exit.t))));
            }
        }
        rays.fetch_add((COARSE * COARSE) as u64, Ordering::Relaxed);
        let mut target = rel_tol * if coarse > 0.0 { coarse } else { ext.element_product() };
        // The points found inside by the coarse estimate, with the ends of
        // the lines along y (the solid's tips among them), are the trail the
        // rows follow.
        trail.extend(lines.iter().flat_map(|l| [DVec3::new(l.0, l.2, l.1), DVec3::new(l.0, l.3, l.1)]));
        trail.sort_by(|a, b| a.y.total_cmp(&b.y));
        let mut e = solve(target, &trail);
        // The coarse guess may be off: tighten until the bound meets the request.
        for _ in 0..3 {
            if e.err <= rel_tol * e.value.abs() || e.value == 0.0 {
                break;
            }
            target = 0.5 * rel_tol * e.value.abs();
            e = solve(target, &trail);
        }
        Volume {
            volume: e.value,
            error_bound: e.err,
            rays: rays.load(Ordering::Relaxed),
            seconds: start.elapsed().as_secs_f64(),
        }
    }
}
