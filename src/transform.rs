//! Affine transforms, built from the operations users write.
//!
//! Every constructor validates its input: non-finite numbers, zero scales,
//! zero axes and singular or non-affine matrices are rejected with a
//! [`GeomError`]. Angles are in degrees, as in OpenSCAD.

use glam::{DAffine3, DMat3, DMat4, DVec3, DVec4};

use crate::error::GeomError;
use crate::tol::SINGULAR_REL;

fn finite3(what: &str, v: DVec3) -> Result<(), GeomError> {
    if v.is_finite() { Ok(()) } else { Err(GeomError(format!("{what} must be finite, found {v}"))) }
}

/// Sine and cosine of an angle in degrees, exact at multiples of 30° and 45°
/// where the exact value is representable (0, ±1/2, ±1), so that
/// `rotate([0, 90, 0])` maps axis-aligned faces onto axis-aligned faces exactly.
#[must_use]
pub fn sin_cos_deg(deg: f64) -> (f64, f64) {
    let r = deg.rem_euclid(360.0);
    // Exact values where they are representable.
    match r {
        0.0 => (0.0, 1.0),
        30.0 => (0.5, (3.0f64).sqrt() / 2.0),
        60.0 => ((3.0f64).sqrt() / 2.0, 0.5),
        90.0 => (1.0, 0.0),
        120.0 => ((3.0f64).sqrt() / 2.0, -0.5),
        150.0 => (0.5, -(3.0f64).sqrt() / 2.0),
        180.0 => (0.0, -1.0),
        210.0 => (-0.5, -(3.0f64).sqrt() / 2.0),
        240.0 => (-(3.0f64).sqrt() / 2.0, -0.5),
        270.0 => (-1.0, 0.0),
        300.0 => (-(3.0f64).sqrt() / 2.0, 0.5),
        330.0 => (-0.5, (3.0f64).sqrt() / 2.0),
        _ => r.to_radians().sin_cos(),
    }
}

/// A translation by `v`.
///
/// # Errors
/// If `v` is not finite.
pub fn translate(v: DVec3) -> Result<DAffine3, GeomError> {
    finite3("translate", v)?;
    Ok(DAffine3::from_translation(v))
}

/// OpenSCAD's `rotate([x, y, z])`: about x first, then y, then z
/// (the matrix is `Rz * Ry * Rx`). Degrees.
///
/// # Errors
/// If an angle is not finite.
pub fn rotate_xyz(deg: DVec3) -> Result<DAffine3, GeomError> {
    finite3("rotate angles", deg)?;
    let (sx, cx) = sin_cos_deg(deg.x);
    let (sy, cy) = sin_cos_deg(deg.y);
    let (sz, cz) = sin_cos_deg(deg.z);
    let rx = DMat3::from_cols(DVec3::X, DVec3::new(0.0, cx, sx), DVec3::new(0.0, -sx, cx));
    let ry = DMat3::from_cols(DVec3::new(cy, 0.0, -sy), DVec3::Y, DVec3::new(sy, 0.0, cy));
    let rz = DMat3::from_cols(DVec3::new(cz, sz, 0.0), DVec3::new(-sz, cz, 0.0), DVec3::Z);
    Ok(DAffine3::from_mat3(rz * ry * rx))
}

/// A rotation by `deg` degrees about `axis` (right-handed), as OpenSCAD's
/// `rotate(a = deg, v = axis)`.
///
/// # Errors
/// If the angle or axis is not finite, or the axis is zero.
pub fn rotate_axis(deg: f64, axis: DVec3) -> Result<DAffine3, GeomError> {
    finite3("rotation axis", axis)?;
    if !deg.is_finite() {
        return Err(GeomError(format!("rotation angle must be finite, found {deg}")));
    }
    let Some(u) = axis.try_normalize() else {
        return Err(GeomError("rotation axis must not be zero".into()));
    };
    let (s, c) = sin_cos_deg(deg);
    let t = 1.0 - c;
    let m = DMat3::from_cols(
        DVec3::new(t * u.x * u.x + c, t * u.x * u.y + s * u.z, t * u.x * u.z - s * u.y),
        DVec3::new(t * u.x * u.y - s * u.z, t * u.y * u.y + c, t * u.y * u.z + s * u.x),
        DVec3::new(t * u.x * u.z + s * u.y, t * u.y * u.z - s * u.x, t * u.z * u.z + c),
    );
    Ok(DAffine3::from_mat3(m))
}

/// A scale by `v` along the axes; components may be negative (a mirror)
/// but not zero.
///
/// # Errors
/// If a component is zero or not finite, or the product of the three
/// overflows or underflows (the map is then out of range or singular).
pub fn scale(v: DVec3) -> Result<DAffine3, GeomError> {
    finite3("scale", v)?;
    if v.x == 0.0 || v.y == 0.0 || v.z == 0.0 {
        return Err(GeomError(format!("scale must not be zero on any axis, found {v}")));
    }
    let a = DAffine3::from_scale(v);
    check_invertible(&a)?;
    Ok(a)
}

/// OpenSCAD's `mirror(n)`: a reflection in the plane through the origin
/// with normal `n`.
///
/// # Errors
/// If `n` is zero or not finite.
pub fn mirror(n: DVec3) -> Result<DAffine3, GeomError> {
    finite3("mirror normal", n)?;
    let Some(u) = n.try_normalize() else {
        return Err(GeomError("mirror normal must not be zero".into()));
    };
    let m = DMat3::IDENTITY - DMat3::from_cols(u * u.x, u * u.y, u * u.z) * 2.0;
    Ok(DAffine3::from_mat3(m))
}

/// A general affine map from a 4×4 homogeneous matrix given by rows.
///
/// # Errors
/// If an entry is not finite, the last row is not `(0, 0, 0, 1)` (the map
/// would be projective, not affine), or the linear part is singular.
pub fn from_rows(rows: [[f64; 4]; 4]) -> Result<DAffine3, GeomError> {
    if rows.iter().flatten().any(|x| !x.is_finite()) {
        return Err(GeomError("matrix entries must be finite".into()));
    }
    if rows[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(GeomError(format!(
            "matrix is not affine: its last row must be [0, 0, 0, 1], found {:?}",
            rows[3]
        )));
    }
    let m = DMat4::from_cols(
        DVec4::new(rows[0][0], rows[1][0], rows[2][0], rows[3][0]),
        DVec4::new(rows[0][1], rows[1][1], rows[2][1], rows[3][1]),
        DVec4::new(rows[0][2], rows[1][2], rows[2][2], rows[3][2]),
        DVec4::new(rows[0][3], rows[1][3], rows[2][3], rows[3][3]),
    );
    let a = DAffine3::from_mat4(m);
    check_invertible(&a)?;
    Ok(a)
}

/// Rejects a map whose linear part is singular, relative to its own size:
/// `|det| <= SINGULAR_REL * (product of column lengths)`.
///
/// # Errors
/// If the map is singular or not finite.
pub fn check_invertible(a: &DAffine3) -> Result<(), GeomError> {
    let m = a.matrix3;
    let scale = m.x_axis.length() * m.y_axis.length() * m.z_axis.length();
    let det = m.determinant();
    if !det.is_finite() || !scale.is_finite() {
        return Err(GeomError(format!(
            "transform is out of range: expected a finite determinant, found {det:e} (volumes would overflow)"
        )));
    }
    if det.abs() <= SINGULAR_REL * scale || scale == 0.0 {
        return Err(GeomError(format!(
            "transform is singular (determinant {det:e}): it would flatten the solid"
        )));
    }
    Ok(())
}
