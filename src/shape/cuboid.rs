//! The axis-aligned box `min <= p <= max`.

use glam::DVec3;

use super::{LocalSpan, Precision, clip_slab, everywhere};
use crate::span::Part;

const FACES: [(Part, Part); 3] =
    [(Part::NegX, Part::PosX), (Part::NegY, Part::PosY), (Part::NegZ, Part::PosZ)];

/// The interval where `o + t d` is inside the box (the slab method), with
/// the faces crossed. A ray in the plane of a face counts as inside the
/// closed box along it (within the ray's noise, see [`clip_slab`]).
#[must_use]
#[inline]
pub fn span(min: DVec3, max: DVec3, o: DVec3, d: DVec3, prec: Precision) -> Option<LocalSpan> {
    let mut s = everywhere(Part::NegX);
    for (i, (lo, hi)) in FACES.into_iter().enumerate() {
        s = clip_slab(s, o[i], d[i], min[i], max[i], lo, hi, prec)?;
    }
    s.t0.is_finite().then_some(s)
}

/// The outward normal of a face.
#[must_use]
pub fn normal(part: Part) -> DVec3 {
    match part {
        Part::NegX => DVec3::NEG_X,
        Part::PosX => DVec3::X,
        Part::NegY => DVec3::NEG_Y,
        Part::PosY => DVec3::Y,
        Part::NegZ => DVec3::NEG_Z,
        _ => DVec3::Z,
    }
}
