//! Primitives in their own local frames: spans, normals and bounds.
//!
//! Each primitive answers for a local ray `o + t d` (d need not be unit:
//! t is the caller's world parameter, since affine maps preserve it). The
//! sphere, box, cylinder and cone are convex, so a ray is inside each of
//! them along one interval at most; [`LocalSpan`] is that interval with the
//! surface parts crossed at both ends. The torus ([`torus::spans`]) gives
//! two at most, from the quartic solver of [`quartic`]; a mesh
//! ([`crate::mesh::trimesh`]) answers with a list of intervals.

use glam::DVec3;

use crate::aabb::Aabb;
use crate::model::Primitive;
use crate::span::Part;

pub mod cone;
pub mod cuboid;
pub mod cylinder;
pub mod quadratic;
pub mod quartic;
pub mod sphere;
pub mod torus;

/// The interval where a local ray is inside a primitive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalSpan {
    /// Entry parameter.
    pub t0: f64,
    /// Surface part crossed on entry.
    pub p0: Part,
    /// Exit parameter, `>= t0`.
    pub t1: f64,
    /// Surface part crossed on exit.
    pub p1: Part,
}

/// How precisely a local ray is known, for deciding degenerate cases.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Precision {
    /// Rounding noise of the ray's position, a local length
    /// ([`crate::tol::TANGENT_ULPS`] ulps of the magnitudes involved).
    pub noise: f64,
    /// A direction component at most this large counts as zero: over the
    /// distances where the ray meets the primitive it moves less than
    /// `noise` along that axis.
    pub parallel: f64,
}

impl Precision {
    /// Exact arithmetic: nothing is degenerate unless it is exactly so.
    pub const EXACT: Self = Self { noise: 0.0, parallel: 0.0 };
}

/// Intersects a ray-parameter interval with the slab `lo <= o + t d <= hi`
/// of one axis, recording which bound was crossed: `lo_part` at the low
/// bound and `hi_part` at the high one. Returns `None` if it becomes empty.
/// A ray parallel to the slab within `prec` is inside it everywhere when it
/// lies within the noise of the closed slab, so a ray in a face plane keeps
/// its span whatever the rounding.
#[inline]
#[allow(clippy::too_many_arguments)]
pub(crate) fn clip_slab(
    span: LocalSpan,
    o: f64,
    d: f64,
    lo: f64,
    hi: f64,
    lo_part: Part,
    hi_part: Part,
    prec: Precision,
) -> Option<LocalSpan> {
    let mut s = span;
    if d.abs() <= prec.parallel {
        return (lo - prec.noise <= o && o <= hi + prec.noise).then_some(s);
    }
    // By the reciprocal: one division, not two (within an ulp of the
    // quotients, far below `noise`).
    let inv = 1.0 / d;
    let ta = (lo - o) * inv;
    let tb = (hi - o) * inv;
    let (tn, pn, tf, pf) = if d > 0.0 { (ta, lo_part, tb, hi_part) } else { (tb, hi_part, ta, lo_part) };
    if tn > s.t0 {
        s.t0 = tn;
        s.p0 = pn;
    }
    if tf < s.t1 {
        s.t1 = tf;
        s.p1 = pf;
    }
    (s.t0 <= s.t1).then_some(s)
}

/// The local normals of the flat parts, by [`Primitive::flat_part`]: the
/// box faces −x, +x, −y, +y, −z, +z (the caps of cylinders and cones are
/// the last two).
pub const FLAT_NORMALS: [DVec3; 6] = [DVec3::NEG_X, DVec3::X, DVec3::NEG_Y, DVec3::Y, DVec3::NEG_Z, DVec3::Z];

/// The whole line, as a starting interval for clipping.
pub(crate) fn everywhere(part: Part) -> LocalSpan {
    LocalSpan { t0: f64::NEG_INFINITY, p0: part, t1: f64::INFINITY, p1: part }
}

impl Primitive {
    /// The interval where the local ray `o + t d` is inside a convex
    /// primitive, if any; `prec` says how precisely the ray is known (see
    /// [`Precision`]).
    ///
    /// # Panics
    /// For a mesh or a torus, which are not convex: use
    /// [`TriMesh::spans`](crate::mesh::trimesh::TriMesh::spans) or
    /// [`torus::spans`].
    #[must_use]
    #[inline(always)]
    pub fn local_span(&self, o: DVec3, d: DVec3, prec: Precision) -> Option<LocalSpan> {
        match *self {
            Self::Sphere { r } => sphere::span(r, o, d, prec),
            Self::Cuboid { min, max } => cuboid::span(min, max, o, d, prec),
            Self::Cylinder { r, z0, z1 } => cylinder::span(r, z0, z1, o, d, prec),
            Self::Cone { r0, r1, z0, z1 } => cone::span(r0, r1, z0, z1, o, d, prec),
            Self::Mesh(_) => panic!("a mesh has several spans: call TriMesh::spans"),
            Self::Torus { .. } => panic!("a torus has up to two spans: call torus::spans"),
        }
    }

    /// Whether [`Primitive::local_span`] reads [`Precision::parallel`]: the
    /// box's slabs, the caps of the cylinder and the cone, and the
    /// cylinder's side do; the sphere decides tangency from `noise` alone.
    #[must_use]
    #[inline]
    pub fn reads_parallel(&self) -> bool {
        !matches!(self, Self::Sphere { .. })
    }

    /// For a part whose [`Primitive::local_normal`] is the same at every
    /// point (a box face, a cap), its index in [`FLAT_NORMALS`], which holds
    /// that normal.
    #[must_use]
    #[inline]
    pub fn flat_part(&self, part: Part) -> Option<usize> {
        match (self, part) {
            (Self::Cuboid { .. }, Part::NegX) => Some(0),
            (Self::Cuboid { .. }, Part::PosX) => Some(1),
            (Self::Cuboid { .. }, Part::NegY) => Some(2),
            (Self::Cuboid { .. }, Part::PosY) => Some(3),
            (Self::Cuboid { .. }, Part::NegZ) | (Self::Cylinder { .. } | Self::Cone { .. }, Part::Bottom) => {
                Some(4)
            }
            (Self::Cuboid { .. }, Part::PosZ) | (Self::Cylinder { .. } | Self::Cone { .. }, Part::Top) => {
                Some(5)
            }
            _ => None,
        }
    }

    /// The outward normal (not normalized) at local point `p` on `part`.
    #[must_use]
    pub fn local_normal(&self, p: DVec3, part: Part) -> DVec3 {
        match *self {
            Self::Sphere { .. } => sphere::normal(p),
            Self::Cuboid { .. } => cuboid::normal(part),
            Self::Cylinder { .. } => cylinder::normal(p, part),
            Self::Cone { r0, r1, z0, z1 } => cone::normal(r0, r1, z0, z1, p, part),
            Self::Torus { major, .. } => torus::normal(major, p),
            Self::Mesh(ref m) => match part {
                Part::Facet(tri) => m.normal(tri),
                _ => DVec3::ZERO,
            },
        }
    }

    /// A point of the primitive farthest along `v` (a support point). Ties
    /// pick the middle of the extreme face or edge, so that the segment
    /// between the support points for `v` and `−v` runs through the inside.
    #[must_use]
    pub fn support(&self, v: DVec3) -> DVec3 {
        let pick = |x: f64, lo: f64, hi: f64| {
            if x > 0.0 {
                hi
            } else if x < 0.0 {
                lo
            } else {
                0.5 * (lo + hi)
            }
        };
        let rim = |r: f64| glam::DVec2::new(v.x, v.y).normalize_or_zero() * r;
        match *self {
            Self::Mesh(ref m) => m.support(v),
            Self::Torus { major, minor } => torus::support(major, minor, v),
            Self::Sphere { r } => v.normalize_or_zero() * r,
            Self::Cuboid { min, max } => {
                DVec3::new(pick(v.x, min.x, max.x), pick(v.y, min.y, max.y), pick(v.z, min.z, max.z))
            }
            Self::Cylinder { r, z0, z1 } => rim(r).extend(pick(v.z, z0, z1)),
            Self::Cone { r0, r1, z0, z1 } => {
                let (b, t) = (rim(r0).extend(z0), rim(r1).extend(z1));
                let (db, dt) = (b.dot(v), t.dot(v));
                if db > dt {
                    b
                } else if dt > db {
                    t
                } else {
                    0.5 * (b + t)
                }
            }
        }
    }

    /// A lower bound on the distance from local point `p` to the surface,
    /// exact near faces and on the inside: the largest of the signed
    /// distances to the bounding surfaces outside, the smallest inside.
    #[must_use]
    pub fn surface_distance_bound(&self, p: DVec3) -> f64 {
        let rho = glam::DVec2::new(p.x, p.y).length();
        let g = match *self {
            Self::Sphere { r } => p.length() - r,
            Self::Cuboid { min, max } => (min - p).max(p - max).max_element(),
            Self::Cylinder { r, z0, z1 } => (rho - r).max(z0 - p.z).max(p.z - z1),
            Self::Cone { r0, r1, z0, z1 } => {
                let k = (r1 - r0) / (z1 - z0);
                let w = r0 + k * (p.z - z0);
                ((rho - w) / k.hypot(1.0)).max(z0 - p.z).max(p.z - z1)
            }
            Self::Torus { major, minor } => torus::surface_distance(major, minor, p),
            Self::Mesh(ref m) => m.distance(p),
        };
        g.abs()
    }

    /// The local bounding box.
    #[must_use]
    pub fn local_bounds(&self) -> Aabb {
        match *self {
            Self::Sphere { r } => Aabb::new(DVec3::splat(-r), DVec3::splat(r)),
            Self::Cuboid { min, max } => Aabb::new(min, max),
            Self::Cylinder { r, z0, z1 } => Aabb::new(DVec3::new(-r, -r, z0), DVec3::new(r, r, z1)),
            Self::Cone { r0, r1, z0, z1 } => {
                let r = r0.max(r1);
                Aabb::new(DVec3::new(-r, -r, z0), DVec3::new(r, r, z1))
            }
            Self::Torus { major, minor } => {
                let w = major + minor;
                Aabb::new(DVec3::new(-w, -w, -minor), DVec3::new(w, w, minor))
            }
            Self::Mesh(ref m) => m.bounds(),
        }
    }

    /// The exact volume.
    #[must_use]
    pub fn volume(&self) -> f64 {
        use std::f64::consts::PI;
        match *self {
            Self::Sphere { r } => 4.0 / 3.0 * PI * r * r * r,
            Self::Cuboid { min, max } => (max - min).element_product(),
            Self::Cylinder { r, z0, z1 } => PI * r * r * (z1 - z0),
            Self::Cone { r0, r1, z0, z1 } => PI * (z1 - z0) / 3.0 * (r0 * r0 + r0 * r1 + r1 * r1),
            // Pappus: the tube's section π r² swept around 2π R.
            Self::Torus { major, minor } => 2.0 * PI * PI * major * minor * minor,
            Self::Mesh(ref m) => m.volume(),
        }
    }
}
