//! The solid: a compiled CSG tree that classifies rays.
//!
//! [`Solid::build`] compiles a [`Model`]: transforms are composed down to the
//! leaves (each leaf keeps `world_from_local` and its inverse), chains of the
//! same operator are flattened (`(A ∪ B) ∪ C` → `∪(A, B, C)`,
//! `(A − B) − C` → `−(A, B, C)`, `A − (B ∪ C)` → `−(A, B, C)`), single-child
//! booleans vanish and empty operands are simplified away. Every node gets a
//! world bounding box.
//!
//! [`Solid::spans`] walks the tree with an explicit stack, so neither
//! building nor evaluating recurses, whatever the depth.

use glam::{DAffine3, DMat3, DVec2, DVec3};

use crate::aabb::Aabb;
use crate::error::{Error, SourcePos};
use crate::mesh::trimesh::TriMesh;
use crate::model::{BoolOp, Model, NodeKind, Primitive, Rgba};
use crate::ray::Ray;
use crate::shape::{FLAT_NORMALS, Precision};
use crate::span::{Hit, INLINE_SPANS, Part, Span, SpanList};
use crate::tol::{MAX_COORD, MAX_REL_MODEL, MIN_SIZE, REL_MODEL, TANGENT_ULPS, Tolerance};
use crate::transform::check_invertible;

/// A primitive placed in the world.
///
/// Laid out in the order written, the fields a solve reads first, and
/// aligned to cache lines: a solve touches the first three lines and no
/// more, and a leaf that is only moved (no `matrix3` read) the second and
/// third. That matters when there are too many leaves to stay in cache.
#[derive(Clone, Debug)]
#[repr(C, align(64))]
pub struct Leaf {
    /// Maps world points into the local frame.
    pub local_from_world: DAffine3,
    /// The centre of the local bounds: rays are moved near it before solving.
    center: DVec3,
    /// The diagonal of the local bounds.
    size: f64,
    /// The primitive in its local frame.
    pub prim: Primitive,
    /// Whether `local_from_world` is a translation alone (its linear part
    /// exactly the identity), so that [`Leaf::local_ray`] adds and does not
    /// multiply.
    moved_only: bool,
    /// The world normals of the flat parts (see [`Primitive::flat_part`]),
    /// mapped once as [`Leaf::normal`] maps any other: a hit on a face or a
    /// cap costs a lookup.
    flat_normals: [DVec3; 6],
    /// Maps local normals to world normals: the inverse transpose of the
    /// linear part of `world_from_local`.
    pub world_normal_from_local: DMat3,
    /// Maps local points into the world.
    pub world_from_local: DAffine3,
    /// World bounds, grown by the model tolerance.
    pub bounds: Aabb,
    /// Its own material or the nearest ancestor's.
    pub material: Option<MaterialRef>,
    /// For a leaf inside a cutter of a difference: the material of the
    /// innermost such difference's first operand (its own, or the one it
    /// inherits), which cut faces may show instead of the cutter's.
    pub host_material: Option<MaterialRef>,
    /// Its own colour or the nearest ancestor's.
    pub color: Option<Rgba>,
    /// A label for reports: the leaf's name, or `kind#N` (N counts leaves
    /// in file order from 1), prefixed with the nearest named ancestor.
    pub label: String,
    /// Where it was written.
    pub pos: SourcePos,
}

impl Leaf {
    /// The world-space spans of `ray` through this leaf that reach into
    /// `[lo, hi]`, regularized at `eps`.
    #[inline]
    /// A mesh's list, which may outgrow its inline room, comes from `spare`.
    fn spans(&self, id: u32, ray: &Ray, lo: f64, hi: f64, eps: f64, spare: &mut Vec<SpanList>) -> SpanList {
        match &self.prim {
            Primitive::Mesh(mesh) => self.mesh_spans(mesh, id, ray, (lo, hi), eps, take_spare(spare)),
            &Primitive::Torus { major, minor } => self.torus_spans(major, minor, id, ray, lo, hi, eps),
            _ => self.span(id, ray, lo, hi, eps).map_or_else(SpanList::new, |s| SpanList::single(s, eps)),
        }
    }

    /// The spans of a mesh leaf: every interval where the line is inside.
    fn mesh_spans(
        &self,
        mesh: &TriMesh,
        id: u32,
        ray: &Ray,
        (lo, hi): (f64, f64),
        eps: f64,
        mut list: SpanList,
    ) -> SpanList {
        let m = &self.local_from_world;
        let o = m.transform_point3(ray.origin);
        let d = m.transform_vector3(ray.dir);
        let tc = (self.center - o).dot(d) / d.length_squared();
        let mut local = smallvec::SmallVec::new();
        mesh.spans(o + d * tc, d, &mut local);
        let hit = |t: f64, tri| Hit { t: t + tc, leaf: id, part: Part::Facet(tri), flip: false };
        // The mesh's spans come sorted. Regularized first, so that which
        // ends fuse does not depend on the window.
        let spans = local.iter().map(|s| Span::new(hit(s.t0, s.tri0), hit(s.t1, s.tri1)));
        list.fill_sorted(spans, eps);
        list.cull(lo - eps, hi + eps);
        list
    }

    /// The local ray of `ray`, with its origin moved to the point nearest
    /// the primitive's centre (so the solvers see small numbers), the shift
    /// `tc` of `t` that move makes, and how precisely the ray is known.
    // Always inlined: returned through memory, its tuple is stored in
    // halves and read back whole, and the failed store forwarding stalled
    // every solve.
    #[inline(always)]
    fn local_ray(&self, ray: &Ray) -> (DVec3, DVec3, f64, Precision) {
        let m = &self.local_from_world;
        // The local origin is a sum of terms this large: `mag` bounds its
        // rounding noise. A leaf that is only moved skips the products with
        // the identity's ones and zeros; its sums are the same to the bit.
        let (o, d, mag) = if self.moved_only {
            (ray.origin + m.translation, ray.dir, (ray.origin.abs() + m.translation.abs()).max_element())
        } else {
            let mag = (m.matrix3.abs() * ray.origin.abs() + m.translation.abs()).max_element();
            (m.transform_point3(ray.origin), m.transform_vector3(ray.dir), mag)
        };
        let noise = TANGENT_ULPS * f64::EPSILON * (mag + self.size);
        // Only slabs (a box's, a cap's) and the cylinder's side read
        // `parallel`; the sphere is spared its two roots and a division.
        let parallel =
            if self.prim.reads_parallel() { noise * d.length() / (o.length() + self.size) } else { 0.0 };
        let prec = Precision { noise, parallel };
        // A moved leaf sees the world ray's unit direction, whose squared
        // length is 1 to rounding: no division. (Any origin near the nearest
        // point serves as well; `tc` is added back to the span exactly as
        // it was taken off.)
        let along = (self.center - o).dot(d);
        let tc = if self.moved_only { along } else { along / d.length_squared() };
        (o + d * tc, d, tc, prec)
    }

    /// The spans of a torus leaf (two at most), regularized at `eps`.
    #[allow(clippy::too_many_arguments)]
    fn torus_spans(
        &self,
        major: f64,
        minor: f64,
        id: u32,
        ray: &Ray,
        lo: f64,
        hi: f64,
        eps: f64,
    ) -> SpanList {
        let (o, d, tc, prec) = self.local_ray(ray);
        let hit = |t: f64, part| Hit { t: t + tc, leaf: id, part, flip: false };
        let local = crate::shape::torus::spans(major, minor, o, d, prec);
        let mut list = SpanList::from_sorted(
            local.into_iter().flatten().map(|s| Span::new(hit(s.t0, s.p0), hit(s.t1, s.p1))),
            eps,
        );
        list.cull(lo - eps, hi + eps);
        list
    }

    /// The world-space span of `ray` through this convex leaf, if any.
    /// Always inlined, for the reason [`Leaf::local_ray`] is.
    #[inline(always)]
    fn span(&self, id: u32, ray: &Ray, lo: f64, hi: f64, eps: f64) -> Option<Span> {
        let (o, d, tc, prec) = self.local_ray(ray);
        let s = self.prim.local_span(o, d, prec)?;
        let (t0, t1) = (s.t0 + tc, s.t1 + tc);
        if !(t1 - t0 > eps) || t1 < lo - eps || t0 > hi + eps {
            return None;
        }
        let hit = |t, part| Hit { t, leaf: id, part, flip: false };
        Some(Span::new(hit(t0, s.p0), hit(t1, s.p1)))
    }

    /// A lower bound on the world distance from `p` to the leaf's surface
    /// (the local bound shrunk by the largest stretch of the local frame).
    #[must_use]
    pub fn surface_distance_bound(&self, p: DVec3) -> f64 {
        let stretch = max_stretch(&self.local_from_world.matrix3);
        self.prim.surface_distance_bound(self.local_from_world.transform_point3(p)) / stretch
    }

    /// A world point of the leaf farthest along world direction `u`.
    #[must_use]
    pub fn support(&self, u: DVec3) -> DVec3 {
        let v = self.world_from_local.matrix3.transpose() * u;
        self.world_from_local.transform_point3(self.prim.support(v))
    }

    /// The outward unit normal of this leaf at world point `p` on `part`.
    #[must_use]
    pub fn normal(&self, p: DVec3, part: crate::span::Part) -> DVec3 {
        if let Some(k) = self.prim.flat_part(part) {
            return self.flat_normals[k];
        }
        let local = self.local_from_world.transform_point3(p);
        (self.world_normal_from_local * self.prim.local_normal(local, part)).normalize_or_zero()
    }
}

/// A material bound to a node: its index in the scene's table, and the
/// frame of the node that set it (textures are mapped in that frame, so
/// they move with the node).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaterialRef {
    /// Index into the scene's material table.
    pub id: u32,
    /// Maps world points into the frame of the node that set the material.
    pub frame_from_world: DAffine3,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Leaf(u32),
    Bool(BoolOp),
}

/// A node of the compiled tree: one cache line (what a walk reads of a
/// union's child before deciding whether to open it).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Node {
    kind: Kind,
    /// Children are `children[first .. first + count]`.
    first: u32,
    count: u32,
    bounds: Aabb,
}

/// A node of a bounding-volume hierarchy over a union's children, as its
/// parent refers to it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct BvhRef {
    /// Inner node: the index of its children's [`BvhPair`] in
    /// `Solid::bvh`. Leaf: the first item in `Solid::bvh_items`.
    first: u32,
    /// 0 for an inner node; otherwise the number of items.
    count: u32,
}

/// The two children of an inner BVH node, their boxes side by side (lane 0
/// and lane 1), so that one pass of two-lane arithmetic clips the ray to
/// both and one cache line holds them. The corners are `f32` offsets from
/// the BVH's origin (the centre of its union's box), rounded outward: a
/// stored box always holds the exact one, and is larger by a few `f32` ulps
/// of the offset (about 10⁻⁷ of the union's size), which only lets a ray
/// test a child it misses.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct BvhPair {
    /// The boxes' low corners, per axis: `[x, y, z][box]`.
    min: [[f32; 2]; 3],
    /// The boxes' high corners.
    max: [[f32; 2]; 3],
    kids: [BvhRef; 2],
}

impl BvhPair {
    /// The pair of boxes `l` and `r`, relative to `origin`.
    fn new(l: &Aabb, r: &Aabb, origin: DVec3, kids: [BvhRef; 2]) -> Self {
        let min = [0, 1, 2].map(|k| [l, r].map(|b| offset_below(b.min[k] - origin[k])));
        let max = [0, 1, 2].map(|k| [l, r].map(|b| offset_above(b.max[k] - origin[k])));
        Self { min, max, kids }
    }

    /// Where the ray from `from` (relative to the BVH's origin) with
    /// reciprocal direction `inv` enters each box within `[lo, hi]`, if it
    /// meets it: [`Aabb::clip`] lane by lane.
    #[inline]
    fn clip(&self, from: DVec3, inv: DVec3, lo: f64, hi: f64) -> [Option<f64>; 2] {
        let (mut near, mut far) = (DVec2::splat(lo), DVec2::splat(hi));
        for k in 0..3 {
            let (o, inv) = (DVec2::splat(from[k]), DVec2::splat(inv[k]));
            let lane = |v: [f32; 2]| DVec2::new(f64::from(v[0]), f64::from(v[1]));
            let a = (lane(self.min[k]) - o) * inv;
            let b = (lane(self.max[k]) - o) * inv;
            near = near.max(a.min(b));
            far = far.min(a.max(b));
        }
        [(near.x <= far.x).then_some(near.x), (near.y <= far.y).then_some(near.y)]
    }
}

/// An `f32` at most `x`, below it by at least one `f32` ulp: that ulp covers
/// the rounding of the `f64` subtraction that gave `x` (an `f32` ulp is
/// 2²⁹ `f64` ulps), and beyond the `f32` range it is −∞.
fn offset_below(x: f64) -> f32 {
    let v = x as f32;
    let v = if f64::from(v) > x { v.next_down() } else { v };
    v.next_down()
}

/// An `f32` at least `x`, as [`offset_below`] from above.
fn offset_above(x: f64) -> f32 {
    let v = x as f32;
    let v = if f64::from(v) < x { v.next_up() } else { v };
    v.next_up()
}

/// Unions with at least this many children get a BVH; below it, testing
/// every child's box is as fast.
const BVH_MIN_CHILDREN: usize = 6;
/// First crossings open unions lazily (see [`Solid::first_crossing`]) only
/// in solids with a union of more than this many children; others are
/// classified whole over the window, which costs their few leaves less than
/// the bookkeeping of how far an answer is exact. Measured in the whole
/// render's instructions: bench1, whose largest union is its ring of 20
/// spheres, takes 1.4 % fewer classified whole; a drilled union of 100
/// spheres 25 % more (a value between the two, not tuned further).
const LAZY_MIN_CHILDREN: usize = 32;
/// Booleans at most this high above their leaves (and with no BVH below)
/// are folded without frames: the recursion of [`Solid::fold`] is as deep.
const MAX_FOLD_HEIGHT: u32 = 4;
/// Items per BVH leaf.
const BVH_LEAF_SIZE: usize = 2;

/// A compiled solid, ready for queries.
#[derive(Clone, Debug)]
pub struct Solid {
    nodes: Vec<Node>,
    children: Vec<u32>,
    bvh: Vec<BvhPair>,
    /// Per node: how a walk opens it.
    opening: Vec<Opening>,
    bvh_items: Vec<u32>,
    leaves: Vec<Leaf>,
    /// `None` for the empty solid.
    root: Option<u32>,
    /// The leaf, when the solid is one convex primitive: its first crossing
    /// is an end of its one span.
    lone_convex: Option<u32>,
    /// Whether first crossings open unions lazily: some union has more
    /// than [`LAZY_MIN_CHILDREN`] children.
    lazy: bool,
    tol: Tolerance,
    model_depth: usize,
    tree_depth: usize,
    source: String,
}

/// Reusable buffers for [`Solid::spans_with`] and [`Solid::first_crossing`].
#[derive(Debug, Default)]
pub struct Scratch {
    stack: Vec<Frame>,
    /// The children each open frame will visit, as a stack of ranges.
    cands: Vec<u32>,
    bvh_stack: Vec<BvhRef>,
    /// The BVH nodes that unions walking their BVH near to far have still
    /// to open, each with where the ray enters its box; a stack of ranges,
    /// one per such open frame.
    bvh_work: Vec<(BvhRef, f64)>,
    /// Span lists that outgrew their inline room, emptied for reuse: after
    /// the first rays, classification allocates nothing.
    spare: Vec<SpanList>,
}

impl Scratch {
    /// Hands back a list that [`Solid::spans_with`] returned, so that its
    /// buffer (if it outgrew its inline room) serves later rays instead of
    /// being freed: a caller that does this allocates nothing per ray.
    pub fn recycle(&mut self, list: SpanList) {
        give_spare(&mut self.spare, list);
    }
}

/// At most this many spilled span lists are kept for reuse (a walk holds
/// about two per open frame).
const MAX_SPARE_LISTS: usize = 64;

/// A list to write into: a spare one with its buffer, or a new one.
#[inline]
fn take_spare(spare: &mut Vec<SpanList>) -> SpanList {
    spare.pop().unwrap_or_default()
}

/// Keeps `list`'s buffer for reuse if it is on the heap.
#[inline]
fn give_spare(spare: &mut Vec<SpanList>, mut list: SpanList) {
    if list.spilled() && spare.len() < MAX_SPARE_LISTS {
        list.clear();
        spare.push(list);
    }
}

/// Puts `new` in `slot`, keeping the old list's buffer for reuse if it is
/// on the heap (the common inline case moves nothing twice).
#[inline]
fn replace_spare(spare: &mut Vec<SpanList>, slot: &mut SpanList, new: SpanList) {
    if slot.spilled() {
        give_spare(spare, std::mem::replace(slot, new));
    } else {
        *slot = new;
    }
}

/// Appends `spans` to a union's gathered `acc` (unsorted until it is
/// regularized), first moving `acc` into a buffer from the pool when the
/// two outgrow its inline room.
#[inline]
fn gather(spare: &mut Vec<SpanList>, acc: &mut SpanList, spans: &[Span]) {
    if !acc.spilled() && acc.len() + spans.len() > INLINE_SPANS {
        let mut room = take_spare(spare);
        room.append_unsorted(acc.as_slice());
        *acc = room;
    }
    acc.append_unsorted(spans);
}

/// Moves the spans of `from` into `to`, whose own are spent, leaving `from`
/// spent: an inline `to` is overwritten (one copy, cheaper than swapping
/// the lists), a spilled one is swapped with `from`, so that its buffer is
/// kept for reuse.
#[inline]
fn hand_over(to: &mut SpanList, from: &mut SpanList) {
    if to.spilled() {
        std::mem::swap(to, from);
    } else {
        *to = std::mem::take(from);
    }
}

/// What a classification must deliver.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Want {
    /// Every span within the window.
    All,
    /// At least the first span end after the window's start: unions with a
    /// BVH open its nodes near to far and stop once their first end is
    /// settled, and every node reports how far its answer is exact.
    First,
}

#[derive(Debug)]
struct Frame {
    node: u32,
    /// The children to visit are `cands[next .. end]`; `start` is where this
    /// frame's range begins.
    start: u32,
    next: u32,
    end: u32,
    acc: SpanList,
    lo: f64,
    hi: f64,
    /// `acc` is exact on `[lo, min(reach, cover))`, where `reach` is the
    /// part of the operands after the first (and of the BVH nodes a lazy
    /// union left unopened): infinite when `acc` is exact on the whole
    /// window (always, for [`Want::All`]).
    reach: f64,
    /// The first operand's part: how far it is exact. For a difference it
    /// moves on past every cutter that spans it, since inside a cutter the
    /// result is empty whatever the operand holds (see [`cover_past`]).
    cover: f64,
    /// For a union walking its BVH near to far: where its range of
    /// `Scratch::bvh_work` begins.
    lazy: Option<u32>,
}

/// How a walk opens a boolean node.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Opening {
    /// A frame visits the children in turn.
    Frame,
    /// Every child is a leaf or a folded boolean, and the node is at most
    /// [`MAX_FOLD_HEIGHT`] above its leaves: its spans are folded at once,
    /// as frames would fold them but without one (see [`Solid::fold`]).
    Fold,
    /// A union with many children: through the BVH over them, whose root
    /// this is (its box is the node's `bounds`). When they are all leaves
    /// (`leaves`), a classification of every span gathers those the BVH
    /// finds without a frame.
    Bvh { root: BvhRef, leaves: bool },
}

/// A node under construction: its children may still be spliced into its parent.
struct Pending {
    kind: Kind,
    children: Vec<u32>,
    bounds: Aabb,
}

impl Solid {
    /// Compiles `model` into a solid.
    ///
    /// # Errors
    /// If a composed transform is singular (for example two tiny scales that
    /// underflow together).
    pub fn build(model: &Model) -> Result<Self, Error> {
        Self::build_with_tolerance(model, REL_MODEL)
    }

    /// Compiles `model` with the relative model tolerance `rel` in place of
    /// [`REL_MODEL`] (see [`Tolerance::for_bounds_rel`]): how the answers on
    /// coincident surfaces depend on the policy. [`Solid::build`] is this
    /// with [`REL_MODEL`].
    ///
    /// # Errors
    /// If `rel` is not in `(0, MAX_REL_MODEL]`, and as [`Solid::build`].
    pub fn build_with_tolerance(model: &Model, rel: f64) -> Result<Self, Error> {
        if !(rel > 0.0 && rel <= MAX_REL_MODEL) {
            return Err(Error::Usage(format!(
                "the relative model tolerance must be above 0 and at most {MAX_REL_MODEL:e}, found {rel:e}"
            )));
        }
        let mut leaves: Vec<Leaf> = Vec::new();
        let mut pending: Vec<Pending> = Vec::new();
        // result[i]: the pending node that model node i compiled to (None: empty).
        let mut result: Vec<Option<u32>> = vec![None; model.nodes.len()];
        let mut model_depth = 0;
        let Some(root) = model.root else {
            return Ok(Self::assemble(model, leaves, pending, None, 0, rel));
        };

        // Top-down: world transforms, labels, colours; leaves in file order.
        struct Down {
            node: usize,
            world_from_parent: DAffine3,
            named: Option<usize>,
            color: Option<Rgba>,
            material: Option<MaterialRef>,
            host: Option<MaterialRef>,
            depth: usize,
        }
        let mut order: Vec<usize> = Vec::with_capacity(model.nodes.len());
        let mut stack = vec![Down {
            node: root,
            world_from_parent: DAffine3::IDENTITY,
            named: None,
            color: None,
            material: None,
            host: None,
            depth: 1,
        }];
        while let Some(Down { node, world_from_parent, named, color, material, host, depth }) = stack.pop() {
            let m = &model.nodes[node];
            model_depth = model_depth.max(depth);
            order.push(node);
            let world_from_local = world_from_parent * m.parent_from_local;
            let color = m.color.or(color);
            let material = match m.material {
                // A node whose own transform is singular has only singular
                // leaves below it, which are refused; the frame is unused.
                Some(id) => Some(MaterialRef { id, frame_from_world: world_from_local.inverse() }),
                None => material,
            };
            match &m.kind {
                NodeKind::Primitive(prim) => {
                    let prim = prim.clone();
                    check_invertible(&world_from_local).map_err(|e| Error::at(&model.source, m.pos, e.0))?;
                    let local_from_world = world_from_local.inverse();
                    let id = leaves.len() as u32;
                    let kind = prim.kind_name();
                    let label = match (&m.name, named) {
                        (Some(n), _) => n.clone(),
                        (None, Some(a)) => {
                            format!("{}/{kind}#{}", model.nodes[a].name.as_deref().unwrap_or(""), id + 1)
                        }
                        (None, None) => format!("{kind}#{}", id + 1),
                    };
                    let local = prim.local_bounds();
                    let world_normal_from_local = local_from_world.matrix3.transpose();
                    leaves.push(Leaf {
                        prim,
                        world_from_local,
                        local_from_world,
                        world_normal_from_local,
                        flat_normals: FLAT_NORMALS.map(|n| (world_normal_from_local * n).normalize_or_zero()),
                        bounds: local.transformed(&world_from_local),
                        label,
                        pos: m.pos,
                        color,
                        material,
                        host_material: host,
                        center: local.center(),
                        size: local.diagonal(),
                        moved_only: local_from_world.matrix3 == DMat3::IDENTITY,
                    });
                    pending.push(Pending {
                        kind: Kind::Leaf(id),
                        children: Vec::new(),
                        bounds: leaves[id as usize].bounds,
                    });
                    result[node] = Some(pending.len() as u32 - 1);
                }
                NodeKind::Bool(_) => {
                    let named = if m.name.is_some() { Some(node) } else { named };
                    // Cutters of a difference remember what its first operand shows.
                    let first_material = |c: usize| match model.nodes[c].material {
                        Some(id) => Some(MaterialRef {
                            id,
                            frame_from_world: (world_from_local * model.nodes[c].parent_from_local).inverse(),
                        }),
                        None => material,
                    };
                    let cut_host = match (op_of(m), m.children.first()) {
                        (Some(BoolOp::Difference), Some(&c)) => first_material(c).or(host),
                        _ => host,
                    };
                    // Push in reverse so that children pop in file order.
                    for (k, &c) in m.children.iter().enumerate().rev() {
                        let is_cutter = op_of(m) == Some(BoolOp::Difference) && k > 0;
                        stack.push(Down {
                            node: c,
                            world_from_parent: world_from_local,
                            named,
                            color,
                            material,
                            host: if is_cutter { cut_host } else { host },
                            depth: depth + 1,
                        });
                    }
                }
            }
        }

        // Bottom-up: booleans, with flattening and simplification.
        for &node in order.iter().rev() {
            let m = &model.nodes[node];
            let NodeKind::Bool(op) = m.kind else { continue };
            let kids: Vec<Option<u32>> = m.children.iter().map(|&c| result[c]).collect();
            result[node] = combine_pending(&mut pending, op, &kids);
        }
        let solid = Self::assemble(model, leaves, pending, result[root], model_depth, rel);
        solid.check_scale(model)?;
        Ok(solid)
    }

    /// Rejects models the f64 kernel cannot answer for: coordinates beyond
    /// [`MAX_COORD`], primitives smaller than [`MIN_SIZE`] or thinner than
    /// the model tolerance (regularization would remove them, so they are
    /// certainly a mistake).
    fn check_scale(&self, model: &Model) -> Result<(), Error> {
        let b = self.bounds();
        if b.is_empty() {
            return Ok(());
        }
        let fail = |pos: SourcePos, msg: String| Err(Error::at(&model.source, pos, msg));
        if self.tol.max_coord > MAX_COORD {
            let reach = |b: &Aabb| b.min.abs().max(b.max.abs()).max_element();
            let far = self.leaves.iter().max_by(|a, b| reach(&a.bounds).total_cmp(&reach(&b.bounds)));
            let (pos, what) =
                far.map_or((SourcePos::default(), String::new()), |l| (l.pos, format!(" at `{}`", l.label)));
            return fail(
                pos,
                format!(
                    "the model reaches coordinate {:e}{what}, beyond the supported {MAX_COORD:e}",
                    self.tol.max_coord
                ),
            );
        }
        for leaf in &self.leaves {
            // An upper bound on the primitive's thinnest width in the world
            // (first: far from the origin, the tolerance outgrows a primitive
            // before rounding loses its bounds).
            let ext = leaf.prim.local_bounds();
            let thinnest = (ext.max - ext.min).min_element();
            let stretch = max_stretch(&leaf.world_from_local.matrix3);
            if thinnest * stretch <= self.tol.linear {
                return fail(
                    leaf.pos,
                    format!(
                        "{} `{}` is at most {:.3e} thick, not more than the model tolerance {:.3e}: it would vanish",
                        leaf.prim.kind_name(),
                        leaf.label,
                        thinnest * stretch,
                        self.tol.linear
                    ),
                );
            }
            let size = (leaf.bounds.max - leaf.bounds.min).max_element() - 2.0 * self.tol.linear;
            if size < MIN_SIZE {
                return fail(
                    leaf.pos,
                    format!(
                        "{} `{}` is {size:.3e} across, below the supported {MIN_SIZE:e}",
                        leaf.prim.kind_name(),
                        leaf.label
                    ),
                );
            }
        }
        Ok(())
    }

    /// Compacts the pending nodes reachable from `root` into preorder, grows
    /// bounds by the tolerance and computes the tree depth.
    fn assemble(
        model: &Model,
        mut leaves: Vec<Leaf>,
        mut pending: Vec<Pending>,
        root: Option<u32>,
        model_depth: usize,
        rel: f64,
    ) -> Self {
        let bounds = root.map_or(Aabb::EMPTY, |r| pending[r as usize].bounds);
        // The tolerance scales with the model as written, all its primitives:
        // an intersection may leave a far smaller (even flat) result.
        let tol = Tolerance::for_bounds_rel(&leaves.iter().fold(Aabb::EMPTY, |b, l| b.union(&l.bounds)), rel);
        for leaf in &mut leaves {
            leaf.bounds = leaf.bounds.inflate(tol.linear);
        }
        let mut nodes: Vec<Node> = Vec::new();
        let mut children: Vec<u32> = Vec::new();
        let mut tree_depth = 0;
        if let Some(r) = root {
            // Breadth-first by levels keeps each node's children contiguous.
            let mut queue = std::collections::VecDeque::new();
            nodes.push(Node {
                kind: pending[r as usize].kind,
                first: 0,
                count: 0,
                bounds: bounds.inflate(tol.linear),
            });
            queue.push_back((r, 0usize, 1usize));
            while let Some((p, at, depth)) = queue.pop_front() {
                tree_depth = tree_depth.max(depth);
                let kids = std::mem::take(&mut pending[p as usize].children);
                nodes[at].first = children.len() as u32;
                nodes[at].count = kids.len() as u32;
                for c in kids {
                    let pc = &pending[c as usize];
                    children.push(nodes.len() as u32);
                    queue.push_back((c, nodes.len(), depth + 1));
                    nodes.push(Node {
                        kind: pc.kind,
                        first: 0,
                        count: 0,
                        bounds: pc.bounds.inflate(tol.linear),
                    });
                }
            }
        }
        let (mut bvh, mut bvh_items, mut opening) =
            (Vec::new(), Vec::new(), vec![Opening::Frame; nodes.len()]);
        for i in 0..nodes.len() {
            let n = nodes[i];
            let kids = &children[n.first as usize..(n.first + n.count) as usize];
            if n.kind == Kind::Bool(BoolOp::Union) && n.count as usize >= BVH_MIN_CHILDREN {
                let items: Vec<(u32, Aabb)> = kids.iter().map(|&c| (c, nodes[c as usize].bounds)).collect();
                let root = build_bvh(items, n.bounds.center(), &mut bvh, &mut bvh_items);
                let leaves = kids.iter().all(|&c| matches!(nodes[c as usize].kind, Kind::Leaf(_)));
                opening[i] = Opening::Bvh { root, leaves };
            }
        }
        // Children come after their parents: heights over the leaves are
        // known once the later nodes are done.
        let mut height = vec![0; nodes.len()];
        for i in (0..nodes.len()).rev() {
            let n = nodes[i];
            if matches!(n.kind, Kind::Leaf(_)) || opening[i] != Opening::Frame {
                continue;
            }
            let kids = &children[n.first as usize..(n.first + n.count) as usize];
            let foldable = |c: u32| match nodes[c as usize].kind {
                Kind::Leaf(_) => Some(0),
                Kind::Bool(_) => (opening[c as usize] == Opening::Fold).then_some(height[c as usize]),
            };
            if let Some(h) = kids.iter().try_fold(0, |h, &c| foldable(c).map(|k| h.max(k)))
                && h < MAX_FOLD_HEIGHT
            {
                (opening[i], height[i]) = (Opening::Fold, h + 1);
            }
        }
        let lazy =
            nodes.iter().any(|n| n.kind == Kind::Bool(BoolOp::Union) && n.count as usize > LAZY_MIN_CHILDREN);
        let lone_convex = match nodes.first() {
            Some(&Node { kind: Kind::Leaf(l), .. }) if leaves[l as usize].prim.is_convex() => Some(l),
            _ => None,
        };
        Self {
            root: root.map(|_| 0),
            lone_convex,
            lazy,
            nodes,
            children,
            bvh,
            opening,
            bvh_items,
            leaves,
            tol,
            model_depth,
            tree_depth,
            source: model.source.clone(),
        }
    }

    /// The tolerances of this model.
    #[must_use]
    pub fn tolerance(&self) -> &Tolerance {
        &self.tol
    }

    /// The world bounds of the solid (grown by the tolerance), empty for the
    /// empty solid.
    #[must_use]
    pub fn bounds(&self) -> Aabb {
        self.root.map_or(Aabb::EMPTY, |r| self.nodes[r as usize].bounds)
    }

    /// The leaves, indexed by [`Hit::leaf`].
    #[must_use]
    pub fn leaves(&self) -> &[Leaf] {
        &self.leaves
    }

    /// How many primitives the model holds (after simplification: a leaf of
    /// an empty intersection still counts, as written).
    #[must_use]
    pub fn primitive_count(&self) -> usize {
        self.leaves.len()
    }

    /// The nesting depth of the model as written.
    #[must_use]
    pub fn model_depth(&self) -> usize {
        self.model_depth
    }

    /// The depth of the compiled tree, after flattening.
    #[must_use]
    pub fn tree_depth(&self) -> usize {
        self.tree_depth
    }

    /// The name of the file the model came from.
    #[must_use]
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Whether the solid is empty by construction (no leaf survives).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.root.is_none()
    }

    /// The spans of `ray` inside the solid, exact within `[lo, hi]`.
    ///
    /// Spans that reach into the window are returned whole where the tree
    /// allows; ends outside the window may be cut by pruning.
    #[must_use]
    pub fn spans(&self, ray: &Ray, lo: f64, hi: f64) -> SpanList {
        self.spans_with(ray, lo, hi, &mut Scratch::default())
    }

    /// [`Solid::spans`] with reusable buffers.
    pub fn spans_with(&self, ray: &Ray, lo: f64, hi: f64, scratch: &mut Scratch) -> SpanList {
        self.walk(ray, lo, hi, None, Want::All, scratch).0
    }

    /// The first crossing of the solid's surface by `ray` after `lo`, and
    /// whether the ray enters there: the first span end past `lo` that
    /// [`Solid::spans_with`] over `[lo, hi]` gives, found without
    /// classifying the rest of the ray. Unions open their BVH near to far
    /// and stop once their first end is settled; when a boolean above them
    /// removes that end, the walk goes on from where the answer was exact.
    /// (A solid with no union of more than 32 children, `LAZY_MIN_CHILDREN`,
    /// is classified whole over the window instead.)
    pub fn first_crossing(&self, ray: &Ray, lo: f64, hi: f64, scratch: &mut Scratch) -> Option<(Hit, bool)> {
        let window = self.bounds().clip(ray, lo, hi)?;
        self.first_crossing_clipped(ray, lo, hi, window, scratch)
    }

    /// [`Solid::first_crossing`] for a caller that has clipped the ray to
    /// the solid's bounds already (to cull the solid): `window` is what
    /// `self.bounds().clip(ray, lo, hi)` gave, and the walk starts from it
    /// instead of clipping again.
    #[inline]
    pub fn first_crossing_clipped(
        &self,
        ray: &Ray,
        lo: f64,
        hi: f64,
        window: (f64, f64),
        scratch: &mut Scratch,
    ) -> Option<(Hit, bool)> {
        debug_assert_eq!(self.bounds().clip(ray, lo, hi), Some(window), "not the solid's clipped window");
        // A lone convex primitive: its one span, without a list.
        if let Some(l) = self.lone_convex {
            let eps = self.tol.for_ray(ray.origin);
            let s = self.leaves[l as usize].span(l, ray, window.0, window.1, eps)?;
            return if s.enter.t > lo {
                Some((s.enter, true))
            } else {
                (s.exit.t > lo).then_some((s.exit, false))
            };
        }
        self.walk_first_crossing(ray, lo, hi, window, scratch)
    }

    /// [`Solid::first_crossing`], opening every union that has a BVH lazily
    /// whatever its size (of a solid with no union larger than
    /// [`LAZY_MIN_CHILDREN`], which `first_crossing` classifies whole): for
    /// tests, which hold the lazy walk to the full classification on small
    /// trees too.
    #[doc(hidden)]
    #[must_use]
    pub fn first_crossing_lazily(
        &self,
        ray: &Ray,
        lo: f64,
        hi: f64,
        scratch: &mut Scratch,
    ) -> Option<(Hit, bool)> {
        let window = self.bounds().clip(ray, lo, hi)?;
        if self.lone_convex.is_some() || self.bvh.is_empty() {
            return self.first_crossing_clipped(ray, lo, hi, window, scratch);
        }
        self.lazy_first_crossing(ray, lo, hi, window, scratch)
    }

    /// [`Solid::first_crossing_clipped`] by walking the tree.
    fn walk_first_crossing(
        &self,
        ray: &Ray,
        lo: f64,
        hi: f64,
        window: (f64, f64),
        scratch: &mut Scratch,
    ) -> Option<(Hit, bool)> {
        if self.lazy {
            return self.lazy_first_crossing(ray, lo, hi, window, scratch);
        }
        let (spans, _) = self.walk(ray, lo, hi, Some(window), Want::All, scratch);
        let found = first_end_after(&spans, lo, lo);
        give_spare(&mut scratch.spare, spans);
        found
    }

    /// [`Solid::walk_first_crossing`] opening unions with a BVH lazily.
    fn lazy_first_crossing(
        &self,
        ray: &Ray,
        lo: f64,
        hi: f64,
        window: (f64, f64),
        scratch: &mut Scratch,
    ) -> Option<(Hit, bool)> {
        let (mut from, mut clipped) = (lo, Some(window));
        loop {
            let (spans, reach) = self.walk(ray, from, hi, clipped.take(), Want::First, scratch);
            // Ends before `from` are not exact on a later pass; the first
            // pass found none in `[lo, from)`.
            let found = first_end_after(&spans, lo, from);
            give_spare(&mut scratch.spare, spans);
            match found {
                Some((hit, _)) if hit.t >= reach && reach < hi => {}
                None if reach < hi => {}
                found => return found,
            }
            // Exact only on [from, reach), with no end there: go on from
            // `reach`, which lies past `from` (see `pull`).
            from = reach;
        }
    }

    /// Classifies `ray` over `[lo, hi]`: its spans, and how far they are
    /// exact (`[lo, reach)`; infinite when they are exact on the window).
    /// `clipped` is the window clipped to the solid's bounds, if the caller
    /// has it.
    #[inline(always)]
    fn walk(
        &self,
        ray: &Ray,
        lo: f64,
        hi: f64,
        clipped: Option<(f64, f64)>,
        want: Want,
        scratch: &mut Scratch,
    ) -> (SpanList, f64) {
        let Some(root) = self.root else { return (SpanList::new(), f64::INFINITY) };
        let eps = self.tol.for_ray(ray.origin);
        let clip_root = || clipped.or_else(|| self.nodes[root as usize].bounds.clip(ray, lo, hi));
        // A lone primitive needs no frames.
        if let Kind::Leaf(l) = self.nodes[root as usize].kind {
            let spans = match clip_root() {
                Some((lo, hi)) => self.leaves[l as usize].spans(l, ray, lo, hi, eps, &mut scratch.spare),
                None => SpanList::new(),
            };
            return (spans, f64::INFINITY);
        }
        // Nor does a folded boolean.
        if let Kind::Bool(op) = self.nodes[root as usize].kind
            && self.opening[root as usize] == Opening::Fold
        {
            let mut spans = SpanList::new();
            if let Some(window) = clip_root() {
                self.fold(&self.nodes[root as usize], op, ray, window, eps, &mut scratch.spare, &mut spans);
            }
            return (spans, f64::INFINITY);
        }
        scratch.stack.clear();
        scratch.cands.clear();
        scratch.bvh_work.clear();
        // `value` carries a finished node's spans, and how far they are
        // exact, up to its parent frame; it stays in place, and lists are
        // swapped in and out of it rather than moved through returns.
        let mut value = SpanList::new();
        // Whether the top frame is to descend into its next child (else
        // `value` holds a finished node's spans).
        let mut descend = match clip_root() {
            Some(window) => self.enter_within(root, ray, window, eps, want, scratch, &mut value),
            None => false,
        };
        // How far `value` is exact: only a finished frame can stop short.
        let mut reach = f64::INFINITY;
        loop {
            if descend {
                let f = scratch.stack.last().expect("a frame is open");
                let child = scratch.cands[f.next as usize];
                let (lo, hi) = (f.lo, f.hi);
                descend = self.enter(child, ray, lo, hi, eps, want, scratch, &mut value);
                continue;
            }
            let Some(f) = scratch.stack.last_mut() else { return (value, reach) };
            let f: &mut Frame = f;
            let Kind::Bool(op) = self.nodes[f.node as usize].kind else {
                unreachable!("only booleans push frames")
            };
            let first = f.next == f.start;
            if first {
                f.cover = reach;
            } else {
                if f.cover < f64::INFINITY && op == BoolOp::Difference {
                    f.cover = cover_past(&value, f.cover, reach, eps);
                }
                f.reach = f.reach.min(reach);
            }
            reach = f64::INFINITY;
            let spare = &mut scratch.spare;
            // What is left in `value` is spent: the next leaf's spans replace
            // it, keeping its buffer for reuse.
            if first || (f.acc.is_empty() && op == BoolOp::Union) {
                hand_over(&mut f.acc, &mut value);
            } else if op == BoolOp::Union && f.lazy.is_none() {
                // Gathered unsorted and merged once when the union completes:
                // folding pairwise would be quadratic in the children hit.
                gather(spare, &mut f.acc, value.as_slice());
            } else if !value.is_empty() || op == BoolOp::Intersection {
                // A lazy union keeps its spans merged, to see when its first
                // end is settled (few children are visited before it is).
                let mut out = take_spare(spare);
                f.acc.combine_into(value.as_slice(), op, eps, &mut out);
                replace_spare(spare, &mut f.acc, out);
            }
            f.next += 1;
            let mut done = f.next == f.end || (op != BoolOp::Union && f.acc.is_empty());
            if done && let Some(base) = f.lazy {
                let (work, cands) = (&mut scratch.bvh_work, &mut scratch.cands);
                let origin = self.nodes[f.node as usize].bounds.center();
                done = !pull((&self.bvh, &self.bvh_items, origin), f, base, ray, eps, work, cands);
            }
            descend = !done;
            if done {
                hand_over(&mut value, &mut f.acc);
                if f.acc.spilled() {
                    give_spare(spare, std::mem::take(&mut f.acc));
                }
                let (start, lazy) = (f.start, f.lazy);
                reach = f.reach.min(f.cover);
                // Dropped in place: its list is inline and empty now.
                scratch.stack.truncate(scratch.stack.len() - 1);
                scratch.cands.truncate(start as usize);
                if let Some(base) = lazy {
                    scratch.bvh_work.truncate(base as usize);
                }
                if op == BoolOp::Union {
                    value.regularize(eps);
                }
            } else if op != BoolOp::Union {
                // The result lies within the accumulated spans, and is exact
                // only before `reach`: later operands need only be
                // classified there.
                if let Some((a, b)) = f.acc.extent() {
                    f.lo = f.lo.max(a - eps);
                    f.hi = f.hi.min(b + eps).min(f.reach.min(f.cover));
                }
            }
        }
    }

    /// Starts evaluating `node` over `[lo, hi]`: puts its spans (exact on
    /// the whole window) in `value` at once for a leaf, a bounding-box miss
    /// or a union none of whose children the ray meets, and returns false;
    /// otherwise pushes a frame and returns true. What `value` held is
    /// spent (its buffer is kept for reuse).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn enter(
        &self,
        id: u32,
        ray: &Ray,
        lo: f64,
        hi: f64,
        eps: f64,
        want: Want,
        scratch: &mut Scratch,
        value: &mut SpanList,
    ) -> bool {
        match self.nodes[id as usize].bounds.clip(ray, lo, hi) {
            Some(window) => self.enter_within(id, ray, window, eps, want, scratch, value),
            None => {
                value.clear();
                false
            }
        }
    }

    /// [`Solid::enter`] once the ray is clipped to the node's bounds: over
    /// `(lo, hi)`, the part of the window inside them.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn enter_within(
        &self,
        id: u32,
        ray: &Ray,
        (lo, hi): (f64, f64),
        eps: f64,
        want: Want,
        scratch: &mut Scratch,
        value: &mut SpanList,
    ) -> bool {
        let node = &self.nodes[id as usize];
        match node.kind {
            Kind::Leaf(l) => {
                let spans = self.leaves[l as usize].spans(l, ray, lo, hi, eps, &mut scratch.spare);
                replace_spare(&mut scratch.spare, value, spans);
                false
            }
            Kind::Bool(op) => {
                let opening = self.opening[id as usize];
                if opening == Opening::Fold {
                    // Exact on the whole window, as frames with no BVH are.
                    self.fold(node, op, ray, (lo, hi), eps, &mut scratch.spare, value);
                    return false;
                }
                let start = scratch.cands.len() as u32;
                if want == Want::All
                    && let Opening::Bvh { root, leaves: true } = opening
                {
                    self.bvh_candidates(id, root, ray, lo, hi, scratch);
                    self.gather_leaves(start as usize, ray, (lo, hi), eps, scratch, value);
                    return false;
                }
                let lazy = match opening {
                    Opening::Bvh { root, .. } if want == Want::First => {
                        // Near to far: the root's box was clipped above.
                        let base = scratch.bvh_work.len() as u32;
                        scratch.bvh_work.push((root, lo));
                        Some(base)
                    }
                    Opening::Bvh { root, .. } => {
                        self.bvh_candidates(id, root, ray, lo, hi, scratch);
                        None
                    }
                    Opening::Frame | Opening::Fold => {
                        scratch.cands.extend_from_slice(
                            &self.children[node.first as usize..(node.first + node.count) as usize],
                        );
                        None
                    }
                };
                let end = scratch.cands.len() as u32;
                if lazy.is_none() && end == start {
                    value.clear();
                    return false;
                }
                scratch.stack.push(Frame {
                    node: id,
                    start,
                    next: start,
                    end,
                    acc: SpanList::new(),
                    lo,
                    hi,
                    reach: f64::INFINITY,
                    cover: f64::INFINITY,
                    lazy,
                });
                if let Some(base) = lazy {
                    let f = scratch.stack.last_mut().expect("just pushed");
                    let (work, cands) = (&mut scratch.bvh_work, &mut scratch.cands);
                    let origin = node.bounds.center();
                    if !pull((&self.bvh, &self.bvh_items, origin), f, base, ray, eps, work, cands) {
                        scratch.stack.pop();
                        scratch.bvh_work.truncate(base as usize);
                        value.clear();
                        return false;
                    }
                }
                true
            }
        }
    }

    /// The spans of the boolean `node` (opened by [`Opening::Fold`]) over
    /// `(lo, hi)`, the window clipped to its bounds, put in `value` (whose
    /// spans are spent): what frames of the walk would find, fold for fold
    /// and to the bit, without them. Each child is clipped to its box (and
    /// a boolean child folded in turn); a union gathers its children's
    /// spans and merges them once, an intersection or a difference folds
    /// them in turn, stops once nothing is left and classifies later
    /// children only over the extent of what is.
    #[allow(clippy::too_many_arguments)]
    fn fold(
        &self,
        node: &Node,
        op: BoolOp,
        ray: &Ray,
        (mut lo, mut hi): (f64, f64),
        eps: f64,
        spare: &mut Vec<SpanList>,
        value: &mut SpanList,
    ) {
        let kids = &self.children[node.first as usize..(node.first + node.count) as usize];
        let mut acc = SpanList::new();
        for (k, &c) in kids.iter().enumerate() {
            let child = &self.nodes[c as usize];
            let spans = match (child.bounds.clip(ray, lo, hi), child.kind) {
                (Some((a, b)), Kind::Leaf(l)) => self.leaves[l as usize].spans(l, ray, a, b, eps, spare),
                (Some(window), Kind::Bool(op)) => {
                    let mut spans = SpanList::new();
                    self.fold(child, op, ray, window, eps, spare, &mut spans);
                    spans
                }
                (None, _) => SpanList::new(),
            };
            if k == 0 || (acc.is_empty() && op == BoolOp::Union) {
                replace_spare(spare, &mut acc, spans);
            } else {
                if op == BoolOp::Union {
                    gather(spare, &mut acc, spans.as_slice());
                } else if !spans.is_empty() || op == BoolOp::Intersection {
                    let mut out = take_spare(spare);
                    acc.combine_into(spans.as_slice(), op, eps, &mut out);
                    replace_spare(spare, &mut acc, out);
                }
                give_spare(spare, spans);
            }
            if op != BoolOp::Union {
                // The result lies within `acc`.
                let Some((a, b)) = acc.extent() else { break };
                lo = lo.max(a - eps);
                hi = hi.min(b + eps);
            }
        }
        if op == BoolOp::Union {
            acc.regularize(eps);
        }
        replace_spare(spare, value, acc);
    }

    /// The union of the leaves `scratch.cands[start..]` (which are taken
    /// off it) over `(lo, hi)`, put in `value` (whose spans are spent): what
    /// a frame of the walk would find, to the bit, without the frame.
    #[inline(never)]
    fn gather_leaves(
        &self,
        start: usize,
        ray: &Ray,
        (lo, hi): (f64, f64),
        eps: f64,
        scratch: &mut Scratch,
        value: &mut SpanList,
    ) {
        let (cands, spare) = (&mut scratch.cands, &mut scratch.spare);
        let mut acc = SpanList::new();
        for &c in &cands[start..] {
            let child = &self.nodes[c as usize];
            let Kind::Leaf(l) = child.kind else { unreachable!("only leaves are gathered") };
            let Some((a, b)) = child.bounds.clip(ray, lo, hi) else { continue };
            let spans = self.leaves[l as usize].spans(l, ray, a, b, eps, spare);
            if acc.is_empty() {
                replace_spare(spare, &mut acc, spans);
                continue;
            }
            gather(spare, &mut acc, spans.as_slice());
            give_spare(spare, spans);
        }
        cands.truncate(start);
        acc.regularize(eps);
        replace_spare(spare, value, acc);
    }

    /// Appends to `scratch.cands` the union children whose BVH leaves the
    /// ray meets within `[lo, hi]`.
    #[allow(clippy::too_many_arguments)]
    fn bvh_candidates(&self, node: u32, root: BvhRef, ray: &Ray, lo: f64, hi: f64, scratch: &mut Scratch) {
        let from = ray.origin - self.nodes[node as usize].bounds.center();
        let stack = &mut scratch.bvh_stack;
        stack.clear();
        stack.push(root);
        while let Some(n) = stack.pop() {
            if n.count == 0 {
                let pair = &self.bvh[n.first as usize];
                for (kid, t) in pair.kids.iter().zip(pair.clip(from, ray.inv_dir, lo, hi)) {
                    if t.is_some() {
                        stack.push(*kid);
                    }
                }
            } else {
                scratch
                    .cands
                    .extend_from_slice(&self.bvh_items[n.first as usize..(n.first + n.count) as usize]);
            }
        }
    }

    /// The spans of `ray` through leaf `l` alone, ignoring the tree (one at
    /// most for a convex primitive).
    #[must_use]
    pub fn leaf_spans(&self, l: u32, ray: &Ray) -> SpanList {
        let eps = self.tol.for_ray(ray.origin);
        self.leaves[l as usize].spans(l, ray, f64::NEG_INFINITY, f64::INFINITY, eps, &mut Vec::new())
    }

    /// The outward unit normal of the solid at a span end `hit` on `ray`.
    #[must_use]
    pub fn normal(&self, ray: &Ray, hit: &Hit) -> DVec3 {
        let n = self.leaves[hit.leaf as usize].normal(ray.at(hit.t), hit.part);
        if hit.flip { -n } else { n }
    }
}

/// The first end of `spans` past `lo` and not before `from`, and whether
/// it is an entry.
#[inline]
fn first_end_after(spans: &SpanList, lo: f64, from: f64) -> Option<(Hit, bool)> {
    spans.as_slice().iter().find_map(|s| {
        if s.enter.t > lo && s.enter.t >= from {
            Some((s.enter, true))
        } else if s.exit.t > lo && s.exit.t >= from {
            Some((s.exit, false))
        } else {
            None
        }
    })
}

/// How far a difference's result is exact, from `cover` (how far it was)
/// and the spans of one of its cutters, exact before `reach`: past a
/// cutter's span that starts before `cover` and ends after it.
///
/// Inside a cutter the difference is empty whatever its first operand
/// holds, so a first operand known only up to `cover` leaves the result
/// exact up to where the cutter ends. Both ends keep `2 eps` of margin:
/// within `eps` of a cutter's faces, ends of the operand can fuse with
/// them, and the operand is not known there.
///
/// This is what spares a second pass for every solid in a hole's way: a
/// ray down a hole drilled through a union of many parts finds the union's
/// nearest parts inside the hole, cut away, and goes on from the far end of
/// the hole instead of from the first part.
fn cover_past(cutter: &SpanList, cover: f64, reach: f64, eps: f64) -> f64 {
    cutter.as_slice().iter().fold(cover, |c, s| {
        if s.enter.t <= c - 2.0 * eps && s.exit.t - 2.0 * eps > c {
            (s.exit.t - 2.0 * eps).min(reach).max(c)
        } else {
            c
        }
    })
}

/// For a union frame walking its BVH near to far (its stack of BVH nodes
/// to open, each with where the ray enters its box, is `work[base..]`):
/// appends to `cands` the items of the next BVH leaf the ray meets and
/// returns true, or returns false when none is left to open.
///
/// Once the frame's spans have an end `e` past `lo`, a node whose box the
/// ray enters beyond `e + 2 eps` cannot move it (spans lie in their boxes,
/// and fusion moves ends by less than `eps`): it is not opened, and the
/// frame is exact only up to `2 eps` before that box. Nearer children are
/// pushed last, so they are opened first.
#[allow(clippy::too_many_arguments)]
fn pull(
    (bvh, items, origin): (&[BvhPair], &[u32], DVec3),
    f: &mut Frame,
    base: u32,
    ray: &Ray,
    eps: f64,
    work: &mut Vec<(BvhRef, f64)>,
    cands: &mut Vec<u32>,
) -> bool {
    let base = base as usize;
    let from = ray.origin - origin;
    let settled = f.acc.first_end_from(f.lo).map_or(f64::INFINITY, |e| e + 2.0 * eps);
    while work.len() > base {
        // The nearer child of a pair is taken at once, not pushed and
        // popped again: the order of visits is the same.
        let (mut node, mut t) = work.pop().expect("the range is not empty");
        loop {
            if t > settled {
                f.reach = f.reach.min(t - 2.0 * eps);
                break;
            }
            if node.count > 0 {
                cands.extend_from_slice(&items[node.first as usize..(node.first + node.count) as usize]);
                f.end = cands.len() as u32;
                return true;
            }
            let pair = &bvh[node.first as usize];
            let [a, b] = pair.clip(from, ray.inv_dir, f.lo, f.hi);
            let (a, b) = (a.map(|t| (pair.kids[0], t)), b.map(|t| (pair.kids[1], t)));
            (node, t) = match (a, b) {
                (Some(a), Some(b)) => {
                    let (near, far) = if a.1 <= b.1 { (a, b) } else { (b, a) };
                    work.push(far);
                    near
                }
                (Some(x), None) | (None, Some(x)) => x,
                (None, None) => break,
            };
        }
    }
    false
}

/// The boolean operator of a model node, if it is one.
fn op_of(m: &crate::model::ModelNode) -> Option<BoolOp> {
    match m.kind {
        NodeKind::Bool(op) => Some(op),
        NodeKind::Primitive(_) => None,
    }
}

/// An upper bound on how much `m` stretches any vector: its Frobenius norm,
/// which is at least its largest singular value.
fn max_stretch(m: &DMat3) -> f64 {
    (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()).sqrt()
}

/// Appends `c` to `list`, or, when it is a boolean of kind `flat`, moves its
/// children there instead.
fn push_flat(list: &mut Vec<u32>, pending: &mut [Pending], c: u32, flat: BoolOp) {
    if pending[c as usize].kind == Kind::Bool(flat) {
        list.append(&mut pending[c as usize].children);
    } else {
        list.push(c);
    }
}

/// Combines compiled children under `op`, flattening and simplifying.
/// Chains of one commutative operator merge small into large (the longest
/// child list is taken whole), so even 100 000-level chains stay linear.
fn combine_pending(pending: &mut Vec<Pending>, op: BoolOp, kids: &[Option<u32>]) -> Option<u32> {
    let mut list: Vec<u32> = Vec::new();
    match op {
        BoolOp::Union | BoolOp::Intersection => {
            if op == BoolOp::Intersection && kids.iter().any(Option::is_none) {
                return None;
            }
            let mut live: Vec<u32> = kids.iter().flatten().copied().collect();
            let same = |c: u32| pending[c as usize].kind == Kind::Bool(op);
            if let Some(big) = (0..live.len())
                .filter(|&i| same(live[i]))
                .max_by_key(|&i| pending[live[i] as usize].children.len())
            {
                list = std::mem::take(&mut pending[live.swap_remove(big) as usize].children);
            }
            for c in live {
                push_flat(&mut list, pending, c, op);
            }
        }
        BoolOp::Difference => {
            let first = (*kids.first()?)?;
            push_flat(&mut list, pending, first, BoolOp::Difference);
            for &c in kids[1..].iter().flatten() {
                // A − (B ∪ C) = A − B − C.
                push_flat(&mut list, pending, c, BoolOp::Union);
            }
        }
    }
    if list.is_empty() {
        return None;
    }
    if list.len() == 1 {
        return Some(list[0]);
    }
    // From the direct children: a spliced child's box already bounds its
    // own children, and folding over the spliced list would make nested
    // chains quadratic.
    let bounds = match op {
        BoolOp::Union => {
            kids.iter().flatten().fold(Aabb::EMPTY, |b, &c| b.union(&pending[c as usize].bounds))
        }
        BoolOp::Intersection => {
            let b = kids.iter().flatten().fold(Aabb::new(DVec3::NEG_INFINITY, DVec3::INFINITY), |b, &c| {
                b.intersection(&pending[c as usize].bounds)
            });
            if b.is_empty() {
                return None;
            }
            b
        }
        BoolOp::Difference => pending[list[0] as usize].bounds,
    };
    pending.push(Pending { kind: Kind::Bool(op), children: list, bounds });
    Some(pending.len() as u32 - 1)
}

/// Builds a BVH over `items` (node id, bounds) by median splits on the
/// longest axis of the centroids, without recursion, appending its inner
/// nodes' child pairs (relative to `origin`, see [`BvhPair`]) to `pairs`
/// and its leaves' items to `out`. Returns the root.
fn build_bvh(items: Vec<(u32, Aabb)>, origin: DVec3, pairs: &mut Vec<BvhPair>, out: &mut Vec<u32>) -> BvhRef {
    let mut root = BvhRef { first: 0, count: 0 };
    // Each entry: where a node's reference goes (the lane of a pair, or the
    // root), and its items.
    type Todo = (Option<(u32, usize)>, Vec<(u32, Aabb)>);
    let mut work: Vec<Todo> = vec![(None, items)];
    while let Some((at, mut items)) = work.pop() {
        let node = if items.len() <= BVH_LEAF_SIZE {
            let node = BvhRef { first: out.len() as u32, count: items.len() as u32 };
            out.extend(items.iter().map(|(c, _)| *c));
            node
        } else {
            let cb = items.iter().fold(Aabb::EMPTY, |b, (_, x)| {
                let c = x.center();
                b.union(&Aabb::new(c, c))
            });
            let ext = cb.max - cb.min;
            let axis = if ext.x >= ext.y && ext.x >= ext.z {
                0
            } else if ext.y >= ext.z {
                1
            } else {
                2
            };
            let mid = items.len() / 2;
            items.select_nth_unstable_by(mid, |a, b| a.1.center()[axis].total_cmp(&b.1.center()[axis]));
            let right = items.split_off(mid);
            let [l, r] = [&items, &right].map(|part| part.iter().fold(Aabb::EMPTY, |b, (_, x)| b.union(x)));
            let pair = pairs.len() as u32;
            pairs.push(BvhPair::new(&l, &r, origin, [BvhRef { first: 0, count: 0 }; 2]));
            work.push((Some((pair, 0)), items));
            work.push((Some((pair, 1)), right));
            BvhRef { first: pair, count: 0 }
        };
        match at {
            None => root = node,
            Some((pair, lane)) => pairs[pair as usize].kids[lane] = node,
        }
    }
    root
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_difference_is_exact_past_the_cutter_spans_that_hold_its_reach() {
        let eps = 1e-6;
        let inf = f64::INFINITY;
        let hit = |t| Hit { t, leaf: 0, part: Part::Sphere, flip: false };
        let cutter =
            |v: &[(f64, f64)]| SpanList::from_sorted(v.iter().map(|&(a, b)| Span::new(hit(a), hit(b))), eps);
        // A cutter inside from 1 to 5 holds a reach of 2: exact to 2 eps
        // short of its far face, or of its own reach if that is nearer.
        assert_eq!(cover_past(&cutter(&[(1.0, 5.0)]), 2.0, inf, eps), 5.0 - 2.0 * eps);
        assert_eq!(cover_past(&cutter(&[(1.0, 5.0)]), 2.0, 3.0, eps), 3.0);
        // Cutter after cutter: the second starts before where the first
        // moved the reach to, and moves it on.
        let moved = cover_past(&cutter(&[(1.0, 5.0)]), 2.0, inf, eps);
        assert_eq!(cover_past(&cutter(&[(4.0, 7.0)]), moved, inf, eps), 7.0 - 2.0 * eps);
        // Spans that start less than 2 eps before the reach, or after it,
        // or end less than 2 eps after it, move nothing.
        for (a, b) in [(2.0 - eps, 5.0), (2.5, 5.0), (0.0, 1.0), (0.0, 2.0 + eps)] {
            assert_eq!(cover_past(&cutter(&[(a, b)]), 2.0, inf, eps), 2.0, "span {a}..{b}");
        }
        // A cutter known less far than the reach does not move it back.
        assert_eq!(cover_past(&cutter(&[(1.0, 5.0)]), 2.0, 1.5, eps), 2.0);
    }

    /// A random model: a boolean of one to eight children, leaves on a
    /// quarter grid (so that faces coincide, or nearly: some are nudged by
    /// ulps or by about the tolerance) and booleans in turn, up to one level
    /// higher than is folded.
    fn random_small_tree(rng: &mut crate::rng::Rng) -> Model {
        use crate::error::SourcePos;
        use crate::model::{ModelNode, NodeKind, Primitive};
        fn grid(rng: &mut crate::rng::Rng) -> f64 {
            let v = (rng.unit() * 8.0).floor() / 4.0 - 1.0;
            match (rng.unit() * 4.0) as u32 {
                0 => v + 1e-15 * (rng.unit() - 0.5),
                1 => v + 1e-9 * (rng.unit() - 0.5),
                _ => v,
            }
        }
        fn leaf(m: &mut Model, rng: &mut crate::rng::Rng) -> usize {
            let size = |rng: &mut crate::rng::Rng| 0.25 + (rng.unit() * 6.0).floor() / 4.0;
            let prim = match (rng.unit() * 4.0) as u32 {
                0 => Primitive::sphere(size(rng)),
                1 => Primitive::cuboid(DVec3::new(size(rng), size(rng), size(rng)), false),
                2 => Primitive::cylinder(size(rng), size(rng) / 2.0, false),
                _ => Primitive::cone(size(rng), size(rng) / 2.0, (rng.unit() * 2.0).floor() / 8.0, false),
            };
            let mut node =
                ModelNode::new(NodeKind::Primitive(prim.expect("valid sizes")), SourcePos::default());
            node.parent_from_local = DAffine3::from_translation(DVec3::new(grid(rng), grid(rng), grid(rng)));
            if rng.unit() < 0.3 {
                node.parent_from_local *= DAffine3::from_rotation_z(rng.unit() * 6.0);
            }
            m.push(node)
        }
        fn boolean(m: &mut Model, rng: &mut crate::rng::Rng, depth: u32) -> usize {
            let op = [BoolOp::Union, BoolOp::Intersection, BoolOp::Difference][(rng.unit() * 3.0) as usize];
            let id = m.push(ModelNode::new(NodeKind::Bool(op), SourcePos::default()));
            for _ in 0..1 + (rng.unit() * 8.0) as usize {
                let kid =
                    if depth > 0 && rng.unit() < 0.3 { boolean(m, rng, depth - 1) } else { leaf(m, rng) };
                m.add_child(id, kid);
            }
            id
        }
        let mut m = Model::new("test");
        m.root = Some(boolean(&mut m, rng, MAX_FOLD_HEIGHT));
        m
    }

    #[test]
    fn folding_and_gathering_find_what_frames_do_bit_for_bit() {
        let mut rng = crate::rng::Rng(0x2545_F491_4F6C_DD1D);
        let (mut scratch, mut folded, mut nested, mut gathered, mut framed_bools, mut nonempty) =
            (Scratch::default(), 0, 0, 0, 0, 0);
        for _ in 0..6_000 {
            let model = random_small_tree(&mut rng);
            let Ok(solid) = Solid::build(&model) else { continue };
            let mut framed = solid.clone();
            for (o, n) in framed.opening.iter_mut().zip(&solid.nodes) {
                let kids = &solid.children[n.first as usize..(n.first + n.count) as usize];
                let has_bool = kids.iter().any(|&c| matches!(solid.nodes[c as usize].kind, Kind::Bool(_)));
                match (*o, n.kind) {
                    (Opening::Fold, _) => {
                        *o = Opening::Frame;
                        folded += 1;
                        nested += usize::from(has_bool);
                    }
                    (Opening::Bvh { root, leaves: true }, _) => {
                        *o = Opening::Bvh { root, leaves: false };
                        gathered += 1;
                    }
                    (Opening::Frame, Kind::Bool(_)) => framed_bools += 1,
                    _ => {}
                }
            }
            for k in 0..20 {
                // Rays aimed at where the leaves lie; every other one runs
                // along the grid's axes, along faces and through edges.
                let target = DVec3::new(rng.unit(), rng.unit(), rng.unit()) * 3.0 - 1.0;
                let (origin, dir) = if k % 2 == 0 {
                    let mut d = DVec3::ZERO;
                    d[(rng.unit() * 3.0) as usize] = if rng.unit() < 0.5 { 1.0 } else { -1.0 };
                    ((target * 4.0).round() / 4.0 - d * 4.0, d)
                } else {
                    let origin = DVec3::new(rng.unit(), rng.unit(), rng.unit()) * 8.0 - 4.0;
                    (origin, (target - origin).normalize())
                };
                let ray = Ray::new(origin, dir);
                let (lo, hi) = if k % 3 == 0 {
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    (rng.unit() * 6.0, 6.0 + rng.unit() * 4.0)
                };
                let want = framed.spans_with(&ray, lo, hi, &mut scratch);
                assert_eq!(solid.spans_with(&ray, lo, hi, &mut scratch), want, "{model:?} on {ray:?}");
                assert_eq!(
                    solid.first_crossing(&ray, lo, hi, &mut scratch),
                    framed.first_crossing(&ray, lo, hi, &mut scratch),
                    "{model:?} on {ray:?}"
                );
                assert_eq!(
                    solid.first_crossing_lazily(&ray, lo, hi, &mut scratch),
                    framed.first_crossing_lazily(&ray, lo, hi, &mut scratch),
                    "{model:?} on {ray:?}"
                );
                nonempty += usize::from(!want.is_empty());
            }
        }
        assert!(
            folded > 3_000 && nested > 500 && gathered > 100 && framed_bools > 100 && nonempty > 15_000,
            "{folded} folded nodes ({nested} over booleans), {gathered} unions gathered, {framed_bools} left \
             to frames, {nonempty} rays inside"
        );
    }

    #[test]
    fn bvh_offsets_round_outward_by_at_least_one_ulp() {
        let mut rng = crate::rng::Rng(0x9E37_79B9_7F4A_7C15);
        for k in 0..100_000 {
            // Magnitudes from 1e-300 to 1e300, both signs, and exact f32s.
            let e = (rng.unit() * 600.0 - 300.0).round() as i32;
            let x = (rng.unit() * 2.0 - 1.0) * 10f64.powi(e);
            let x = if k % 7 == 0 && x.abs() <= f64::from(f32::MAX) { f64::from(x as f32) } else { x };
            let (lo, hi) = (offset_below(x), offset_above(x));
            // Below by one or two steps of the f32 grid, except past its end.
            assert!(f64::from(lo) < x, "{x:e}: below {lo:e}");
            assert!(f64::from(hi) > x, "{x:e}: above {hi:e}");
            if x.abs() <= f64::from(f32::MAX) {
                assert!(
                    f64::from(lo.next_up()) <= x && f64::from(lo.next_up().next_up()) > x,
                    "{x:e}: {lo:e}"
                );
                assert!(
                    f64::from(hi.next_down()) >= x && f64::from(hi.next_down().next_down()) < x,
                    "{x:e}: {hi:e}"
                );
            }
        }
        assert_eq!(offset_below(1e300), f32::MAX.next_down());
        assert_eq!(offset_below(-1e300), f32::NEG_INFINITY);
        assert_eq!(offset_above(1e300), f32::INFINITY);
        assert_eq!(offset_above(0.0), f32::from_bits(1));
    }

    #[test]
    fn bvh_pairs_clip_like_the_boxes_they_hold() {
        let mut rng = crate::rng::Rng(0x2545_F491_4F6C_DD1D);
        let mut p = || DVec3::new(rng.unit(), rng.unit(), rng.unit());
        for k in 0..20_000 {
            let far = if k % 2 == 0 { 1.0 } else { 1e6 };
            let origin = p() * far;
            let boxes = [0, 1].map(|_| {
                let (a, b) = (origin + (p() - 0.5) * 4.0, origin + (p() - 0.5) * 4.0);
                Aabb::new(a.min(b), a.max(b))
            });
            let pair = BvhPair::new(&boxes[0], &boxes[1], origin, [BvhRef { first: 0, count: 0 }; 2]);
            let Some(ray) = Ray::try_new(origin + (p() - 0.5) * 12.0, p() - 0.5) else { continue };
            let got = pair.clip(ray.origin - origin, ray.inv_dir, 0.0, f64::INFINITY);
            for (b, g) in boxes.iter().zip(got) {
                // Every ray that meets the exact box meets the stored one, no
                // later than a hair past the exact entry.
                if let Some((t, _)) = b.clip(&ray, 0.0, f64::INFINITY) {
                    let g = g.unwrap_or_else(|| panic!("{ray:?} meets {b:?} at {t} but not its stored box"));
                    assert!(g <= t + 1e-9 * (1.0 + t), "{g} entered after {t}");
                }
            }
        }
    }
}
