//! The cylinder `x² + y² <= r²`, `z0 <= z <= z1`.

use glam::{DVec2, DVec3};

use super::{LocalSpan, Precision, clip_slab, everywhere};
use crate::span::Part;

/// The interval where `o + t d` is inside the cylinder.
///
/// The side is solved like a 2-D sphere about the axis (see
/// [`super::sphere::span`]); a ray parallel to the axis (within `prec`) is
/// inside the side everywhere or nowhere, and one along the side itself is
/// inside; then the caps clip.
#[must_use]
#[inline]
pub fn span(r: f64, z0: f64, z1: f64, o: DVec3, d: DVec3, prec: Precision) -> Option<LocalSpan> {
    let (oxy, dxy) = (DVec2::new(o.x, o.y), DVec2::new(d.x, d.y));
    let a = dxy.length_squared();
    let side = if a.sqrt() <= prec.parallel || a == 0.0 {
        if oxy.length() > r + prec.noise {
            return None;
        }
        everywhere(Part::Side)
    } else {
        let tc = -oxy.dot(dxy) / a;
        let dist = (oxy + dxy * tc).length();
        if !(r - dist > prec.noise) {
            return None;
        }
        let q = (r - dist) * (r + dist);
        let h = (q / a).sqrt();
        LocalSpan { t0: tc - h, p0: Part::Side, t1: tc + h, p1: Part::Side }
    };
    let s = clip_slab(side, o.z, d.z, z0, z1, Part::Bottom, Part::Top, prec)?;
    s.t0.is_finite().then_some(s)
}

/// The outward normal at `p` on `part`.
#[must_use]
pub fn normal(p: DVec3, part: Part) -> DVec3 {
    match part {
        Part::Bottom => DVec3::NEG_Z,
        Part::Top => DVec3::Z,
        _ => DVec3::new(p.x, p.y, 0.0),
    }
}
