//! f32 against f64 for primary visibility: what the faster type would save,
//! and what it breaks.
//!
//! A small visibility tracer, written once over a float type `T` (f32 or
//! f64) and compiled for both, classifies primary rays against the
//! analytic primitives (sphere, box, cylinder, cone): every leaf solves in
//! `T` with the kernel's own structure (the ray mapped into the leaf's
//! frame by a `T` matrix, moved near the primitive, the sphere and the
//! cylinder side as `(r − d)(r + d)`, the cone by Kahan's discriminant and
//! the `q` root pair, boxes and caps by slabs, the same noise estimate for
//! tangency), and a boolean node combines its children's spans with a
//! simple span algebra in `T` (sorted lists, ends closer than the
//! tolerance fused, spans shorter than it dropped). It is its own algebra,
//! not the kernel's f64 one on f32 values, so that the whole classification
//! runs in the narrow type, as an f32 kernel would; the same code in f64 is
//! the control that tells what differs because of the type and what because
//! of this simpler tree (no BVH over unions, no lower-leaf rule at
//! coincident ends).
//!
//! The tolerance is a choice an f32 kernel would have to make: the kernel's
//! policy with f32's epsilon (64 ulps of f32 of the largest coordinate, so
//! coincident faces fuse but anything thinner than ~8e-6 of the coordinates
//! vanishes), or the f64 kernel's tolerance kept (thin features survive but
//! f32's rounding is far above it, so coincident faces no longer fuse).
//! Both are measured.

use std::fmt::Debug;
use std::hint::black_box;
use std::ops::{Add, Div, Mul, Neg, Sub};
use std::time::Instant;

use glam::{DAffine3, DVec3};
use smallvec::SmallVec;

use super::report::{Plot, Section, Series};
use super::{BenchCamera, CameraFrame};
use crate::aabb::Aabb;
use crate::csg::{Scratch, Solid};
use crate::error::{Error, Result};
use crate::load::{Format, parse_model};
use crate::model::{BoolOp, Model, NodeKind, Primitive};
use crate::ray::Ray;
use crate::tol::{COORD_ULPS, REL_MODEL, TANGENT_ULPS};

/// The float types the tracer is compiled for.
pub trait Real:
    Copy
    + PartialOrd
    + Debug
    + Send
    + Sync
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// Zero.
    const ZERO: Self;
    /// One half.
    const HALF: Self;
    /// Two.
    const TWO: Self;
    /// Positive infinity.
    const INF: Self;
    /// The machine epsilon.
    const EPS: f64;
    /// The name in tables.
    const NAME: &'static str;
    /// Rounds an f64.
    fn of(x: f64) -> Self;
    /// Widens to f64.
    fn wide(self) -> f64;
    /// The square root.
    fn sqrt(self) -> Self;
    /// The absolute value.
    fn abs(self) -> Self;
    /// `self · a + b` with one rounding.
    fn fma(self, a: Self, b: Self) -> Self;
    /// The larger, ignoring NaN.
    fn max(self, o: Self) -> Self;
    /// The smaller, ignoring NaN.
    fn min(self, o: Self) -> Self;
    /// `self` with the sign of `s`.
    fn copysign(self, s: Self) -> Self;
    /// Whether finite.
    fn is_finite(self) -> bool;
}

macro_rules! real {
    ($t:ty, $name:expr) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const HALF: Self = 0.5;
            const TWO: Self = 2.0;
            const INF: Self = <$t>::INFINITY;
            const EPS: f64 = <$t>::EPSILON as f64;
            const NAME: &'static str = $name;
            #[inline]
            fn of(x: f64) -> Self {
                x as $t
            }
            #[inline]
            fn wide(self) -> f64 {
                f64::from(self)
            }
            #[inline]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline]
            fn fma(self, a: Self, b: Self) -> Self {
                <$t>::mul_add(self, a, b)
            }
            #[inline]
            fn max(self, o: Self) -> Self {
                <$t>::max(self, o)
            }
            #[inline]
            fn min(self, o: Self) -> Self {
                <$t>::min(self, o)
            }
            #[inline]
            fn copysign(self, s: Self) -> Self {
                <$t>::copysign(self, s)
            }
            #[inline]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
        }
    };
}
real!(f32, "f32");
real!(f64, "f64");

/// A 3-vector of `T`.
#[derive(Clone, Copy, Debug)]
pub struct V3<T> {
    x: T,
    y: T,
    z: T,
}

impl<T: Real> V3<T> {
    fn of(v: DVec3) -> Self {
        Self { x: T::of(v.x), y: T::of(v.y), z: T::of(v.z) }
    }
    #[inline]
    fn at(self, i: usize) -> T {
        [self.x, self.y, self.z][i]
    }
    #[inline]
    fn add(self, o: Self) -> Self {
        Self { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
    #[inline]
    fn sub(self, o: Self) -> Self {
        Self { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
    #[inline]
    fn scale(self, s: T) -> Self {
        Self { x: self.x * s, y: self.y * s, z: self.z * s }
    }
    #[inline]
    fn dot(self, o: Self) -> T {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline]
    fn abs(self) -> Self {
        Self { x: self.x.abs(), y: self.y.abs(), z: self.z.abs() }
    }
    #[inline]
    fn max_element(self) -> T {
        self.x.max(self.y).max(self.z)
    }
}

/// An affine map stored in `T`: rows of the linear part and a translation.
#[derive(Clone, Copy, Debug)]
struct Frame<T> {
    rows: [V3<T>; 3],
    t: V3<T>,
}

impl<T: Real> Frame<T> {
    fn of(m: &DAffine3) -> Self {
        let c = [m.matrix3.x_axis, m.matrix3.y_axis, m.matrix3.z_axis];
        let row = |i: usize| V3 { x: T::of(c[0][i]), y: T::of(c[1][i]), z: T::of(c[2][i]) };
        Self { rows: [row(0), row(1), row(2)], t: V3::of(m.translation) }
    }
    #[inline]
    fn vector(&self, v: V3<T>) -> V3<T> {
        V3 { x: self.rows[0].dot(v), y: self.rows[1].dot(v), z: self.rows[2].dot(v) }
    }
    #[inline]
    fn point(&self, p: V3<T>) -> V3<T> {
        self.vector(p).add(self.t)
    }
    /// `|M| |p| + |t|`, the largest component: the size of the terms summed.
    #[inline]
    fn magnitude(&self, p: V3<T>) -> T {
        let a = p.abs();
        V3 { x: self.rows[0].abs().dot(a), y: self.rows[1].abs().dot(a), z: self.rows[2].abs().dot(a) }
            .add(self.t.abs())
            .max_element()
    }
}

/// A ray in `T`.
#[derive(Clone, Copy, Debug)]
pub struct Ray3<T> {
    o: V3<T>,
    d: V3<T>,
    inv: V3<T>,
}

impl<T: Real> Ray3<T> {
    /// The kernel's ray, rounded to `T`.
    #[must_use]
    pub fn of(r: &Ray) -> Self {
        let d = V3::of(r.dir);
        Self { o: V3::of(r.origin), d, inv: V3::of(r.inv_dir) }
    }
}

/// A primitive with `T` parameters.
#[derive(Clone, Copy, Debug)]
enum Prim<T> {
    Sphere { r: T },
    Cuboid { min: V3<T>, max: V3<T> },
    Cylinder { r: T, z0: T, z1: T },
    Cone { r0: T, r1: T, z0: T, z1: T },
}

#[derive(Clone, Copy, Debug)]
struct Prec<T> {
    noise: T,
    parallel: T,
}

/// The kernel's `clip_slab` in `T`.
#[inline]
fn clip_slab<T: Real>(s: (T, T), o: T, d: T, lo: T, hi: T, prec: Prec<T>) -> Option<(T, T)> {
    if d.abs() <= prec.parallel {
        return (lo - prec.noise <= o && o <= hi + prec.noise).then_some(s);
    }
    let (ta, tb) = ((lo - o) / d, (hi - o) / d);
    let (tn, tf) = if d > T::ZERO { (ta, tb) } else { (tb, ta) };
    let (t0, t1) = (s.0.max(tn), s.1.min(tf));
    (t0 <= t1).then_some((t0, t1))
}

/// The kernel's stable roots in `T`.
#[inline]
fn roots<T: Real>(a: T, b: T, c: T) -> Option<(T, T)> {
    let w = a * c;
    let e = (-a).fma(c, w);
    let disc = b.fma(b, -w) + e;
    if disc < T::ZERO || a == T::ZERO {
        return None;
    }
    let q = -(b + disc.sqrt().copysign(b));
    if q == T::ZERO {
        return Some((T::ZERO, T::ZERO));
    }
    let (x, y) = (q / a, c / q);
    Some(if x <= y { (x, y) } else { (y, x) })
}

impl<T: Real> Prim<T> {
    fn of(p: &Primitive) -> Option<Self> {
        Some(match *p {
            Primitive::Sphere { r } => Self::Sphere { r: T::of(r) },
            Primitive::Cuboid { min, max } => Self::Cuboid { min: V3::of(min), max: V3::of(max) },
            Primitive::Cylinder { r, z0, z1 } => Self::Cylinder { r: T::of(r), z0: T::of(z0), z1: T::of(z1) },
            Primitive::Cone { r0, r1, z0, z1 } => {
                Self::Cone { r0: T::of(r0), r1: T::of(r1), z0: T::of(z0), z1: T::of(z1) }
            }
            // The f32 tracer covers the quadrics and boxes only.
            Primitive::Mesh(_) | Primitive::Torus { .. } => return None,
        })
    }

    /// The interval of the local ray inside, as `shape/*.rs` computes it.
    #[inline]
    fn span(&self, o: V3<T>, d: V3<T>, prec: Prec<T>) -> Option<(T, T)> {
        let all = (-T::INF, T::INF);
        match *self {
            Self::Sphere { r } => {
                let a = d.dot(d);
                let tc = -o.dot(d) / a;
                let dist = o.add(d.scale(tc)).dot(o.add(d.scale(tc))).sqrt();
                if !(r - dist > prec.noise) {
                    return None;
                }
                let h = ((r - dist) * (r + dist) / a).sqrt();
                Some((tc - h, tc + h))
            }
            Self::Cuboid { min, max } => {
                let mut s = all;
                for i in 0..3 {
                    s = clip_slab(s, o.at(i), d.at(i), min.at(i), max.at(i), prec)?;
                }
                s.0.is_finite().then_some(s)
            }
            Self::Cylinder { r, z0, z1 } => {
                let a = d.x * d.x + d.y * d.y;
                let side = if a.sqrt() <= prec.parallel || a == T::ZERO {
                    if (o.x * o.x + o.y * o.y).sqrt() > r + prec.noise {
                        return None;
                    }
                    all
                } else {
                    let tc = -(o.x * d.x + o.y * d.y) / a;
                    let (px, py) = (o.x + d.x * tc, o.y + d.y * tc);
                    let dist = (px * px + py * py).sqrt();
                    if !(r - dist > prec.noise) {
                        return None;
                    }
                    let h = ((r - dist) * (r + dist) / a).sqrt();
                    (tc - h, tc + h)
                };
                let s = clip_slab(side, o.z, d.z, z0, z1, prec)?;
                s.0.is_finite().then_some(s)
            }
            Self::Cone { r0, r1, z0, z1 } => {
                let k = (r1 - r0) / (z1 - z0);
                let w0 = r0 + k * (o.z - z0);
                let wd = k * d.z;
                let a = d.x.fma(d.x, d.y.fma(d.y, -wd * wd));
                let b = o.x.fma(d.x, o.y.fma(d.y, -w0 * wd));
                let c = o.x.fma(o.x, o.y.fma(o.y, -w0 * w0));
                let clip = |s: (T, T)| clip_slab(s, o.z, d.z, z0, z1, prec);
                let tangent = |ta: T, tb: T| {
                    a > T::ZERO
                        && (tb - ta) * T::HALF * a <= (T::TWO * r0.max(r1) * prec.noise * d.dot(d)).sqrt()
                };
                let pieces: [Option<(T, T)>; 2] = if a == T::ZERO {
                    if b == T::ZERO {
                        [(c <= T::ZERO).then_some(all), None]
                    } else {
                        let t = -c / (T::TWO * b);
                        if b > T::ZERO { [Some((-T::INF, t)), None] } else { [Some((t, T::INF)), None] }
                    }
                } else {
                    match roots(a, b, c) {
                        Some((ta, tb)) if tangent(ta, tb) => [None, None],
                        Some((ta, tb)) if a > T::ZERO => [Some((ta, tb)), None],
                        Some((ta, tb)) => [Some((-T::INF, ta)), Some((tb, T::INF))],
                        None if a > T::ZERO => [None, None],
                        None => [Some(all), None],
                    }
                };
                let mut hull: Option<(T, T)> = None;
                for s in pieces.into_iter().flatten().filter_map(clip) {
                    hull = Some(match hull {
                        None => s,
                        Some(h) => (h.0.min(s.0), h.1.max(s.1)),
                    });
                }
                hull.filter(|s| s.0.is_finite() && s.1.is_finite())
            }
        }
    }
}

/// One span end: t and the leaf whose surface it is.
#[derive(Clone, Copy, Debug)]
struct End<T> {
    t: T,
    leaf: u32,
}

#[derive(Clone, Copy, Debug)]
struct Sp<T> {
    a: End<T>,
    b: End<T>,
}

type List<T> = SmallVec<[Sp<T>; 4]>;

fn union<T: Real>(x: &List<T>, y: &List<T>, eps: T) -> List<T> {
    let (mut i, mut j) = (0, 0);
    let mut out: List<T> = SmallVec::new();
    while i < x.len() || j < y.len() {
        let next = if j >= y.len() || (i < x.len() && x[i].a.t <= y[j].a.t) {
            i += 1;
            x[i - 1]
        } else {
            j += 1;
            y[j - 1]
        };
        match out.last_mut() {
            Some(cur) if next.a.t <= cur.b.t + eps => {
                if next.b.t > cur.b.t {
                    cur.b = next.b;
                }
            }
            _ => out.push(next),
        }
    }
    out
}

fn intersection<T: Real>(x: &List<T>, y: &List<T>, eps: T) -> List<T> {
    let (mut i, mut j) = (0, 0);
    let mut out: List<T> = SmallVec::new();
    while i < x.len() && j < y.len() {
        let a = if x[i].a.t >= y[j].a.t { x[i].a } else { y[j].a };
        let b = if x[i].b.t <= y[j].b.t { x[i].b } else { y[j].b };
        if b.t - a.t > eps {
            out.push(Sp { a, b });
        }
        if x[i].b.t <= y[j].b.t {
            i += 1;
        } else {
            j += 1;
        }
    }
    out
}

fn difference<T: Real>(x: &List<T>, y: &List<T>, eps: T) -> List<T> {
    let mut out: List<T> = SmallVec::new();
    for s in x {
        let mut cur = *s;
        let mut alive = true;
        for c in y {
            if c.b.t <= cur.a.t + eps {
                continue;
            }
            if c.a.t >= cur.b.t - eps {
                break;
            }
            if c.a.t - cur.a.t > eps {
                out.push(Sp { a: cur.a, b: c.a });
            }
            if c.b.t > cur.a.t {
                cur.a = c.b;
            }
            if !(cur.b.t - cur.a.t > eps) {
                alive = false;
                break;
            }
        }
        if alive {
            out.push(cur);
        }
    }
    out
}

#[derive(Clone, Debug)]
struct Leaf<T> {
    prim: Prim<T>,
    local_from_world: Frame<T>,
    center: V3<T>,
    size: T,
}

#[derive(Clone, Debug)]
enum Kind {
    Leaf(u32),
    Bool(BoolOp, Vec<u32>),
}

#[derive(Clone, Debug)]
struct Node<T> {
    kind: Kind,
    min: V3<T>,
    max: V3<T>,
}

/// How the tracer's tolerance is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TolChoice {
    /// The kernel's policy with `T`'s own epsilon.
    Own,
    /// The f64 kernel's tolerance, whatever `T`.
    Kernel,
}

/// A compiled visibility tree in `T`.
#[derive(Clone, Debug)]
pub struct Tree<T> {
    nodes: Vec<Node<T>>,
    leaves: Vec<Leaf<T>>,
    root: u32,
    linear: f64,
    own: bool,
}

impl<T: Real> Tree<T> {
    /// Compiles `model` (analytic primitives only), with leaves numbered in
    /// file order as [`Solid::build`] numbers them.
    ///
    /// # Errors
    /// For an empty model or one with a mesh.
    pub fn build(model: &Model, tol: TolChoice) -> Result<Self> {
        let root = model.root.ok_or_else(|| Error::Usage("an empty model".into()))?;
        let mut t =
            Self { nodes: Vec::new(), leaves: Vec::new(), root: 0, linear: 0.0, own: tol == TolChoice::Own };
        let mut all = Aabb::EMPTY;
        let (r, _) = t.add(model, root, DAffine3::IDENTITY, &mut all)?;
        t.root = r;
        let size = all.diagonal();
        let max_coord = all.min.abs().max(all.max.abs()).max_element();
        let eps = if t.own { T::EPS } else { f64::EPSILON };
        t.linear = (REL_MODEL * size).max(COORD_ULPS * eps * max_coord);
        // Grow every box by the tolerance, as the kernel does.
        let g = T::of(t.linear);
        let grow = V3 { x: g, y: g, z: g };
        for n in &mut t.nodes {
            n.min = n.min.sub(grow);
            n.max = n.max.add(grow);
        }
        Ok(t)
    }

    fn add(&mut self, m: &Model, i: usize, parent: DAffine3, all: &mut Aabb) -> Result<(u32, Aabb)> {
        let node = &m.nodes[i];
        let w = parent * node.parent_from_local;
        let (kind, bounds) = match &node.kind {
            NodeKind::Primitive(p) => {
                let prim = Prim::of(p).ok_or_else(|| Error::Usage("f32 visibility: no meshes".into()))?;
                let local = p.local_bounds();
                let b = local.transformed(&w);
                *all = all.union(&b);
                let id = self.leaves.len() as u32;
                self.leaves.push(Leaf {
                    prim,
                    local_from_world: Frame::of(&w.inverse()),
                    center: V3::of(local.center()),
                    size: T::of(local.diagonal()),
                });
                (Kind::Leaf(id), b)
            }
            NodeKind::Bool(op) => {
                let mut kids = Vec::new();
                let mut b = match op {
                    BoolOp::Intersection => Aabb::new(DVec3::splat(-f64::MAX), DVec3::splat(f64::MAX)),
                    _ => Aabb::EMPTY,
                };
                for (k, &c) in node.children.iter().enumerate() {
                    let (id, cb) = self.add(m, c, w, all)?;
                    // Nested unions are flattened, as the kernel does.
                    match (&self.nodes[id as usize].kind, op) {
                        (Kind::Bool(BoolOp::Union, inner), BoolOp::Union) => kids.extend(inner.clone()),
                        _ => kids.push(id),
                    }
                    b = match op {
                        BoolOp::Union => b.union(&cb),
                        BoolOp::Intersection => b.intersection(&cb),
                        BoolOp::Difference if k == 0 => cb,
                        BoolOp::Difference => b,
                    };
                }
                (Kind::Bool(*op, kids), b)
            }
        };
        let (min, max) = if bounds.is_empty() { (DVec3::ONE, DVec3::ZERO) } else { (bounds.min, bounds.max) };
        self.nodes.push(Node { kind, min: V3::of(min), max: V3::of(max) });
        Ok((self.nodes.len() as u32 - 1, bounds))
    }

    /// The fusion tolerance for a ray from `o` (the kernel's `for_ray`).
    #[inline]
    fn eps(&self, o: V3<T>) -> T {
        let e = if self.own { T::EPS } else { f64::EPSILON };
        T::of(self.linear.max(COORD_ULPS * e * o.abs().max_element().wide()))
    }

    /// The first surface the ray meets at `t >= 0`: its t and leaf.
    #[must_use]
    #[inline]
    pub fn first_hit(&self, ray: &Ray3<T>) -> Option<(f64, u32)> {
        let eps = self.eps(ray.o);
        let spans = self.eval(self.root, ray, T::ZERO, T::INF, eps);
        first_end(spans.iter().map(|s| ((s.a.t.wide(), s.a.leaf), (s.b.t.wide(), s.b.leaf))))
    }

    fn eval(&self, id: u32, ray: &Ray3<T>, lo: T, hi: T, eps: T) -> List<T> {
        let n = &self.nodes[id as usize];
        let Some((lo, hi)) = clip_box(n.min, n.max, ray, lo, hi) else { return SmallVec::new() };
        match &n.kind {
            Kind::Leaf(l) => self.leaf_span(*l, ray, lo, hi, eps).into_iter().collect(),
            Kind::Bool(op, kids) => {
                let mut acc: List<T> = SmallVec::new();
                let (mut lo, mut hi) = (lo, hi);
                for (k, &c) in kids.iter().enumerate() {
                    if k > 0 && *op != BoolOp::Union {
                        if acc.is_empty() {
                            break;
                        }
                        lo = lo.max(acc[0].a.t - eps);
                        hi = hi.min(acc[acc.len() - 1].b.t + eps);
                    }
                    let v = self.eval(c, ray, lo, hi, eps);
                    if *op == BoolOp::Union && (v.is_empty() || acc.is_empty()) {
                        if acc.is_empty() {
                            acc = v;
                        }
                        continue;
                    }
                    acc = if k == 0 {
                        v
                    } else {
                        match op {
                            BoolOp::Union => union(&acc, &v, eps),
                            BoolOp::Intersection => intersection(&acc, &v, eps),
                            BoolOp::Difference if v.is_empty() => acc,
                            BoolOp::Difference => difference(&acc, &v, eps),
                        }
                    };
                }
                acc
            }
        }
    }

    #[inline]
    fn leaf_span(&self, l: u32, ray: &Ray3<T>, lo: T, hi: T, eps: T) -> Option<Sp<T>> {
        let leaf = &self.leaves[l as usize];
        let m = &leaf.local_from_world;
        let o = m.point(ray.o);
        let d = m.vector(ray.d);
        let mag = m.magnitude(ray.o) + leaf.size;
        let noise = T::of(TANGENT_ULPS * T::EPS) * mag;
        let olen = o.dot(o).sqrt();
        let prec = Prec { noise, parallel: noise * d.dot(d).sqrt() / (olen + leaf.size) };
        let tc = leaf.center.sub(o).dot(d) / d.dot(d);
        let (t0, t1) = leaf.prim.span(o.add(d.scale(tc)), d, prec)?;
        let (t0, t1) = (t0 + tc, t1 + tc);
        if !(t1 - t0 > eps) || t1 < lo - eps || t0 > hi + eps {
            return None;
        }
        Some(Sp { a: End { t: t0, leaf: l }, b: End { t: t1, leaf: l } })
    }
}

/// The slab test in `T` (as `Aabb::clip`).
#[inline]
fn clip_box<T: Real>(min: V3<T>, max: V3<T>, ray: &Ray3<T>, lo: T, hi: T) -> Option<(T, T)> {
    let mut t0 = lo;
    let mut t1 = hi;
    for i in 0..3 {
        let a = (min.at(i) - ray.o.at(i)) * ray.inv.at(i);
        let b = (max.at(i) - ray.o.at(i)) * ray.inv.at(i);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0 <= t1).then_some((t0, t1))
}

/// The first span end at `t >= 0` of a sorted list of spans: the entry if
/// it is ahead, else the exit (the ray starts inside).
fn first_end(spans: impl Iterator<Item = ((f64, u32), (f64, u32))>) -> Option<(f64, u32)> {
    for (a, b) in spans {
        if a.0 >= 0.0 {
            return Some(a);
        }
        if b.0 >= 0.0 {
            return Some(b);
        }
    }
    None
}

/// The kernel's first hit: t and leaf.
#[must_use]
pub fn kernel_first_hit(solid: &Solid, ray: &Ray, scratch: &mut Scratch) -> Option<(f64, u32)> {
    let spans = solid.spans_with(ray, 0.0, f64::INFINITY, scratch);
    first_end(spans.as_slice().iter().map(|s| ((s.enter.t, s.enter.leaf), (s.exit.t, s.exit.leaf))))
}

/// A scene for the comparison: the kernel's solid and the three trees.
pub struct Variants {
    /// The f64 kernel.
    pub solid: Solid,
    /// This tracer in f64 with the kernel's tolerance: the control.
    pub f64_tree: Tree<f64>,
    /// This tracer in f32 with the policy's f32 tolerance.
    pub f32_own: Tree<f32>,
    /// This tracer in f32 with the f64 kernel's tolerance.
    pub f32_kernel_tol: Tree<f32>,
}

impl Variants {
    /// Compiles `model` every way.
    ///
    /// # Errors
    /// If the kernel refuses the model, or it has a mesh.
    pub fn new(model: &Model) -> Result<Self> {
        Ok(Self {
            solid: Solid::build(model)?,
            f64_tree: Tree::build(model, TolChoice::Kernel)?,
            f32_own: Tree::build(model, TolChoice::Own)?,
            f32_kernel_tol: Tree::build(model, TolChoice::Kernel)?,
        })
    }

    /// The names of the compared variants, in the order of [`Variants::hit`].
    pub const NAMES: [&'static str; 3] =
        ["f64 (this tracer, control)", "f32, f32 tolerance", "f32, f64 tolerance"];

    /// The first hit of variant `k` (see [`Variants::NAMES`]).
    #[must_use]
    pub fn hit(&self, k: usize, ray: &Ray) -> Option<(f64, u32)> {
        match k {
            0 => self.f64_tree.first_hit(&Ray3::of(ray)),
            1 => self.f32_own.first_hit(&Ray3::of(ray)),
            _ => self.f32_kernel_tol.first_hit(&Ray3::of(ray)),
        }
    }
}

/// How a variant's visibility compares with the kernel's over some rays.
#[derive(Clone, Copy, Debug, Default)]
pub struct Agreement {
    /// Rays compared.
    pub rays: usize,
    /// Rays whose hit or miss, or hit leaf, differs from the kernel's.
    pub differ: usize,
    /// Rays the kernel sees a surface on.
    pub kernel_hits: usize,
    /// Rays the variant sees a surface on.
    pub hits: usize,
    /// Median and largest `|t − t_kernel| / t_kernel` where both hit the same leaf.
    pub depth_median: f64,
    /// See [`Agreement::depth_median`].
    pub depth_max: f64,
}

impl Agreement {
    /// The fraction of rays that differ.
    #[must_use]
    pub fn fraction(&self) -> f64 {
        self.differ as f64 / self.rays.max(1) as f64
    }
}

/// Compares variant `k` with the kernel over `rays`.
#[must_use]
pub fn agreement(v: &Variants, k: usize, rays: &[Ray]) -> Agreement {
    let mut scratch = Scratch::default();
    let mut depth = Vec::new();
    let mut out = Agreement { rays: rays.len(), ..Agreement::default() };
    for ray in rays {
        let want = kernel_first_hit(&v.solid, ray, &mut scratch);
        let got = v.hit(k, ray);
        out.kernel_hits += usize::from(want.is_some());
        out.hits += usize::from(got.is_some());
        match (want, got) {
            (None, None) => {}
            (Some((tw, lw)), Some((tg, lg))) if lw == lg => {
                depth.push((tg - tw).abs() / tw.abs().max(f64::MIN_POSITIVE))
            }
            _ => out.differ += 1,
        }
    }
    depth.sort_by(f64::total_cmp);
    out.depth_median = depth.get(depth.len() / 2).copied().unwrap_or(0.0);
    out.depth_max = depth.last().copied().unwrap_or(0.0);
    out
}

/// The primary rays of a `w × h` image.
#[must_use]
pub fn camera_rays(cam: &BenchCamera, w: u32, h: u32) -> Vec<Ray> {
    let f: CameraFrame = cam.frame(w, h);
    (0..h).flat_map(|j| (0..w).map(move |i| f.ray(i, j))).collect()
}

/// Primary rays per second, one thread, best of `runs`, for the kernel and
/// the three variants timed in turn within each run; and the hit counts.
#[must_use]
pub fn speeds(v: &Variants, rays: &[Ray], runs: usize) -> ([f64; 4], [u64; 4]) {
    let mut best = [f64::INFINITY; 4];
    let mut hits = [0u64; 4];
    let mut scratch = Scratch::default();
    for _ in 0..runs.max(1) {
        for k in 0..4 {
            let start = Instant::now();
            let mut n = 0u64;
            for ray in rays {
                let r = black_box(ray);
                let hit = match k {
                    0 => kernel_first_hit(&v.solid, r, &mut scratch),
                    _ => v.hit(k - 1, r),
                };
                n += u64::from(black_box(hit).is_some());
            }
            best[k] = best[k].min(start.elapsed().as_secs_f64());
            hits[k] = n;
        }
    }
    (best.map(|s| rays.len() as f64 / s), hits)
}

/// `model` with its root moved by `offset`.
#[must_use]
pub fn translated(model: &Model, offset: DVec3) -> Model {
    let mut m = model.clone();
    if let Some(r) = m.root {
        m.nodes[r].parent_from_local = DAffine3::from_translation(offset) * m.nodes[r].parent_from_local;
    }
    m
}

/// The reference model bench1, as `raycsg bench` loads it.
///
/// # Errors
/// If it does not parse (it is built in).
pub fn bench1() -> Result<Model> {
    parse_model(crate::cli::EXAMPLE_NAME, crate::cli::EXAMPLE, Format::Scad)
}

fn ron(text: &str) -> Result<Model> {
    parse_model("precision.ron", text, Format::Ron)
}

/// The thin shell: a unit sphere minus one 1e-6 smaller.
///
/// # Errors
/// Never (a fixed text).
pub fn shell() -> Result<Model> {
    ron("Difference(children: [Sphere(r: 1), Sphere(r: 0.999999)])")
}

/// Rays from outside through the middle of the unit sphere (within half its
/// radius of the centre), which cross the shell twice, 1e-6 thick each time.
#[must_use]
pub fn shell_rays(n: usize) -> Vec<Ray> {
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let mut unit = || {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            let d = DVec3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5).normalize();
            let off = DVec3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5) * 0.5;
            Ray::new(off - d * 5.0, d)
        })
        .collect()
}

/// A fan of rays at distance `r (1 + s·10^-k)` from the centre of a unit
/// sphere, from random directions, `s = ±1`.
#[must_use]
pub fn tangent_rays(k: i32, sign: f64, n: usize) -> Vec<Ray> {
    let mut state = 0x9E37_79B9_7F4A_7C15u64 ^ (k as u64);
    let mut unit = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            let z = 2.0 * unit() - 1.0;
            let phi = std::f64::consts::TAU * unit();
            let s = (1.0 - z * z).sqrt();
            let d = DVec3::new(s * phi.cos(), s * phi.sin(), z);
            let u = d.any_orthonormal_vector();
            let p = u * (1.0 + sign * 10f64.powi(-k));
            Ray::new(p - d * 5.0, d)
        })
        .collect()
}

/// What the measured speed ratios (f32 over f64, same tracer; the last
/// scene is a lone sphere, where the work is the leaf's arithmetic) say.
fn speed_verdict(ratios: &[(&str, f64)], spread: f64) -> String {
    let lone = ratios.last().map_or(1.0, |r| r.1);
    let best = ratios.iter().map(|r| r.1).fold(0.0, f64::max);
    let mut out = String::new();
    if (lone - 1.0).abs() <= spread.max(0.1) {
        out.push_str(
            "On a lone sphere, where a ray costs its leaf's arithmetic, the two types run at the same \
             speed within that noise: scalar f32 operations cost what f64 ones do on a 64-bit core. ",
        );
    } else {
        out.push_str(&format!("On a lone sphere f32 runs at {lone:.2}× f64. "));
    }
    if best - 1.0 > spread.max(0.1) {
        out.push_str(
            "Where f32 is faster beyond that noise, on the trees, the likely source is data size \
             rather than arithmetic (not profiled): this tracer copies span lists at every boolean \
             node, and an f32 span is 16 bytes against 24; a kernel that copies less (the f64 kernel \
             gathers a union's spans once, and visits only the children its BVH says a ray meets) \
             would keep less of it. ",
        );
    } else {
        out.push_str("Scalar f32 is not measurably faster here, on any scene. ");
    }
    out.push_str(
        "The larger gain f32 could bring, twice the SIMD width (8 lanes per AVX register instead of 4, \
         for packets of rays), is not measured here. The gap between the kernel and this tracer's f64 \
         build is the tracer (the kernel's union BVH, its frames and scratch buffers), not the type.",
    );
    out
}

fn pct(x: f64) -> String {
    if x == 0.0 { "0".into() } else { format!("{:.3} %", 100.0 * x) }
}

/// The report section.
///
/// # Errors
/// If a built-in model fails to build.
pub fn section(quick: bool) -> Result<Section> {
    let (w, h, runs) = if quick { (160, 120, 7) } else { (640, 480, 11) };
    let b1 = bench1()?;
    let mut text = String::new();

    // Speed.
    let logo = ron("Difference(children: [Intersection(children: [Box(size: 2, center: true), Sphere(r: 1.3)]),
        Cylinder(h: 3, r: 0.5, center: true, rotate: (0, 90, 0)), Cylinder(h: 3, r: 0.5, center: true, rotate: (90, 0, 0)),
        Cylinder(h: 3, r: 0.5, center: true)])")?;
    let ball = ron("Sphere(r: 1)")?;
    let mut speed = String::from(
        "| scene | kernel f64 | this tracer f64 | f32, f32 tol. | f32, f64 tol. | f32 / f64 (same tracer) |\n\
         |---|---|---|---|---|---|\n",
    );
    let mut ratios: Vec<(&str, f64)> = Vec::new();
    let mut spread: f64 = 0.0;
    for (name, model, cam) in [
        ("bench1 (CAD scene)", &b1, BenchCamera::BENCH1),
        ("logo (5 primitives)", &logo, super::SPHERES_CAMERA),
        ("one sphere", &ball, super::SPHERES_CAMERA),
    ] {
        let v = Variants::new(model)?;
        let rays = camera_rays(&cam, w, h);
        let (rps, _) = speeds(&v, &rays, runs);
        let ratio = rps[2] / rps[1];
        ratios.push((name, ratio));
        // The two f32 builds run the same code: their gap is timing noise.
        spread = spread.max((rps[2] - rps[3]).abs() / rps[2].min(rps[3]));
        speed.push_str(&format!(
            "| {name} | {:.2} | {:.2} | {:.2} | {:.2} | {ratio:.2} |\n",
            rps[0] / 1e6,
            rps[1] / 1e6,
            rps[2] / 1e6,
            rps[3] / 1e6
        ));
    }

    // What breaks: bench1 translated.
    let mut moved = String::from(
        "| bench1 translated by | variant | pixels differing | pixels hit (kernel: variant) | depth error, median | depth error, max |\n\
         |---|---|---|---|---|---|\n",
    );
    let mut series: Vec<Series> =
        Variants::NAMES.iter().map(|n| Series { name: (*n).into(), points: Vec::new() }).collect();
    for shift in [0.0, 1e2, 1e4, 1e6] {
        let offset = DVec3::new(1.0, 0.5, 0.25) * shift;
        let v = Variants::new(&translated(&b1, offset))?;
        let mut cam = BenchCamera::BENCH1;
        cam.eye += offset;
        cam.look_at += offset;
        let rays = camera_rays(&cam, w, h);
        for (k, s) in series.iter_mut().enumerate() {
            let a = agreement(&v, k, &rays);
            moved.push_str(&format!(
                "| {shift:e} | {} | {} | {}: {} | {:.1e} | {:.1e} |\n",
                Variants::NAMES[k],
                pct(a.fraction()),
                a.kernel_hits,
                a.hits,
                a.depth_median,
                a.depth_max
            ));
            s.points.push((shift.max(1.0), (100.0 * a.fraction()).max(1e-3)));
        }
    }

    // Coincident faces and the shell.
    let views = BenchCamera {
        eye: DVec3::new(2.5, -3.0, 2.2),
        look_at: DVec3::new(0.5, 0.0, 0.0),
        up: DVec3::Z,
        hfov_deg: 45.0,
    };
    let mut special =
        String::from("| case | variant | rays differing | depth error, max |\n|---|---|---|---|\n");
    let cases: [(&str, Model, Vec<Ray>); 5] = [
        (
            "two boxes sharing a face, union",
            ron(
                "Union(children: [Box(size: 1, center: true), Box(size: 1, center: true, translate: (1, 0, 0))])",
            )?,
            camera_rays(&views, w / 2, h / 2),
        ),
        (
            "box cut flush by a notch (shared faces)",
            ron(
                "Difference(children: [Box(size: 1, center: true), Box(size: (0.5, 1, 0.5), center: true, translate: (0.25, 0, 0.25))])",
            )?,
            camera_rays(&views, w / 2, h / 2),
        ),
        (
            "the same, 1e4 away",
            translated(
                &ron(
                    "Difference(children: [Box(size: 1, center: true), Box(size: (0.5, 1, 0.5), center: true, translate: (0.25, 0, 0.25))])",
                )?,
                DVec3::splat(1e4),
            ),
            camera_rays(
                &BenchCamera { eye: views.eye + 1e4, look_at: views.look_at + 1e4, ..views },
                w / 2,
                h / 2,
            ),
        ),
        ("sphere minus a sphere 1e-6 smaller", shell()?, shell_rays(w as usize * 4)),
        ("one sphere, silhouette (image)", ball.clone(), camera_rays(&super::SPHERES_CAMERA, w, h)),
    ];
    for (name, model, rays) in &cases {
        let v = Variants::new(model)?;
        for k in 0..3 {
            let a = agreement(&v, k, rays);
            special.push_str(&format!(
                "| {name} | {} | {} of {} | {:.1e} |\n",
                Variants::NAMES[k],
                a.differ,
                a.rays,
                a.depth_max
            ));
        }
    }

    // Near-tangent rays against the unit sphere, against the exact answer.
    let mut tangent = String::from(
        "| gap 10^-k | variant | wrong inside (of 200) | wrong outside (of 200) |\n|---|---|---|---|\n",
    );
    let mut tseries: Vec<Series> = ["kernel f64"]
        .iter()
        .chain(Variants::NAMES.iter())
        .map(|n| Series { name: (*n).into(), points: Vec::new() })
        .collect();
    let v = Variants::new(&ball)?;
    let mut scratch = Scratch::default();
    for k in 1..=10 {
        let (inside, outside) = (tangent_rays(k, -1.0, 200), tangent_rays(k, 1.0, 200));
        for (j, s) in tseries.iter_mut().enumerate() {
            let hit = |r: &Ray, scratch: &mut Scratch| {
                if j == 0 {
                    kernel_first_hit(&v.solid, r, scratch).is_some()
                } else {
                    v.hit(j - 1, r).is_some()
                }
            };
            let wi = inside.iter().filter(|r| !hit(r, &mut scratch)).count();
            let wo = outside.iter().filter(|r| hit(r, &mut scratch)).count();
            tangent.push_str(&format!("| 1e-{k} | {} | {wi} | {wo} |\n", s.name));
            s.points.push((f64::from(k), 100.0 * (wi + wo) as f64 / 400.0));
        }
    }

    text.push_str(&format!(
        "A visibility tracer written once over the float type (`bench::precision`), compiled for f32 \
         and f64, against the kernel (f64). Leaves solve with the kernel's structure in the tracer's \
         type (frame map, move near the primitive, `(r − d)(r + d)` sphere and cylinder sides, Kahan's \
         discriminant for the cone, slabs, the same tangency noise); booleans use a simple span algebra \
         in the same type (not the kernel's f64 algebra on f32 values, so that the whole \
         classification is f32, as an f32 kernel would be). Its f64 build is the control: what it \
         does differently from the kernel is the tracer, not the type. An f32 kernel must also choose \
         its tolerance: the policy with f32's epsilon (\"f32 tol.\": 64 f32 ulps of the largest \
         coordinate, 7.6e-6 at 1) or the f64 kernel's (\"f64 tol.\").\n\n\
         **Speed** (million primary rays per second, first hit, one thread, {w}×{h}, best of {runs}, \
         all four timed in turn in each run on the same rays):\n\n{speed}\n\
         f32 against f64 in the same tracer: {}. The two f32 columns run the same code (only the \
         tolerance differs), so their spread, up to {:.0} % here, is the timing noise of this machine: \
         ratios within it mean nothing. {}\n\n\
         **What breaks**: pixels whose visible surface (the leaf hit, or hit against miss) differs \
         from the kernel's, and the relative depth error `|t − t_kernel| / t_kernel` where both see \
         the same leaf, on bench1 at {w}×{h}, at the origin and translated (model and camera) by \
         `(1, 0.5, 0.25) ×` the distance:\n\n{moved}\n\
         Coincident faces, the 1e-6 shell ({} rays through its middle, each crossing it twice) and a \
         silhouette:\n\n{special}\n\
         Near-tangent rays: 200 rays at `r (1 − 10^-k)` (must hit) and 200 at `r (1 + 10^-k)` (must \
         miss) from random directions, against a unit sphere 5 away:\n\n{tangent}\n\
         So: at the origin f32 changes no visible surface of bench1 and its depth errors are about \
         1e-7 relative, f32's rounding; they grow with the distance from the origin, from 1e4 on the \
         visible surfaces change, and at 1e6 the f32 tolerance (64 f32 ulps of the coordinates) is \
         as large as the model, which vanishes. On thin and coincident features the tolerance is a \
         dilemma: with f32's own, the 1e-6 shell vanishes; with the f64 kernel's, the shell stays \
         but a flush cut leaves speckles of film, since f32's rounding is far above that tolerance. \
         (A union's shared face lies inside the solid: primary rays do not see it either way.) \
         Tangency is decided from f32's noise estimate (8 f32 ulps of the magnitudes, about 8e-6 \
         here): chords that close to tangency are dropped, where the f64 kernel keeps them down to \
         gaps of about 1e-14.\n",
        ratios.iter().map(|(n, r)| format!("{r:.2}× on {n}")).collect::<Vec<_>>().join(", "),
        100.0 * spread,
        speed_verdict(&ratios, spread),
        w as usize * 4
    ));
    Ok(Section {
        title: "f32 against f64, for primary visibility only".into(),
        text,
        plots: vec![
            Plot {
                file: "precision-disagreement-vs-translation".into(),
                title: "bench1: pixels whose visible surface differs from the f64 kernel, against the \
                        model's distance from the origin (0 drawn at 1, no difference at 1e-3 %)"
                    .into(),
                x_label: "translation".into(),
                y_label: "pixels differing (%)".into(),
                log_x: true,
                log_y: true,
                series,
            },
            Plot {
                file: "precision-tangent".into(),
                title: "Near-tangent rays decided wrongly (hit against miss) against the gap 10^-k".into(),
                x_label: "k (gap r·10^-k)".into(),
                y_label: "rays wrong (%)".into(),
                log_x: false,
                log_y: false,
                series: tseries,
            },
        ],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_loses_the_thin_shell_which_f64_keeps() {
        let v = Variants::new(&shell().unwrap()).unwrap();
        let rays = shell_rays(100);
        let mut scratch = Scratch::default();
        // The kernel and this tracer's f64 build see the shell on every ray.
        assert!(rays.iter().all(|r| kernel_first_hit(&v.solid, r, &mut scratch).is_some()));
        assert_eq!(agreement(&v, 0, &rays).differ, 0);
        // f32 with its own tolerance drops the 1e-6 spans: the shell is gone.
        let lost = rays.iter().filter(|r| v.hit(1, r).is_none()).count();
        assert!(lost >= 90, "f32 saw the shell on {} of 100 rays", 100 - lost);
    }

    #[test]
    fn f32_disagrees_far_from_the_origin_where_f64_does_not() {
        let b1 = bench1().unwrap();
        let offset = DVec3::new(1.0, 0.5, 0.25) * 1e6;
        let v = Variants::new(&translated(&b1, offset)).unwrap();
        let mut cam = BenchCamera::BENCH1;
        cam.eye += offset;
        cam.look_at += offset;
        let rays = camera_rays(&cam, 64, 48);
        let control = agreement(&v, 0, &rays);
        let f32s = agreement(&v, 1, &rays);
        // The f64 control sees what the kernel sees; f32 differs on many
        // pixels (with its own tolerance, 64 f32 ulps of 1e6 is 7.6, as
        // large as the model, so whole parts vanish).
        assert!(control.fraction() < 0.001, "{control:?}");
        assert!(f32s.fraction() > 0.05, "{f32s:?} vs {control:?}");
        let with_kernel_tol = agreement(&v, 2, &rays);
        assert!(with_kernel_tol.fraction() > 0.01, "{with_kernel_tol:?}");
    }
}
