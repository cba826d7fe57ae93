//! Rays: an origin and a unit direction, so that t is a distance.

use glam::DVec3;

/// A ray `origin + t * dir` with `|dir| = 1`, so t measures distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Where the ray starts.
    pub origin: DVec3,
    /// The unit direction.
    pub dir: DVec3,
    /// `1 / dir`, per component (infinite where `dir` is zero).
    pub inv_dir: DVec3,
}

impl Ray {
    /// A ray from `origin` along `dir`, which is normalized here.
    ///
    /// # Panics
    /// If `dir` is zero or not finite, or `origin` is not finite. Use
    /// [`Ray::try_new`] for input from users.
    #[must_use]
    pub fn new(origin: DVec3, dir: DVec3) -> Self {
        Self::try_new(origin, dir).expect("ray needs a finite origin and a finite non-zero direction")
    }

    /// A ray from `origin` along `dir` (normalized here), or `None` when
    /// `dir` is zero or either vector is not finite.
    #[must_use]
    pub fn try_new(origin: DVec3, dir: DVec3) -> Option<Self> {
        let scale = dir.abs().max_element();
        if !origin.is_finite() || !scale.is_finite() || scale == 0.0 {
            return None;
        }
        // Scaled first, so that huge or subnormal directions normalize too.
        let dir = (dir / scale).try_normalize()?;
        // Map -0.0 to +0.0 so that 1/d is +inf for both and the slab test's
        // parallel branch is taken.
        let dir = dir + DVec3::ZERO;
        Some(Self { origin, dir, inv_dir: dir.recip() })
    }

    /// A ray along `dir`, which must already be of unit length (to rounding):
    /// the directions of secondary rays, built from unit vectors, skip the
    /// normalization. Checked in debug builds.
    #[must_use]
    #[inline]
    pub fn from_unit(origin: DVec3, dir: DVec3) -> Self {
        debug_assert!(origin.is_finite() && (dir.length_squared() - 1.0).abs() < 1e-9, "{origin} {dir}");
        let dir = dir + DVec3::ZERO;
        Self { origin, dir, inv_dir: dir.recip() }
    }

    /// The point at parameter `t`.
    #[must_use]
    #[inline]
    pub fn at(&self, t: f64) -> DVec3 {
        self.origin + self.dir * t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huge_and_subnormal_directions_normalize() {
        let r = Ray::try_new(DVec3::ZERO, DVec3::new(1e300, 1e300, 0.0)).unwrap();
        assert!((r.dir - DVec3::new(1.0, 1.0, 0.0) / 2f64.sqrt()).length() < 1e-15);
        let r = Ray::try_new(DVec3::ZERO, DVec3::new(0.0, -1e-320, 0.0)).unwrap();
        assert_eq!(r.dir, DVec3::NEG_Y);
        assert!(Ray::try_new(DVec3::ZERO, DVec3::ZERO).is_none());
        assert!(Ray::try_new(DVec3::ZERO, DVec3::new(f64::INFINITY, 0.0, 0.0)).is_none());
        assert!(Ray::try_new(DVec3::new(f64::NAN, 0.0, 0.0), DVec3::X).is_none());
    }
}
