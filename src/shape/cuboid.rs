//! The axis-aligned box `min <= p <= max`.

use glam::DVec3;

use super::{LocalSpan, Precision, clip_slab, everywhere};
use crate::span::Part;

const FACES: [(Part, Part); 3] =
    [(Part::NegX, Part::PosX), (Part::NegY, Part::PosY), (Part::NegZ, Part::PosZ)];

/// The interval where `o + t d` is inside the box (the slab method), with
/// the faces crossed. A ray in the plane of a face counts as inside the
/// closed box along it (within the ray's noise, see [`clip_slab`]).
// Always inlined: called, its vectors are passed through memory, stored in
// halves and read back whole, and the failed store forwarding stalled every
// box solve (the hottest instruction of the ground's pixels).
#[must_use]
#[inline(always)]
pub fn span(min: DVec3, max: DVec3, o: DVec3, d: DVec3, prec: Precision) -> Option<LocalSpan> {
    if d.abs().min_element() <= prec.parallel {
        // Along a face plane: slab by slab, as the other primitives' caps.
        return span_by_slabs(min, max, o, d, prec);
    }
    // No axis parallel: the three slabs at once, with `span_by_slabs`'s
    // results to the bit (the same products with the reciprocal, and on a
    // tie the earlier axis names the face, as its strict comparisons do).
    let inv = d.recip();
    let (ta, tb) = ((min - o) * inv, (max - o) * inv);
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

/// [`span`] slab by slab through [`clip_slab`], which handles a ray
/// parallel to a face.
fn span_by_slabs(min: DVec3, max: DVec3, o: DVec3, d: DVec3, prec: Precision) -> Option<LocalSpan> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_slabs_at_once_match_slab_by_slab_to_the_bit() {
        let mut rng = crate::rng::Rng(0x5851_F42D_4C95_7F2D);
        let prec = Precision { noise: 1e-15, parallel: 1e-12 };
        let (mut fast, mut ties) = (0, 0);
        for k in 0..200_000 {
            let mut r = || rng.unit() * 4.0 - 2.0;
            let (min, max) = (DVec3::new(-1.0, -0.5, -0.25), DVec3::new(1.0, 0.5, 0.75));
            let o = DVec3::new(r(), r(), r()) * 3.0;
            // Every other ray aims at a corner or an edge midpoint, where the
            // slabs' entries or exits tie and the face named must be the same.
            let d = if k % 2 == 0 {
                let c = DVec3::new(
                    [min.x, max.x][k / 2 % 2],
                    [min.y, 0.0, max.y][k / 4 % 3],
                    [min.z, max.z][k / 12 % 2],
                );
                c - o
            } else {
                DVec3::new(r(), r(), r())
            };
            let (a, b) = (span(min, max, o, d, prec), span_by_slabs(min, max, o, d, prec));
            assert_eq!(
                a.map(|s| (s.t0.to_bits(), s.p0, s.t1.to_bits(), s.p1)),
                b.map(|s| (s.t0.to_bits(), s.p0, s.t1.to_bits(), s.p1)),
                "o {o} d {d}"
            );
            fast += usize::from(d.abs().min_element() > prec.parallel);
            ties += usize::from(a.is_some() && k % 2 == 0);
        }
        // The fast path did the work, ties included.
        assert!(fast > 190_000 && ties > 10_000, "fast {fast} ties {ties}");
    }
}
