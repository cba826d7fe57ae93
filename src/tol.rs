//! The tolerance policy: every epsilon of the kernel is named here, once,
//! with its reason and its scale.
//!
//! Geometry is exact in f64 up to rounding. Rounding errors scale with the
//! magnitudes involved, so the tolerances do too:
//!
//! * [`Tolerance::linear`] is the model tolerance, a length. Span ends closer
//!   than it are fused, spans shorter than it are dropped, and a point within
//!   it of the boundary classifies as `on`. It is the larger of
//!   [`REL_MODEL`] times the model's size (the diagonal of the box around all
//!   its primitives)
//!   and [`COORD_ULPS`] units in the last place of the model's largest
//!   coordinate, so that a model far from the origin keeps a tolerance above
//!   the rounding noise of its own coordinates.
//! * [`Tolerance::for_ray`] widens it for a ray whose origin lies far from the
//!   model, whose t values then carry rounding noise proportional to their size.

use glam::DVec3;

use crate::aabb::Aabb;

/// Model tolerance relative to the model's size (its bounding-box diagonal).
///
/// Reason: the quadric and slab solvers lose a few ulps, transforms a few
/// more; 1e-9 of the model size is ~10⁷ ulps, far above that noise and far
/// below any feature a user models (a shell 1e-6 of the size thick survives).
pub const REL_MODEL: f64 = 1e-9;

/// The largest relative model tolerance a solid may be built with
/// (`Solid::build_with_tolerance`). Reason: beyond a percent of the model's
/// size, fusion and dropping swallow ordinary features, and bounding boxes
/// grown by the tolerance stop being tight; the policy studies that use a
/// chosen tolerance need nothing coarser.
pub const MAX_REL_MODEL: f64 = 1e-2;

/// Model tolerance floor in ulps of the largest coordinate.
///
/// Reason: a model translated far from the origin cannot place its surfaces
/// more precisely than its coordinates' ulp; rounding in a transform and a
/// solve costs a few dozen ulps at most, so 64 ulps keeps fused what is
/// coincident.
pub const COORD_ULPS: f64 = 64.0;

/// A matrix is singular when `|det|` is at most this fraction of the product
/// of its column lengths (a 10⁻¹² sliver of the unit cube). Reason: the
/// inverse of such a map amplifies rounding by more than 10¹², which would
/// swamp [`REL_MODEL`].
pub const SINGULAR_REL: f64 = 1e-12;

/// The largest coordinate a model may reach, and the smallest and largest
/// model size. Reason: the solvers square coordinates and volumes cube
/// sizes; within these limits neither overflows nor underflows f64.
pub const MAX_COORD: f64 = 1e100;
/// See [`MAX_COORD`].
pub const MIN_SIZE: f64 = 1e-100;

/// Rounding noise of a local ray, in ulps of the magnitudes that were summed
/// to compute its origin. Reason: mapping a world origin into a leaf's frame
/// and moving it near the primitive costs a few ulps of those magnitudes; a
/// ray that passes a surface within this noise is tangent to it (or lies in
/// a face plane) as far as f64 can tell, and is decided as such instead of by
/// the rounding: no chord for a tangent ray, the whole face for a ray in it.
pub const TANGENT_ULPS: f64 = 8.0;

/// The tolerances of one model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// The model tolerance, a length (see the module docs).
    pub linear: f64,
    /// The largest absolute coordinate of the model's bounds.
    pub max_coord: f64,
}

impl Tolerance {
    /// The tolerance of a model with these bounds. An empty model gets the
    /// tolerance of a unit model.
    #[must_use]
    pub fn for_bounds(bounds: &Aabb) -> Self {
        Self::for_bounds_rel(bounds, REL_MODEL)
    }

    /// As [`Tolerance::for_bounds`], with `rel` in place of [`REL_MODEL`]
    /// (the [`COORD_ULPS`] floor still applies). For studies of the policy
    /// itself; `rel` is assumed checked by the caller (see
    /// [`MAX_REL_MODEL`]).
    #[must_use]
    pub fn for_bounds_rel(bounds: &Aabb, rel: f64) -> Self {
        if bounds.is_empty() {
            return Self { linear: rel, max_coord: 1.0 };
        }
        let size = bounds.diagonal();
        let max_coord = bounds.min.abs().max(bounds.max.abs()).max_element();
        let linear = (rel * size).max(COORD_ULPS * f64::EPSILON * max_coord);
        Self { linear, max_coord }
    }

    /// The fusion tolerance for a ray starting at `origin`: t values of a ray
    /// that starts far away carry rounding noise proportional to the distance.
    #[must_use]
    pub fn for_ray(&self, origin: DVec3) -> f64 {
        let far = origin.abs().max_element();
        self.linear.max(COORD_ULPS * f64::EPSILON * far)
    }
}

/// Boxes of a mesh's bounding-volume hierarchy are grown by this fraction
/// of the mesh's size. Reason: a line lying exactly in a tight box's face
/// plane meets the slab test's 0 · ∞ (NaN) and could skip the box and a
/// crossing in it; grown, every line that can touch a triangle passes
/// strictly inside its boxes, and the slab test's own rounding (a few ulps
/// of the mesh size) is covered a million times over.
pub const MESH_BOX_REL: f64 = 1e-9;

/// Two triangles of a mesh that share an edge lie in one plane when the
/// sine of the angle between their normals is at most this. Reason: the
/// normals of coplanar triangles differ by rounding only (a few ulps); a
/// real fold of 10⁻¹² radians changes a ray's inside length by less than
/// the volume integration resolves, so treating it as flat costs nothing.
pub const COPLANAR_SIN: f64 = 1e-12;

/// Secondary rays (shadow, reflection, refraction) start this many times
/// the larger of two bounds off their hit point, along the normal on the
/// side they leave by: the tolerance of the objects there, and the hit
/// point's rounding error ([`HIT_ULPS`]; see
/// [`spawn_offset`](crate::render::trace::spawn_offset)). Reason: the kernel
/// fuses surfaces within one tolerance, so the ray must start beyond every
/// surface fused with the one it leaves, and beyond the error of the point
/// itself; a factor of 4 covers both with room for the rounding of the
/// secondary ray's own solve, while staying 10⁸ times below the model's
/// size for a camera near the model.
pub const SECONDARY_OFFSET_TOLS: f64 = 4.0;

/// A hit point `o + t d` lies off the true surface by at most this many
/// ulps of `|o| + |p|` per coordinate. Reason: the leaf moves the ray's
/// origin near the primitive (a few roundings of numbers up to `|o|`), the
/// solve adds [`TANGENT_ULPS`] of the local magnitudes, and forming `p`
/// rounds once more; 16 ulps bounds the sum with a factor of 2 to spare.
pub const HIT_ULPS: f64 = 16.0;
