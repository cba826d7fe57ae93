//! Writes `csg-scenes/textures/earth.png`, a procedural planet for testing
//! spherical texture mapping.
//!
//! ```text
//! cargo run --release --example make_globe_texture [-- OUTPUT.png]
//! ```
//!
//! The image is 512×256 and equirectangular: longitude runs across (the left
//! edge is −180°, the centre column 0°, the right edge +180°) and latitude
//! down (the top row is the north pole). It shows a blue ocean, a few green
//! and brown continents, white polar caps and a thin dark graticule every
//! 30° (the equator and the prime meridian a little darker), so that the
//! orientation of a mapped sphere can be read from a render.
//!
//! The continents are fractal value noise sampled on the unit sphere (so
//! there is no seam at ±180° and no pinching at the poles), thresholded. It
//! uses no external data and no randomness: every run writes the same image.

use std::path::PathBuf;

use glam::DVec3;
use image::{Rgb, RgbImage};

const WIDTH: u32 = 512;
const HEIGHT: u32 = 256;

/// Spacing of the graticule, in degrees.
const GRID_STEP_DEG: f64 = 30.0;

/// The fraction of the surface that is land: the sea level is set at this
/// quantile of the (area-weighted) heights.
const LAND_FRACTION: f64 = 0.3;

/// The latitude, in degrees, where the polar caps begin (before their edge
/// is roughened by noise).
const CAP_LAT_DEG: f64 = 73.0;

/// Changes the continents; any value gives a valid planet.
const SEED: u64 = 0x5EED_0EA7;

/// A pseudo-random number in [0, 1) for the lattice point `(i, j, k)`
/// (the splitmix64 finaliser applied to the mixed coordinates).
fn lattice(i: i64, j: i64, k: i64, seed: u64) -> f64 {
    let mut x = seed
        ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (k as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    x ^= x >> 30;
    x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x ^= x >> 27;
    x = x.wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^= x >> 31;
    (x >> 11) as f64 / (1u64 << 53) as f64
}

/// Smooth 3-D value noise in [0, 1]: the lattice values blended by a quintic fade.
fn value_noise(p: DVec3, seed: u64) -> f64 {
    let cell = p.floor();
    let f = p - cell;
    let fade = f * f * f * (f * (f * 6.0 - 15.0) + 10.0);
    let (i, j, k) = (cell.x as i64, cell.y as i64, cell.z as i64);
    let mut sum = 0.0;
    for corner in 0..8 {
        let (di, dj, dk) = (corner & 1, (corner >> 1) & 1, (corner >> 2) & 1);
        let w = |d: i64, t: f64| if d == 1 { t } else { 1.0 - t };
        sum += w(di, fade.x) * w(dj, fade.y) * w(dk, fade.z) * lattice(i + di, j + dj, k + dk, seed);
    }
    sum
}

/// Fractal noise in [0, 1]: `octaves` layers of value noise, each of twice the
/// frequency and half the weight of the one before.
fn fbm(p: DVec3, octaves: u32, seed: u64) -> f64 {
    let (mut sum, mut weight, mut total, mut freq) = (0.0, 1.0, 0.0, 1.0);
    for octave in 0..octaves {
        sum += weight * value_noise(p * freq, seed.wrapping_add(u64::from(octave)));
        total += weight;
        weight *= 0.5;
        freq *= 2.0;
    }
    sum / total
}

/// The point on the unit sphere at `lon`, `lat` (radians); +z is north.
fn on_sphere(lon: f64, lat: f64) -> DVec3 {
    DVec3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin())
}

/// `a` blended towards `b` by `t`, clamped to [0, 1].
fn mix(a: DVec3, b: DVec3, t: f64) -> DVec3 {
    a + (b - a) * t.clamp(0.0, 1.0)
}

/// How much a graticule line one pixel wide darkens a pixel at `deg` (a
/// longitude or latitude), where a degree spans `px_per_deg` pixels: 0 away
/// from the lines, up to 0.4 on them and 0.65 on the line through 0°.
fn line_darkness(deg: f64, px_per_deg: f64) -> f64 {
    let nearest = (deg / GRID_STEP_DEG).round() * GRID_STEP_DEG;
    let coverage = (1.0 - ((nearest - deg) * px_per_deg).abs()).max(0.0);
    coverage * if nearest == 0.0 { 0.65 } else { 0.4 }
}

/// The terrain height at `lon`, `lat` (degrees), in [0, 1].
fn height(lon: f64, lat: f64) -> f64 {
    let p = on_sphere(lon.to_radians(), lat.to_radians());
    // A slight stretch along the rotation axis gives broader, east-west continents.
    fbm(p * DVec3::new(1.1, 1.1, 1.5) + DVec3::splat(3.7), 6, SEED)
}

/// The sea level and the highest height: the `1 - LAND_FRACTION` quantile of
/// `heights`, each weighted by the area of its pixel, and the maximum.
fn sea_level(heights: &[(f64, f64)]) -> (f64, f64) {
    let mut sorted = heights.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = sorted.iter().map(|&(_, w)| w).sum();
    let mut below = 0.0;
    let mut level = sorted[0].0;
    for &(h, w) in &sorted {
        below += w;
        level = h;
        if below >= (1.0 - LAND_FRACTION) * total {
            break;
        }
    }
    (level, sorted[sorted.len() - 1].0)
}

/// The colour of the planet at `lon`, `lat` (degrees) of height `h`, before
/// the graticule.
fn surface(lon: f64, lat: f64, h: f64, sea: f64, top: f64) -> DVec3 {
    let colour = if h < sea {
        let depth = (sea - h) / 0.08;
        mix(DVec3::new(0.16, 0.42, 0.76), DVec3::new(0.07, 0.22, 0.58), depth)
    } else {
        let elevation = (h - sea) / (top - sea).max(f64::MIN_POSITIVE);
        let lowland = DVec3::new(0.22, 0.52, 0.18);
        let upland = DVec3::new(0.40, 0.48, 0.20);
        let mountain = DVec3::new(0.55, 0.40, 0.24);
        if elevation < 0.3 {
            mix(lowland, upland, elevation / 0.3)
        } else {
            mix(upland, mountain, (elevation - 0.3) / 0.4)
        }
    };

    // Polar caps, with an edge roughened by finer noise.
    let p = on_sphere(lon.to_radians(), lat.to_radians());
    let wobble = 8.0 * (fbm(p * 5.0, 3, SEED ^ 0xCA95) - 0.5);
    let into_cap = lat.abs() - (CAP_LAT_DEG + wobble);
    mix(colour, DVec3::new(0.94, 0.96, 0.99), into_cap / 0.8 + 0.5)
}

fn main() {
    let out = std::env::args_os().nth(1).map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("csg-scenes/textures/earth.png"),
        PathBuf::from,
    );
    let px_per_deg_x = f64::from(WIDTH) / 360.0;
    let px_per_deg_y = f64::from(HEIGHT) / 180.0;

    // Pixel centres.
    let lon_of = |x: u32| (f64::from(x) + 0.5) / px_per_deg_x - 180.0;
    let lat_of = |y: u32| 90.0 - (f64::from(y) + 0.5) / px_per_deg_y;

    // (height, area weight) of every pixel, row by row.
    let heights: Vec<(f64, f64)> = (0..HEIGHT)
        .flat_map(|y| (0..WIDTH).map(move |x| (x, y)))
        .map(|(x, y)| (height(lon_of(x), lat_of(y)), lat_of(y).to_radians().cos()))
        .collect();
    let (sea, top) = sea_level(&heights);

    let img = RgbImage::from_fn(WIDTH, HEIGHT, |x, y| {
        let (lon, lat) = (lon_of(x), lat_of(y));
        let h = heights[(y * WIDTH + x) as usize].0;
        let mut c = surface(lon, lat, h, sea, top);

        // The graticule darkens what is under it; parallels stop short of the poles.
        let meridian = line_darkness(lon, px_per_deg_x);
        let parallel =
            if lat.abs() < 90.0 - GRID_STEP_DEG / 2.0 { line_darkness(lat, px_per_deg_y) } else { 0.0 };
        c *= 1.0 - meridian.max(parallel);

        let byte = |v: f64| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
        Rgb([byte(c.x), byte(c.y), byte(c.z)])
    });

    if let Some(dir) = out.parent()
        && let Err(e) = std::fs::create_dir_all(dir)
    {
        eprintln!("make_globe_texture: cannot create {}: {e}", dir.display());
        std::process::exit(1);
    }
    if let Err(e) = img.save(&out) {
        eprintln!("make_globe_texture: cannot write {}: {e}", out.display());
        std::process::exit(1);
    }
    println!("wrote {} ({WIDTH}x{HEIGHT})", out.display());
}
