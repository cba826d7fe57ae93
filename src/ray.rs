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
        if !origin.is_finite() {
            return None;
        }
        let dir = dir.try_normalize()?;
        // Map -0.0 to +0.0 so that 1/d is +inf for both and the slab test's
        // parallel branch is taken.
        let dir = dir + DVec3::ZERO;
        Some(Self { origin, dir, inv_dir: dir.recip() })
    }

    /// The point at parameter `t`.
    #[must_use]
    #[inline]
    pub fn at(&self, t: f64) -> DVec3 {
        self.origin + self.dir * t
    }
}
