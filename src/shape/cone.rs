//! The frustum or cone `x² + y² <= w(z)²`, `z0 <= z <= z1`, where the radius
//! `w(z)` runs linearly from `r0` at `z0` to `r1` at `z1`.

use glam::DVec3;

use super::{LocalSpan, Precision, clip_slab, everywhere, quadratic};
use crate::span::Part;

/// The interval where `o + t d` is inside the frustum.
///
/// Along the ray, `x² + y² − w² = A t² + 2 B t + C`. Inside the double cone
/// is where that is `<= 0`: between the roots when `A > 0`, outside them when
/// `A < 0`. Within the slab `z0..z1` the radius is never negative, so only
/// the right nappe is there, and since the frustum is convex the pieces that
/// survive the slab are joined into one interval (they can only be apart by
/// rounding, at the apex). A ray that touches the side within the noise of
/// tangency gets no span from it: the discriminant is compared with the one
/// a sphere of the cone's largest radius would have at that depth.
#[must_use]
pub fn span(r0: f64, r1: f64, z0: f64, z1: f64, o: DVec3, d: DVec3, prec: Precision) -> Option<LocalSpan> {
    let k = (r1 - r0) / (z1 - z0);
    let w0 = r0 + k * (o.z - z0);
    let wd = k * d.z;
    let a = d.x.mul_add(d.x, d.y.mul_add(d.y, -wd * wd));
    let b = o.x.mul_add(d.x, o.y.mul_add(d.y, -w0 * wd));
    let c = o.x.mul_add(o.x, o.y.mul_add(o.y, -w0 * w0));
    let side = |t0, t1| LocalSpan { t0, p0: Part::Side, t1, p1: Part::Side };
    let clip = |s: LocalSpan| clip_slab(s, o.z, d.z, z0, z1, Part::Bottom, Part::Top, prec);
    let tangent = |ta: f64, tb: f64| {
        a > 0.0 && (tb - ta) * 0.5 * a <= (2.0 * r0.max(r1) * prec.noise * d.length_squared()).sqrt()
    };
    let pieces: [Option<LocalSpan>; 2] = if a == 0.0 {
        // Parallel to a generator: 2 b t + c <= 0.
        if b == 0.0 {
            [(c <= 0.0).then(|| everywhere(Part::Side)), None]
        } else {
            let t = -c / (2.0 * b);
            if b > 0.0 {
                [Some(side(f64::NEG_INFINITY, t)), None]
            } else {
                [Some(side(t, f64::INFINITY)), None]
            }
        }
    } else {
        match quadratic::roots(a, b, c) {
            Some((ta, tb)) if tangent(ta, tb) => [None, None],
            Some((ta, tb)) if a > 0.0 => [Some(side(ta, tb)), None],
            Some((ta, tb)) => [Some(side(f64::NEG_INFINITY, ta)), Some(side(tb, f64::INFINITY))],
            None if a > 0.0 => [None, None],
            None => [Some(everywhere(Part::Side)), None],
        }
    };
    let mut hull: Option<LocalSpan> = None;
    for s in pieces.into_iter().flatten().filter_map(clip) {
        hull = Some(match hull {
            None => s,
            Some(h) => {
                let (t0, p0) = if s.t0 < h.t0 { (s.t0, s.p0) } else { (h.t0, h.p0) };
                let (t1, p1) = if s.t1 > h.t1 { (s.t1, s.p1) } else { (h.t1, h.p1) };
                LocalSpan { t0, p0, t1, p1 }
            }
        });
    }
    hull.filter(|s| s.t0.is_finite() && s.t1.is_finite())
}

/// The outward normal at `p` on `part`. At the apex, where the side has no
/// normal, the axis direction away from the base is used.
#[must_use]
pub fn normal(r0: f64, r1: f64, z0: f64, z1: f64, p: DVec3, part: Part) -> DVec3 {
    match part {
        Part::Bottom => DVec3::NEG_Z,
        Part::Top => DVec3::Z,
        _ => {
            let k = (r1 - r0) / (z1 - z0);
            let w = r0 + k * (p.z - z0);
            // Gradient of x² + y² − w(z)², halved.
            let n = DVec3::new(p.x, p.y, -w * k);
            if n.length_squared() > 0.0 { n } else { DVec3::new(0.0, 0.0, -k.signum()) }
        }
    }
}
