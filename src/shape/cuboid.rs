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
    if d.abs().min_element() <= prec.parallel {
        // Along a face plane: slab by slab, as the other primitives' caps.
        let mut s = everywhere(Part::NegX);
        for (i, (lo, hi)) in FACES.into_iter().enumerate() {
            s = clip_slab(s, o[i], d[i], min[i], max[i], lo, hi, prec)?;
        }
        return s.t0.is_finite().then_some(s);
    }
    // No axis parallel: the three slabs at once, with `clip_slab`'s results
    // to the bit (the same quotients, and on a tie the earlier axis names
    // the face, as its strict comparisons do).
    let (ta, tb) = ((min - o) / d, (max - o) / d);
    let pos = d.cmpgt(DVec3::ZERO);
    let (near, far) = (DVec3::select(pos, ta, tb), DVec3::select(pos, tb, ta));
    let (mut s, mut i0, mut i1) = (LocalSpan { t0: near.x, p0: Part::NegX, t1: far.x, p1: Part::NegX }, 0, 0);
    for i in 1..3 {
        if near[i] > s.t0 {
            (s.t0, i0) = (near[i], i);
        }
        if far[i] < s.t1 {
            (s.t1, i1) = (far[i], i);
        }
    }
    let face = |i: usize, low: bool| if low { FACES[i].0 } else { FACES[i].1 };
    (s.p0, s.p1) = (face(i0, pos.test(i0)), face(i1, !pos.test(i1)));
    (s.t0 <= s.t1 && s.t0.is_finite()).then_some(s)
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
