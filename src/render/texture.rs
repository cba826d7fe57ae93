//! Textures and their mappings: from a hit point back to texture
//! coordinates (inverse mapping), then to a colour.
//!
//! Mappings work in the frame of the node that set the material, so a
//! texture moves with its node. Coordinates are in that frame's units
//! (spherical and cylindrical angles run over `[0, 1)`); each material then
//! scales and offsets them. Procedural textures repeat with period 1 in
//! `(u, v)`, image textures wrap around.

use std::f64::consts::{PI, TAU};
use std::path::Path;

use glam::{DVec2, DVec3};

/// How a point of a surface finds its texture coordinates `(u, v)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize)]
pub enum Mapping {
    /// `(x, y)`: a projection along z.
    #[default]
    Planar,
    /// Longitude and latitude about the frame's origin, each over `[0, 1]`:
    /// `u` = 0 at −x, running east (counter-clockwise about +z), `v` = 0 at the south pole.
    Spherical,
    /// The angle about the z axis over `[0, 1)` (as `u`), and the height z.
    Cylindrical,
    /// Per face: the projection along the axis the normal points most along.
    Box,
}

impl Mapping {
    /// The texture coordinates of the frame point `p` whose frame normal is `n`.
    #[must_use]
    pub fn uv(self, p: DVec3, n: DVec3) -> DVec2 {
        let angle = |x: f64, y: f64| (y.atan2(x) + PI) / TAU;
        match self {
            Self::Planar => DVec2::new(p.x, p.y),
            Self::Spherical => {
                let r = p.length();
                let lat = if r > 0.0 { (p.z / r).clamp(-1.0, 1.0).asin() } else { 0.0 };
                DVec2::new(angle(p.x, p.y), lat / PI + 0.5)
            }
            Self::Cylindrical => DVec2::new(angle(p.x, p.y), p.z),
            Self::Box => {
                let a = n.abs();
                if a.x >= a.y && a.x >= a.z {
                    DVec2::new(if n.x >= 0.0 { p.y } else { -p.y }, p.z)
                } else if a.y >= a.z {
                    DVec2::new(if n.y >= 0.0 { -p.x } else { p.x }, p.z)
                } else {
                    DVec2::new(p.x, if n.z >= 0.0 { p.y } else { -p.y })
                }
            }
        }
    }
}

/// A texture: a colour for each point `(u, v)`.
#[derive(Clone, Debug, PartialEq)]
pub enum Texture {
    /// Unit squares alternating between `a` (where ⌊u⌋ + ⌊v⌋ is even) and `b`.
    Checker {
        /// The first colour.
        a: DVec3,
        /// The second colour.
        b: DVec3,
    },
    /// Stripes across `u`, each 1/2 wide: `a` on `[0, ½)`, `b` on `[½, 1)`.
    Stripes {
        /// The first colour.
        a: DVec3,
        /// The second colour.
        b: DVec3,
    },
    /// An image, wrapped over the unit square with `v` up.
    Image(ImageTexture),
}

impl Texture {
    /// The colour at `uv`, in linear RGB.
    #[must_use]
    pub fn color(&self, uv: DVec2) -> DVec3 {
        match self {
            Self::Checker { a, b } => {
                // Parity of ⌊u⌋ + ⌊v⌋ (exact far below 2⁶³).
                if (floor_i64(uv.x).wrapping_add(floor_i64(uv.y)) & 1) == 0 { *a } else { *b }
            }
            Self::Stripes { a, b } => {
                if uv.x - uv.x.floor() < 0.5 {
                    *a
                } else {
                    *b
                }
            }
            Self::Image(img) => img.sample(uv),
        }
    }
}

/// `x.floor() as i64` (saturating, and 0 for NaN) without a call to `floor`,
/// which the baseline x86-64 target has no instruction for: the cast
/// truncates towards zero, which is the floor except for negative
/// non-integers, one above it. The truncated value converts back exactly
/// (below 2⁵³ every integer is a double; above, `x` is an integer itself), so
/// comparing it with `x` finds those.
#[must_use]
#[inline]
pub fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x { t.saturating_sub(1) } else { t }
}

/// An image in linear RGB, sampled with bilinear filtering.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageTexture {
    width: usize,
    height: usize,
    /// Rows from the top, linear RGB.
    texels: Vec<DVec3>,
}

impl ImageTexture {
    /// Reads a PNG or JPEG file; its sRGB values are converted to linear.
    ///
    /// # Errors
    /// A message naming why the file cannot be read or decoded.
    pub fn load(path: &Path) -> Result<Self, String> {
        let img = image::ImageReader::open(path)
            .map_err(|e| format!("cannot open texture image {}: {e}", path.display()))?
            .with_guessed_format()
            .map_err(|e| format!("cannot read texture image {}: {e}", path.display()))?
            .decode()
            .map_err(|e| format!("cannot decode texture image {}: {e}", path.display()))?
            .into_rgb8();
        let (width, height) = (img.width() as usize, img.height() as usize);
        let texels = img
            .pixels()
            .map(|p| DVec3::from_array(p.0.map(|c| srgb_to_linear(f64::from(c) / 255.0))))
            .collect();
        Ok(Self { width, height, texels })
    }

    /// An image from linear RGB rows, top first.
    ///
    /// # Panics
    /// If `texels` does not hold `width × height` values, or the image is empty.
    #[must_use]
    pub fn from_texels(width: usize, height: usize, texels: Vec<DVec3>) -> Self {
        assert!(width > 0 && height > 0 && texels.len() == width * height, "texels must fill the image");
        Self { width, height, texels }
    }

    /// Bilinear sample at `uv` (wrapping; `v` = 0 is the bottom row).
    #[must_use]
    pub fn sample(&self, uv: DVec2) -> DVec3 {
        // Texel centres sit at half-integers.
        let x = (uv.x - uv.x.floor()) * self.width as f64 - 0.5;
        let y = (1.0 - (uv.y - uv.y.floor())) * self.height as f64 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let wrap = |i: f64, n: usize| (i as i64).rem_euclid(n as i64) as usize;
        let (i0, i1) = (wrap(x0, self.width), wrap(x0 + 1.0, self.width));
        // Rows clamp at the poles rather than wrap.
        let clamp = |j: f64| (j.max(0.0) as usize).min(self.height - 1);
        let (j0, j1) = (clamp(y0), clamp(y0 + 1.0));
        let at = |i: usize, j: usize| self.texels[j * self.width + i];
        let top = at(i0, j0).lerp(at(i1, j0), fx);
        let bottom = at(i0, j1).lerp(at(i1, j1), fx);
        top.lerp(bottom, fy)
    }
}

/// The sRGB transfer function, inverted: an encoded value in `[0, 1]` to linear.
#[must_use]
pub fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.040_45 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

/// The sRGB transfer function: linear in `[0, 1]` to the encoded value.
#[must_use]
pub fn linear_to_srgb(c: f64) -> f64 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 { c * 12.92 } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_i64_is_the_saturating_floor() {
        let mut values = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, f64::MIN_POSITIVE];
        for e in [0.5, 1.0, 2.0, 2f64.powi(52), 2f64.powi(53), 2f64.powi(62), 2f64.powi(63), 1e300] {
            for x in [e, e.next_up(), e.next_down(), e + 0.5, 3.0 * e] {
                values.extend([x, -x]);
            }
        }
        values.extend((-4000..4000).map(|k| f64::from(k) / 997.0));
        for x in values {
            assert_eq!(floor_i64(x), x.floor() as i64, "{x}");
        }
    }

    #[test]
    fn srgb_round_trips() {
        for k in 0..=255 {
            let c = f64::from(k) / 255.0;
            assert!((linear_to_srgb(srgb_to_linear(c)) - c).abs() < 1e-12);
        }
    }

    #[test]
    fn bilinear_interpolates_between_texel_centres() {
        let img = ImageTexture::from_texels(2, 1, vec![DVec3::ZERO, DVec3::ONE]);
        // Texel centres at u = 0.25 and 0.75; halfway between is 0.5.
        assert!((img.sample(DVec2::new(0.25, 0.5)) - DVec3::ZERO).length() < 1e-12);
        assert!((img.sample(DVec2::new(0.5, 0.5)) - DVec3::splat(0.5)).length() < 1e-12);
        // u wraps: at 0 it is halfway between the last and the first texel.
        assert!((img.sample(DVec2::new(0.0, 0.5)) - DVec3::splat(0.5)).length() < 1e-12);
    }

    #[test]
    fn spherical_mapping_poles_and_seam() {
        let m = Mapping::Spherical;
        assert!((m.uv(DVec3::Z, DVec3::Z).y - 1.0).abs() < 1e-12);
        assert!(m.uv(-DVec3::Z, -DVec3::Z).y.abs() < 1e-12);
        assert!((m.uv(DVec3::X, DVec3::X) - DVec2::new(0.5, 0.5)).length() < 1e-12);
        assert!((m.uv(DVec3::Y, DVec3::Y).x - 0.75).abs() < 1e-12);
    }

    #[test]
    fn jpeg_and_png_images_load_as_linear() {
        let dir = std::env::temp_dir().join(format!("raycsg-texture-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        // sRGB 188 is linear 0.5 (to 3 digits); 8×8 of one colour survives JPEG.
        let img = image::RgbImage::from_pixel(8, 8, image::Rgb([188, 188, 188]));
        for name in ["grey.png", "grey.jpg"] {
            let path = dir.join(name);
            img.save(&path).expect("encode");
            let tex = ImageTexture::load(&path).expect("decode");
            let c = tex.sample(DVec2::new(0.3, 0.6));
            let want = srgb_to_linear(188.0 / 255.0);
            assert!((c - DVec3::splat(want)).abs().max_element() < 0.01, "{name}: {c} vs {want}");
        }
        let garbage = dir.join("garbage.png");
        std::fs::write(&garbage, b"not an image").expect("write");
        let err = ImageTexture::load(&garbage).expect_err("garbage is refused");
        assert!(err.contains("garbage.png"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn checker_alternates() {
        let t = Texture::Checker { a: DVec3::ZERO, b: DVec3::ONE };
        assert_eq!(t.color(DVec2::new(0.5, 0.5)), DVec3::ZERO);
        assert_eq!(t.color(DVec2::new(1.5, 0.5)), DVec3::ONE);
        assert_eq!(t.color(DVec2::new(-0.5, 0.5)), DVec3::ONE);
        assert_eq!(t.color(DVec2::new(-0.5, -0.5)), DVec3::ZERO);
    }
}
