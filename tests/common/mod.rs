//! Shared helpers for the integration tests: model builders, random CSG
//! trees drawn from a bounded domain, rays aimed at a model, span
//! comparison and a deterministic property runner.
//!
//! Random trees print themselves as RON (their `Debug` form), so a minimal
//! failing case can be pasted into a file and loaded with
//! `raycsg::load::parse_model(.., Format::Ron)`: it rebuilds the same
//! transforms, up to the rounding of the order in which they are composed.

// Each test crate uses a different subset of these helpers.
#![allow(dead_code)]

use std::f64::consts::TAU;
use std::fmt;

use glam::{DAffine3, DVec3};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestCaseResult, TestError, TestRunner};
use raycsg::aabb::Aabb;
use raycsg::error::SourcePos;
use raycsg::model::{BoolOp, Model, ModelNode, NodeKind, Primitive};
use raycsg::ray::Ray;
use raycsg::span::SpanList;
use raycsg::transform;

// ---------------------------------------------------------------------------
// Model builders
// ---------------------------------------------------------------------------

/// A model of one primitive placed by `parent_from_local`.
#[must_use]
pub fn leaf(prim: Primitive, parent_from_local: DAffine3) -> Model {
    let mut m = Model::new("test");
    let mut node = ModelNode::new(NodeKind::Primitive(prim), SourcePos::default());
    node.parent_from_local = parent_from_local;
    m.root = Some(m.push(node));
    m
}

/// The empty model written as a union with no children (the form a file
/// gives), so that it stays an operand when combined.
#[must_use]
pub fn empty() -> Model {
    let mut m = Model::new("test");
    m.root = Some(m.push(ModelNode::new(NodeKind::Bool(BoolOp::Union), SourcePos::default())));
    m
}

/// Copies the nodes of `src` into `dst` and returns the index of the copied
/// root. A model with no root becomes an empty union, so that an empty
/// operand keeps its place (`∅ − A` must not turn into `A`).
fn graft(dst: &mut Model, src: &Model) -> usize {
    let Some(root) = src.root else {
        return dst.push(ModelNode::new(NodeKind::Bool(BoolOp::Union), SourcePos::default()));
    };
    let offset = dst.nodes.len();
    for node in &src.nodes {
        let mut n = node.clone();
        for c in &mut n.children {
            *c += offset;
        }
        dst.nodes.push(n);
    }
    root + offset
}

/// `op` over `operands`, in order, under a new root with no transform. For
/// a difference the first operand is the one subtracted from.
#[must_use]
pub fn combine(op: BoolOp, operands: &[&Model]) -> Model {
    let mut m = Model::new("test");
    let kids: Vec<usize> = operands.iter().map(|o| graft(&mut m, o)).collect();
    let root = m.push(ModelNode::new(NodeKind::Bool(op), SourcePos::default()));
    for k in kids {
        m.add_child(root, k);
    }
    m.root = Some(root);
    m
}

/// `a ∪ b`.
#[must_use]
pub fn union(a: &Model, b: &Model) -> Model {
    combine(BoolOp::Union, &[a, b])
}

/// `a ∩ b`.
#[must_use]
pub fn inter(a: &Model, b: &Model) -> Model {
    combine(BoolOp::Intersection, &[a, b])
}

/// `a − b`.
#[must_use]
pub fn minus(a: &Model, b: &Model) -> Model {
    combine(BoolOp::Difference, &[a, b])
}

/// `model` placed in a new frame: its root is wrapped in a one-child union
/// whose `parent_from_local` is `world_from_model`.
#[must_use]
pub fn placed(model: &Model, world_from_model: DAffine3) -> Model {
    let mut m = combine(BoolOp::Union, &[model]);
    let root = m.root.expect("combine sets a root");
    m.nodes[root].parent_from_local = world_from_model;
    m
}

// ---------------------------------------------------------------------------
// Random trees
// ---------------------------------------------------------------------------

/// A primitive as written in a file (the parameters a user gives).
#[derive(Clone, Copy, PartialEq)]
pub enum Shape {
    /// `Sphere(r)`.
    Sphere {
        /// Radius.
        r: f64,
    },
    /// `Box(size, center)`.
    Box {
        /// Sides.
        size: DVec3,
        /// Centred on the origin, or with a corner there.
        center: bool,
    },
    /// `Cylinder(h, r, center)`.
    Cylinder {
        /// Height.
        h: f64,
        /// Radius.
        r: f64,
        /// Centred on z = 0, or from z = 0 up.
        center: bool,
    },
    /// `Cone(h, r1, r2, center)`: radius `r1` at the bottom, `r2` at the top.
    Cone {
        /// Height.
        h: f64,
        /// Bottom radius.
        r1: f64,
        /// Top radius.
        r2: f64,
        /// Centred on z = 0, or from z = 0 up.
        center: bool,
    },
    /// `Torus(major, minor)`: a tube of radius `minor` about the circle of
    /// radius `major` in the plane z = 0. Not convex.
    Torus {
        /// Radius of the tube's centre circle.
        major: f64,
        /// Radius of the tube.
        minor: f64,
    },
}

impl Shape {
    /// The kernel's primitive.
    ///
    /// # Panics
    /// If the parameters are out of range (the strategies never make such).
    #[must_use]
    pub fn primitive(&self) -> Primitive {
        match *self {
            Self::Sphere { r } => Primitive::sphere(r),
            Self::Box { size, center } => Primitive::cuboid(size, center),
            Self::Cylinder { h, r, center } => Primitive::cylinder(h, r, center),
            Self::Cone { h, r1, r2, center } => Primitive::cone(h, r1, r2, center),
            Self::Torus { major, minor } => Primitive::torus(major, minor),
        }
        .expect("shape parameters are in range")
    }

    /// The exact signed distance from local point `p` to the surface:
    /// negative inside. Written from the closed forms, not from the kernel.
    #[must_use]
    pub fn signed_distance(&self, p: DVec3) -> f64 {
        match *self {
            Self::Sphere { r } => p.length() - r,
            Self::Box { size, center } => {
                let half = size * 0.5;
                let c = if center { DVec3::ZERO } else { half };
                let q = (p - c).abs() - half;
                q.max(DVec3::ZERO).length() + q.max_element().min(0.0)
            }
            Self::Cylinder { h, r, center } => {
                let z0 = if center { -h / 2.0 } else { 0.0 };
                revolved_distance(r, r, z0, z0 + h, p)
            }
            Self::Cone { h, r1, r2, center } => {
                let z0 = if center { -h / 2.0 } else { 0.0 };
                revolved_distance(r1, r2, z0, z0 + h, p)
            }
            Self::Torus { major, minor } => (p.x.hypot(p.y) - major).hypot(p.z) - minor,
        }
    }

    /// How many spans a line may have inside it: 1 for the convex shapes.
    #[must_use]
    pub fn max_spans(&self) -> usize {
        if matches!(self, Self::Torus { .. }) { 2 } else { 1 }
    }

    fn write_ron(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Sphere { r } => write!(f, "Sphere(r: {r:?}"),
            Self::Box { size, center } => write!(f, "Box(size: {}, center: {center}", v3(size)),
            Self::Cylinder { h, r, center } => write!(f, "Cylinder(h: {h:?}, r: {r:?}, center: {center}"),
            Self::Cone { h, r1, r2, center } => {
                write!(f, "Cone(h: {h:?}, r1: {r1:?}, r2: {r2:?}, center: {center}")
            }
            Self::Torus { major, minor } => write!(f, "Torus(major: {major:?}, minor: {minor:?}"),
        }
    }
}

impl fmt::Debug for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.write_ron(f)?;
        f.write_str(")")
    }
}

/// The signed distance to the solid of revolution about +z whose radius runs
/// linearly from `r0` at `z0` to `r1` at `z1`.
///
/// The nearest point of such a solid lies in the meridian half-plane of `p`,
/// so this is the 2-D distance from `(ρ, z)` to the trapezoid
/// `(0, z0), (r0, z0), (r1, z1), (0, z1)`, measured to its bottom, side and
/// top edges only (the axis edge is not a surface).
fn revolved_distance(r0: f64, r1: f64, z0: f64, z1: f64, p: DVec3) -> f64 {
    let q = (p.x.hypot(p.y), p.z);
    let seg = |a: (f64, f64), b: (f64, f64)| {
        let (ax, ay, bx, by) = (q.0 - a.0, q.1 - a.1, b.0 - a.0, b.1 - a.1);
        let s = ((ax * bx + ay * by) / (bx * bx + by * by)).clamp(0.0, 1.0);
        (ax - s * bx).hypot(ay - s * by)
    };
    let d = seg((0.0, z0), (r0, z0)).min(seg((r0, z0), (r1, z1))).min(seg((r1, z1), (0.0, z1)));
    let w = r0 + (r1 - r0) * (q.1 - z0) / (z1 - z0);
    let inside = z0 <= q.1 && q.1 <= z1 && q.0 <= w;
    if inside { -d } else { d }
}

fn v3(v: DVec3) -> String {
    format!("({:?}, {:?}, {:?})", v.x, v.y, v.z)
}

/// A placement as a file writes it: scale, then mirror, then rotate
/// (degrees, about x then y then z), then translate — the order in which
/// the RON reader applies them.
#[derive(Clone, Copy, PartialEq)]
pub struct Placement {
    /// Per-axis scale (a negative component mirrors).
    pub scale: DVec3,
    /// Normal of a mirror plane through the origin, if any.
    pub mirror: Option<DVec3>,
    /// Rotation angles in degrees.
    pub rotate: DVec3,
    /// Translation.
    pub translate: DVec3,
}

impl Placement {
    /// No transform.
    pub const IDENTITY: Self =
        Self { scale: DVec3::ONE, mirror: None, rotate: DVec3::ZERO, translate: DVec3::ZERO };

    /// The map from the node's frame to its parent's: scale first,
    /// translate last, as the RON reader applies the fields.
    ///
    /// # Panics
    /// If a component is out of range (the strategies never make such).
    #[must_use]
    pub fn parent_from_local(&self) -> DAffine3 {
        if *self == Self::IDENTITY {
            return DAffine3::IDENTITY;
        }
        let mut a = DAffine3::IDENTITY;
        a = transform::scale(self.scale).expect("non-zero scale") * a;
        if let Some(n) = self.mirror {
            a = transform::mirror(n).expect("non-zero normal") * a;
        }
        a = transform::rotate_xyz(self.rotate).expect("finite angles") * a;
        transform::translate(self.translate).expect("finite translation") * a
    }

    fn write_ron(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if *self == Self::IDENTITY {
            return Ok(());
        }
        write!(f, ", scale: {}", v3(self.scale))?;
        if let Some(n) = self.mirror {
            write!(f, ", mirror: {}", v3(n))?;
        }
        write!(f, ", rotate: {}, translate: {}", v3(self.rotate), v3(self.translate))
    }
}

impl fmt::Debug for Placement {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut fields = String::new();
        fmt::write(&mut fields, format_args!("{}", Ron(self))).expect("writing to a string");
        write!(f, "({})", fields.trim_start_matches(", "))
    }
}

/// Displays a placement's RON fields.
struct Ron<'a>(&'a Placement);

impl fmt::Display for Ron<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.write_ron(f)
    }
}

/// A random CSG tree.
#[derive(Clone, PartialEq)]
pub enum Tree {
    /// A placed primitive.
    Leaf(Shape, Placement),
    /// A placed boolean of one or more subtrees.
    Bool(BoolOp, Vec<Tree>, Placement),
}

impl Tree {
    /// The model this tree describes.
    #[must_use]
    pub fn model(&self) -> Model {
        match self {
            Self::Leaf(shape, at) => leaf(shape.primitive(), at.parent_from_local()),
            Self::Bool(op, kids, at) => {
                let kids: Vec<Model> = kids.iter().map(Self::model).collect();
                let refs: Vec<&Model> = kids.iter().collect();
                let mut m = combine(*op, &refs);
                let root = m.root.expect("combine sets a root");
                m.nodes[root].parent_from_local = at.parent_from_local();
                m
            }
        }
    }

    /// The tree as RON text, for [`raycsg::load::parse_model`].
    #[must_use]
    pub fn ron(&self) -> String {
        format!("{self:?}")
    }

    fn write_ron(&self, f: &mut fmt::Formatter<'_>, indent: usize) -> fmt::Result {
        let pad = "    ".repeat(indent);
        match self {
            Self::Leaf(shape, at) => {
                f.write_str(&pad)?;
                shape.write_ron(f)?;
                at.write_ron(f)?;
                f.write_str(")")
            }
            Self::Bool(op, kids, at) => {
                let name = match op {
                    BoolOp::Union => "Union",
                    BoolOp::Intersection => "Intersection",
                    BoolOp::Difference => "Difference",
                };
                writeln!(f, "{pad}{name}(children: [")?;
                for k in kids {
                    k.write_ron(f, indent + 1)?;
                    f.write_str(",\n")?;
                }
                write!(f, "{pad}]")?;
                at.write_ron(f)?;
                f.write_str(")")
            }
        }
    }
}

impl fmt::Debug for Tree {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.write_ron(f, 0)
    }
}

/// A vector with each component drawn from `range`.
pub fn vec3(range: std::ops::Range<f64>) -> impl Strategy<Value = DVec3> {
    (range.clone(), range.clone(), range).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

/// A unit vector, uniform on the sphere.
pub fn unit() -> impl Strategy<Value = DVec3> {
    (-1.0..1.0f64, 0.0..TAU).prop_map(|(z, phi): (f64, f64)| {
        let s = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(s * phi.cos(), s * phi.sin(), z)
    })
}

/// A direction: uniform on the sphere, or now and then along an axis (to
/// reach the solvers' parallel branches).
pub fn direction() -> impl Strategy<Value = DVec3> {
    let axes = [DVec3::X, DVec3::NEG_X, DVec3::Y, DVec3::NEG_Y, DVec3::Z, DVec3::NEG_Z];
    prop_oneof![7 => unit(), 1 => proptest::sample::select(axes.to_vec())]
}

/// Sizes are drawn from this range: a bounded domain of good numbers.
pub const SIZE: std::ops::Range<f64> = 0.2..2.0;

/// A primitive of each kind with random dimensions in [`SIZE`]; cones come
/// with the apex at the top, at the bottom, or as frustums.
pub fn shape() -> impl Strategy<Value = Shape> {
    prop_oneof![
        SIZE.prop_map(|r| Shape::Sphere { r: r * 0.5 }),
        (vec3(SIZE), any::<bool>()).prop_map(|(size, center)| Shape::Box { size, center }),
        (SIZE, SIZE, any::<bool>()).prop_map(|(h, r, center)| Shape::Cylinder { h, r: r * 0.5, center }),
        (SIZE, SIZE, any::<bool>()).prop_map(|(h, r, center)| Shape::Cone {
            h,
            r1: r * 0.5,
            r2: 0.0,
            center
        }),
        (SIZE, SIZE, any::<bool>()).prop_map(|(h, r, center)| Shape::Cone {
            h,
            r1: 0.0,
            r2: r * 0.5,
            center
        }),
        (SIZE, SIZE, SIZE, any::<bool>()).prop_map(|(h, a, b, center)| Shape::Cone {
            h,
            r1: a * 0.5,
            r2: b * 0.5,
            center
        }),
    ]
}

/// A placement of a leaf: non-uniform scale (0.5..2 per axis), sometimes a
/// mirror, any rotation, and a translation within ±0.8 so that siblings
/// overlap often.
pub fn leaf_placement() -> impl Strategy<Value = Placement> {
    (vec3(0.5..2.0), proptest::option::weighted(0.25, unit()), vec3(0.0..360.0), vec3(-0.8..0.8))
        .prop_map(|(scale, mirror, rotate, translate)| Placement { scale, mirror, rotate, translate })
}

/// A placement of a boolean node: identity half of the time, else a mild
/// non-uniform scale (so that nested scales stay well conditioned), any
/// rotation and a small translation.
pub fn node_placement() -> impl Strategy<Value = Placement> {
    prop_oneof![
        Just(Placement::IDENTITY),
        (vec3(0.75..1.33), proptest::option::weighted(0.2, unit()), vec3(0.0..360.0), vec3(-0.3..0.3))
            .prop_map(|(scale, mirror, rotate, translate)| Placement { scale, mirror, rotate, translate }),
    ]
}

/// A boolean operator; unions a little more often than the others, since
/// random intersections are often empty.
pub fn op() -> impl Strategy<Value = BoolOp> {
    prop_oneof![3 => Just(BoolOp::Union), 2 => Just(BoolOp::Intersection), 2 => Just(BoolOp::Difference)]
}

/// A random CSG tree: leaves of every primitive kind, booleans of 1 to 4
/// children, at most 4 levels deep (three levels of booleans over leaves).
pub fn tree() -> impl Strategy<Value = Tree> {
    let leaf = (shape(), leaf_placement()).prop_map(|(s, p)| Tree::Leaf(s, p));
    leaf.prop_recursive(3, 24, 3, |inner| {
        (op(), proptest::collection::vec(inner, 1..=4), node_placement())
            .prop_map(|(op, kids, at)| Tree::Bool(op, kids, at))
    })
}

/// A coincidence-rich domain: dimensions, offsets and angles on a coarse
/// grid, so that faces coincide, solids touch and rays run along faces and
/// through edges. Sizes are multiples of 0.25 from 0.5 to 2.
fn snapped_size() -> impl Strategy<Value = f64> {
    (2..=8u32).prop_map(|k| f64::from(k) * 0.25)
}

/// A primitive from the coincidence-rich domain (see [`snapped_tree`]).
pub fn snapped_shape() -> impl Strategy<Value = Shape> {
    let s = snapped_size;
    prop_oneof![
        s().prop_map(|r| Shape::Sphere { r: r * 0.5 }),
        (s(), s(), s(), any::<bool>())
            .prop_map(|(x, y, z, center)| Shape::Box { size: DVec3::new(x, y, z), center }),
        (s(), s(), any::<bool>()).prop_map(|(h, r, center)| Shape::Cylinder { h, r: r * 0.5, center }),
        (s(), s(), any::<bool>()).prop_map(|(h, r, center)| Shape::Cone { h, r1: r * 0.5, r2: 0.0, center }),
        (s(), s(), any::<bool>()).prop_map(|(h, r, center)| Shape::Cone { h, r1: 0.0, r2: r * 0.5, center }),
        (s(), s(), s(), any::<bool>()).prop_map(|(h, a, b, center)| Shape::Cone {
            h,
            r1: a * 0.5,
            r2: b * 0.5,
            center
        }),
    ]
}

/// A placement from the coincidence-rich domain: scales of 1/2, 1 or 2 per
/// axis, sometimes a mirror in an axis plane, rotations by multiples of 90°
/// (exact), translations by multiples of 1/4 within ±1.
pub fn snapped_placement() -> impl Strategy<Value = Placement> {
    let scale = proptest::sample::select(vec![0.5, 1.0, 1.0, 2.0]);
    let angle = (0..4u32).prop_map(|k| f64::from(k) * 90.0);
    let offset = (-4..=4i32).prop_map(|k| f64::from(k) * 0.25);
    let axis = proptest::sample::select(vec![DVec3::X, DVec3::Y, DVec3::Z]);
    (
        (scale.clone(), scale.clone(), scale),
        proptest::option::weighted(0.25, axis),
        (angle.clone(), angle.clone(), angle),
        (offset.clone(), offset.clone(), offset),
    )
        .prop_map(|(s, mirror, r, t)| Placement {
            scale: DVec3::new(s.0, s.1, s.2),
            mirror,
            rotate: DVec3::new(r.0, r.1, r.2),
            translate: DVec3::new(t.0, t.1, t.2),
        })
}

/// A random CSG tree from the coincidence-rich domain, shaped like [`tree`].
pub fn snapped_tree() -> impl Strategy<Value = Tree> {
    let leaf = (snapped_shape(), snapped_placement()).prop_map(|(s, p)| Tree::Leaf(s, p));
    leaf.prop_recursive(3, 24, 3, |inner| {
        let at = prop_oneof![Just(Placement::IDENTITY), snapped_placement()];
        (op(), proptest::collection::vec(inner, 1..=4), at)
            .prop_map(|(op, kids, at)| Tree::Bool(op, kids, at))
    })
}

// ---------------------------------------------------------------------------
// Rays
// ---------------------------------------------------------------------------

/// A ray before it is aimed: a target in the unit cube (mapped into a
/// model's bounds) and a direction.
#[derive(Clone, Copy, PartialEq)]
pub struct RaySeed {
    /// The target, in `[0, 1]³` coordinates of the bounds.
    pub target: DVec3,
    /// The direction, unit length.
    pub dir: DVec3,
}

impl RaySeed {
    /// A ray through the point of `bounds` at `self.target`, starting outside
    /// the bounds (a diagonal and one unit back along the direction). Empty
    /// bounds are replaced by the unit cube.
    #[must_use]
    pub fn aim(&self, bounds: &Aabb) -> Ray {
        let b = if bounds.is_empty() { Aabb::new(DVec3::ZERO, DVec3::ONE) } else { *bounds };
        let target = b.min + (b.max - b.min) * self.target;
        Ray::new(target - self.dir * (b.diagonal() + 1.0), self.dir)
    }
}

impl fmt::Debug for RaySeed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "RaySeed {{ target: {}, dir: {} }}", v3(self.target), v3(self.dir))
    }
}

/// A random [`RaySeed`].
pub fn ray_seed() -> impl Strategy<Value = RaySeed> {
    (vec3(0.0..1.0), direction()).prop_map(|(target, dir)| RaySeed { target, dir })
}

/// Random rays aimed at points of `bounds`, starting outside them.
pub fn rays_toward(bounds: Aabb) -> impl Strategy<Value = Ray> {
    ray_seed().prop_map(move |s| s.aim(&bounds))
}

/// A ray of the coincidence-rich domain before it is aimed: through a
/// point of the 1/8 grid, along an axis or a face or space diagonal.
#[derive(Clone, Copy, PartialEq)]
pub struct GridRaySeed {
    /// The target, in `[0, 1]³` coordinates of the bounds, before snapping.
    pub target: DVec3,
    /// The direction (not normalized: small integers).
    pub dir: DVec3,
}

impl GridRaySeed {
    /// A ray through the grid point nearest to the point of `bounds` at
    /// `self.target`, starting outside the bounds. Axis rays pass through
    /// it exactly, diagonal ones to rounding.
    #[must_use]
    pub fn aim(&self, bounds: &Aabb) -> Ray {
        let b = if bounds.is_empty() { Aabb::new(DVec3::ZERO, DVec3::ONE) } else { *bounds };
        let target = ((b.min + (b.max - b.min) * self.target) * 8.0).round() / 8.0;
        let d = self.dir.normalize();
        Ray::new(target - d * (b.diagonal() + 1.0).ceil(), d)
    }
}

impl fmt::Debug for GridRaySeed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "GridRaySeed {{ target: {}, dir: {} }}", v3(self.target), v3(self.dir))
    }
}

/// A random [`GridRaySeed`].
pub fn grid_ray_seed() -> impl Strategy<Value = GridRaySeed> {
    let dirs = vec![
        DVec3::X,
        DVec3::NEG_Y,
        DVec3::Z,
        DVec3::new(1.0, 1.0, 0.0),
        DVec3::new(0.0, -1.0, 1.0),
        DVec3::new(1.0, 0.0, -1.0),
        DVec3::new(1.0, 1.0, 1.0),
        DVec3::new(-1.0, 1.0, 1.0),
    ];
    (vec3(0.0..1.0), proptest::sample::select(dirs)).prop_map(|(target, dir)| GridRaySeed { target, dir })
}

// ---------------------------------------------------------------------------
// Spans
// ---------------------------------------------------------------------------

/// The `(t_in, t_out)` ends of a span list.
#[must_use]
pub fn ends(spans: &SpanList) -> Vec<(f64, f64)> {
    spans.as_slice().iter().map(|s| (s.enter.t, s.exit.t)).collect()
}

/// Whether two span lists have the same number of spans and ends within
/// `tol` of each other, after mapping `b`'s ends through `map`.
///
/// # Errors
/// A message naming the first difference.
pub fn same_spans(a: &SpanList, b: &SpanList, map: impl Fn(f64) -> f64, tol: f64) -> Result<(), String> {
    let (ea, eb): (Vec<_>, Vec<_>) = (ends(a), ends(b).into_iter().map(|(x, y)| (map(x), map(y))).collect());
    if ea.len() != eb.len() {
        return Err(format!("{} spans against {}:\n  {ea:?}\n  {eb:?}", ea.len(), eb.len()));
    }
    for (i, (x, y)) in ea.iter().zip(&eb).enumerate() {
        let d = (x.0 - y.0).abs().max((x.1 - y.1).abs());
        if d.is_nan() || d > tol {
            return Err(format!("span {i} differs by {d:e} > {tol:e}:\n  {ea:?}\n  {eb:?}"));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Running properties
// ---------------------------------------------------------------------------

/// A seed fixed per property, from its name (FNV-1a), so runs repeat.
fn seed_of(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// Runs `test` on `cases` values of `strategy`, deterministically (the seed
/// comes from `name`) and without writing regression files. On failure it
/// panics with the minimal failing input proptest found.
///
/// # Panics
/// If a case fails, or too many are rejected.
pub fn check<S>(name: &str, cases: u32, strategy: S, test: impl Fn(S::Value) -> TestCaseResult)
where
    S: Strategy,
    S::Value: fmt::Debug,
{
    let config = Config {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(seed_of(name)),
        ..Config::default()
    };
    let mut runner = TestRunner::new(config);
    match runner.run(&strategy, test) {
        Ok(()) => {}
        Err(TestError::Fail(reason, value)) => {
            panic!("{name} failed: {reason}\nminimal failing input:\n{value:#?}")
        }
        Err(TestError::Abort(reason)) => panic!("{name} aborted: {reason}"),
    }
}
