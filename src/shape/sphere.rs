//! The sphere `|p| <= r`.

use glam::DVec3;

use super::{LocalSpan, Precision};
use crate::span::Part;

/// The interval where `o + t d` is inside the sphere of radius `r`.
///
/// Stable form: move to the point `p` of the line closest to the centre;
/// then the half chord is `√((r − |p|)(r + |p|) / |d|²)`, which neither
/// cancels for far origins nor for near-tangent rays. A ray that passes
/// within the noise of tangency (`r − |p| <= prec.noise`) is tangent: no span.
#[must_use]
#[inline]
pub fn span(r: f64, o: DVec3, d: DVec3, prec: Precision) -> Option<LocalSpan> {
    let a = d.length_squared();
    let tc = -o.dot(d) / a;
    let p = o + d * tc;
    let dist = p.length();
    if !(r - dist > prec.noise) {
        return None;
    }
    let q = (r - dist) * (r + dist);
    let h = (q / a).sqrt();
    Some(LocalSpan { t0: tc - h, p0: Part::Sphere, t1: tc + h, p1: Part::Sphere })
}

/// The outward normal at `p`.
#[must_use]
pub fn normal(p: DVec3) -> DVec3 {
    p
}
