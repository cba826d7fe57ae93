//! The pinhole camera.

use glam::DVec3;

use crate::aabb::Aabb;
use crate::ray::Ray;

/// The field of view, in degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fov {
    /// Across the image's height.
    Vertical(f64),
    /// Across its width (as POV-Ray's `angle`).
    Horizontal(f64),
}

/// A camera as written: position and aim may be left to the default framing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraSpec {
    /// The eye; `None` places it to frame the scene.
    pub eye: Option<DVec3>,
    /// The point looked at; `None` is the centre of the scene's bounds.
    pub look_at: Option<DVec3>,
    /// The up direction.
    pub up: DVec3,
    /// The field of view.
    pub fov: Fov,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

/// The default image size.
pub const DEFAULT_SIZE: (u32, u32) = (640, 480);
/// The default vertical field of view, degrees.
pub const DEFAULT_FOV: f64 = 40.0;
/// The default camera looks along this direction (down and to the side), z up.
const DEFAULT_VIEW: DVec3 = DVec3::new(-0.45, 1.0, -0.6);
/// The default camera stands this much farther back than the distance at
/// which the scene's bounds touch the image's edges.
const FRAME_MARGIN: f64 = 1.12;

impl Default for CameraSpec {
    fn default() -> Self {
        Self {
            eye: None,
            look_at: None,
            up: DVec3::Z,
            fov: Fov::Vertical(DEFAULT_FOV),
            width: DEFAULT_SIZE.0,
            height: DEFAULT_SIZE.1,
        }
    }
}

impl CameraSpec {
    /// The camera for a `width × height` image of a scene bounded by `bounds`.
    #[must_use]
    pub fn resolve(&self, bounds: &Aabb, width: u32, height: u32) -> Camera {
        let (fw, fh) = (f64::from(width), f64::from(height));
        // Half-extents of the image plane at distance 1.
        let (half_w, half_h) = match self.fov {
            Fov::Vertical(deg) => {
                let h = (deg.to_radians() / 2.0).tan();
                (h * fw / fh, h)
            }
            Fov::Horizontal(deg) => {
                let w = (deg.to_radians() / 2.0).tan();
                (w, w * fh / fw)
            }
        };
        let center = if bounds.is_empty() { DVec3::ZERO } else { bounds.center() };
        let look_at = self.look_at.unwrap_or(center);
        let eye = self.eye.unwrap_or_else(|| {
            // Back off along the default view until every corner of the
            // bounds is inside the image: a corner at offset v from the
            // point looked at needs distance |v·right| / half_w − v·fwd
            // (and likewise up).
            let fwd = DEFAULT_VIEW.normalize();
            let right = fwd.cross(self.up).normalize();
            let up = right.cross(fwd);
            let mut dist: f64 = if bounds.is_empty() { 4.0 } else { 0.0 };
            for k in 0..8 {
                if bounds.is_empty() {
                    break;
                }
                let c = DVec3::new(
                    if k & 1 == 0 { bounds.min.x } else { bounds.max.x },
                    if k & 2 == 0 { bounds.min.y } else { bounds.max.y },
                    if k & 4 == 0 { bounds.min.z } else { bounds.max.z },
                );
                let v = c - look_at;
                let need = (v.dot(right).abs() / half_w).max(v.dot(up).abs() / half_h) - v.dot(fwd);
                dist = dist.max(need);
            }
            // Never inside the bounds.
            let radius = if bounds.is_empty() { 1.0 } else { bounds.diagonal() / 2.0 };
            look_at - fwd * (FRAME_MARGIN * dist).max(1.5 * radius)
        });
        let fwd = (look_at - eye).normalize();
        let right = fwd.cross(self.up).normalize();
        let up = right.cross(fwd);
        Camera {
            eye,
            corner: fwd - right * half_w + up * half_h,
            dx: right * (2.0 * half_w / fw),
            dy: -up * (2.0 * half_h / fh),
            width,
            height,
        }
    }
}

/// A camera's pixel grid in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// The eye.
    pub eye: DVec3,
    /// The direction through the image's top-left corner.
    corner: DVec3,
    /// One pixel to the right.
    dx: DVec3,
    /// One pixel down.
    dy: DVec3,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
}

impl Camera {
    /// The image point `(x, y)` in pixels that world point `p` projects to,
    /// or `None` when `p` is not in front of the eye.
    #[must_use]
    pub fn project(&self, p: DVec3) -> Option<(f64, f64)> {
        let centre =
            self.corner + self.dx * (f64::from(self.width) / 2.0) + self.dy * (f64::from(self.height) / 2.0);
        let v = p - self.eye;
        let depth = v.dot(centre) / centre.length_squared();
        if !(depth > 0.0) {
            return None;
        }
        let on_plane = v / depth - self.corner;
        Some((
            on_plane.dot(self.dx) / self.dx.length_squared(),
            on_plane.dot(self.dy) / self.dy.length_squared(),
        ))
    }

    /// The image rectangle `[x0, x1] × [y0, y1]` that every camera ray
    /// meeting `b` passes through, or `None` when `b` reaches behind the
    /// eye (then any ray may meet it). The projection of a box in front of
    /// the eye lies within the bounds of its projected corners.
    #[must_use]
    pub fn screen_bounds(&self, b: &Aabb) -> Option<[f64; 4]> {
        if b.is_empty() {
            return Some([f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY]);
        }
        let mut r = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
        for k in 0..8 {
            let c = DVec3::new(
                if k & 1 == 0 { b.min.x } else { b.max.x },
                if k & 2 == 0 { b.min.y } else { b.max.y },
                if k & 4 == 0 { b.min.z } else { b.max.z },
            );
            let (x, y) = self.project(c)?;
            r = [r[0].min(x), r[1].max(x), r[2].min(y), r[3].max(y)];
        }
        Some(r)
    }

    /// The ray through image point `(x, y)`, in pixels from the top-left
    /// corner (pixel `(i, j)` covers `[i, i+1) × [j, j+1)`).
    #[must_use]
    ///
    /// # Panics
    /// If the camera is degenerate (an eye or a direction that is not
    /// finite), as [`Ray::new`] does.
    pub fn ray(&self, x: f64, y: f64) -> Ray {
        let d = self.corner + self.dx * x + self.dy * y;
        // Not scaled first, as `Ray::new` does (three divisions a ray): `d`
        // is the unit view direction plus offsets in the image plane, so
        // its length is at least 1 and far from overflowing for any field
        // of view below 180°.
        let length = d.length();
        assert!(
            self.eye.is_finite() && length.is_finite() && length > 0.0,
            "ray needs a finite origin and a finite non-zero direction"
        );
        Ray::from_unit(self.eye, d * (1.0 / length))
    }
}
