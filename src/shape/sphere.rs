//! The sphere `|p| <= r`.

use glam::DVec3;

use super::LocalSpan;
use crate::span::Part;

/// The interval where `o + t d` is inside the sphere of radius `r`.
///
/// Stable form: move to the point `p` of the line closest to the centre;
/// then the half chord is `√((r − |p|)(r + |p|) / |d|²)`, which neither
/// cancels for far origins nor for near-tangent rays.
#[must_use]
#[inline]
pub fn span(r: f64, o: DVec3, d: DVec3) -> Option<LocalSpan> {
    let a = d.length_squared();
    let tc = -o.dot(d) / a;
    let p = o + d * tc;
    let dist = p.length();
    let q = (r - dist) * (r + dist);
    if !(q >= 0.0) {
        return None;
    }
    let h = (q / a).sqrt();
    Some(LocalSpan { t0: tc - h, p0: Part::Sphere, t1: tc + h, p1: Part::Sphere })
}

/// The outward normal at `p`.
#[must_use]
pub fn normal(p: DVec3) -> DVec3 {
    p
}
