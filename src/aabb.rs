//! Axis-aligned bounding boxes and the ray-slab test.

use glam::{DAffine3, DVec3};

use crate::ray::Ray;

/// An axis-aligned box `[min, max]`. It is empty when any `min > max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// The low corner.
    pub min: DVec3,
    /// The high corner.
    pub max: DVec3,
}

impl Aabb {
    /// The empty box: the identity of [`Aabb::union`].
    pub const EMPTY: Self = Self { min: DVec3::INFINITY, max: DVec3::NEG_INFINITY };

    /// The box with corners `min` and `max`.
    #[must_use]
    pub const fn new(min: DVec3, max: DVec3) -> Self {
        Self { min, max }
    }

    /// Whether the box holds no point.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        !(self.min.x <= self.max.x && self.min.y <= self.max.y && self.min.z <= self.max.z)
    }

    /// The smallest box holding both.
    #[must_use]
    pub fn union(&self, o: &Self) -> Self {
        Self { min: self.min.min(o.min), max: self.max.max(o.max) }
    }

    /// The common part of both (possibly empty).
    #[must_use]
    pub fn intersection(&self, o: &Self) -> Self {
        Self { min: self.min.max(o.min), max: self.max.min(o.max) }
    }

    /// The box grown by `d` on every side.
    #[must_use]
    pub fn inflate(&self, d: f64) -> Self {
        if self.is_empty() {
            return *self;
        }
        Self { min: self.min - DVec3::splat(d), max: self.max + DVec3::splat(d) }
    }

    /// The length of the diagonal (0 for an empty box).
    #[must_use]
    pub fn diagonal(&self) -> f64 {
        if self.is_empty() { 0.0 } else { (self.max - self.min).length() }
    }

    /// The centre of the box.
    #[must_use]
    pub fn center(&self) -> DVec3 {
        (self.min + self.max) * 0.5
    }

    /// Whether `p` lies in the closed box.
    #[must_use]
    pub fn contains(&self, p: DVec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// The bounds of this box mapped by `a` (the box of its eight mapped corners).
    #[must_use]
    pub fn transformed(&self, a: &DAffine3) -> Self {
        if self.is_empty() {
            return *self;
        }
        // Arvo's method: per output axis, add the min/max of each column term.
        let mut min = a.translation;
        let mut max = a.translation;
        let cols = [a.matrix3.x_axis, a.matrix3.y_axis, a.matrix3.z_axis];
        for (i, col) in cols.iter().enumerate() {
            let lo = *col * self.min[i];
            let hi = *col * self.max[i];
            min += lo.min(hi);
            max += lo.max(hi);
        }
        Self { min, max }
    }

    /// The parameter range `[t0, t1]` where `ray` is inside the box, clipped
    /// to `[lo, hi]`; `None` when the ray misses it there.
    ///
    /// Branch-free slabs: for an axis the ray is parallel to, `1/d` is
    /// infinite and the slab gives `(−∞, ∞)` or an empty range. A parallel
    /// ray exactly in a bounding plane may count as a miss (0·∞ is NaN, and
    /// `min`/`max` drop NaN); boxes are grown by the model tolerance, so such
    /// a ray lies outside the solid anyway.
    #[must_use]
    #[inline]
    pub fn clip(&self, ray: &Ray, lo: f64, hi: f64) -> Option<(f64, f64)> {
        let a = (self.min - ray.origin) * ray.inv_dir;
        let b = (self.max - ray.origin) * ray.inv_dir;
        let t0 = lo.max(a.min(b).max_element());
        let t1 = hi.min(a.max(b).min_element());
        (t0 <= t1).then_some((t0, t1))
    }
}
