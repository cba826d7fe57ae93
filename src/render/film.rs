//! Writing images: the colour PNG (8-bit sRGB), the depth image (16-bit,
//! with its near and far distances in text chunks) and the normal image.
//! Every file is written to a temporary name beside it and renamed into
//! place, so a failed write never leaves half a file where a good one was.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::Error;
use crate::render::texture::srgb_to_linear;
use crate::render::trace::Frame;

/// Depth images map `near` to 0 and `far` to this value; pixels that hit
/// nothing are 65535.
pub const DEPTH_FAR_VALUE: u16 = 65534;

/// The near and far first-hit distances of a depth image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthRange {
    /// The smallest first-hit distance.
    pub near: f64,
    /// The largest.
    pub far: f64,
}

/// The colour image as 8-bit sRGB, rows from the top.
#[must_use]
pub fn srgb8(frame: &Frame) -> Vec<u8> {
    let table = SrgbTable::get();
    let mut out = Vec::with_capacity(3 * frame.color.len());
    for c in &frame.color {
        out.extend([table.code(c.x), table.code(c.y), table.code(c.z)]);
    }
    out
}

/// Buckets of the linear range `[0, 1]` in the table that starts the code search.
const SRGB_BUCKETS: usize = 4096;

/// The thresholds of the 8-bit sRGB encoding in linear space, and where
/// the search for a code starts in each bucket of `[0, 1]`.
struct SrgbTable {
    /// `steps[k]` is the linear value of (k + ½)/255, where code k+1
    /// starts; `steps[255]` is infinite, so that no code passes 255.
    steps: [f64; 256],
    /// The code at the start of each bucket: the number of thresholds at
    /// or below it.
    start: [u8; SRGB_BUCKETS],
}

impl SrgbTable {
    /// The table, built on first use.
    fn get() -> &'static Self {
        static TABLE: std::sync::OnceLock<SrgbTable> = std::sync::OnceLock::new();
        TABLE.get_or_init(|| {
            let steps: [f64; 256] = std::array::from_fn(|k| {
                if k < 255 { srgb_to_linear((k as f64 + 0.5) / 255.0) } else { f64::INFINITY }
            });
            let start = std::array::from_fn(|i| {
                steps.partition_point(|&s| s <= i as f64 / SRGB_BUCKETS as f64) as u8
            });
            Self { steps, start }
        })
    }

    /// `round(255 · sRGB(x))` for linear `x`, clamped to `[0, 255]`, without
    /// a `powf`: the code is the number of thresholds at or below `x`. At
    /// most one threshold falls inside a bucket (the curve's steepest slope
    /// is 12.92 · 255 / 4096 < 1 code per bucket), so one comparison past
    /// the bucket's start finishes it. (`x · 4096` is exact, so `x` lies in
    /// the bucket its index names.)
    #[inline]
    fn code(&self, x: f64) -> u8 {
        if !(x > 0.0) {
            return 0;
        }
        if x >= 1.0 {
            return 255;
        }
        let k = self.start[(x * SRGB_BUCKETS as f64) as u32 as usize];
        k + u8::from(self.steps[usize::from(k)] <= x)
    }
}

/// Writes the colour image as a PNG, under a temporary name until
/// [`Staged::commit`].
///
/// # Errors
/// If the file cannot be written.
pub fn stage_color(frame: &Frame, path: &Path) -> Result<Staged, Error> {
    stage_png(path, frame.width, frame.height, png::ColorType::Rgb, png::BitDepth::Eight, &srgb8(frame), &[])
}

/// Writes the depth image (16-bit grey) under a temporary name, with its
/// range, or `None` when nothing was hit (the image is then all 65535).
///
/// # Errors
/// If the file cannot be written.
pub fn stage_depth(frame: &Frame, path: &Path) -> Result<(Staged, Option<DepthRange>), Error> {
    let hits = frame.first.iter().flatten().map(|h| h.distance);
    let range = hits.clone().fold(None, |r: Option<DepthRange>, d| {
        Some(r.map_or(DepthRange { near: d, far: d }, |r| DepthRange {
            near: r.near.min(d),
            far: r.far.max(d),
        }))
    });
    let scale = range
        .map_or(0.0, |r| if r.far > r.near { f64::from(DEPTH_FAR_VALUE) / (r.far - r.near) } else { 0.0 });
    let data: Vec<u8> = frame
        .first
        .iter()
        .flat_map(|h| {
            let v = match (h, range) {
                (Some(h), Some(r)) => ((h.distance - r.near) * scale).round() as u16,
                _ => u16::MAX,
            };
            v.to_be_bytes()
        })
        .collect();
    let text: Vec<(&str, String)> = match range {
        Some(r) => vec![("near", format!("{:e}", r.near)), ("far", format!("{:e}", r.far))],
        None => vec![],
    };
    let staged = stage_png(
        path,
        frame.width,
        frame.height,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &data,
        &text,
    )?;
    Ok((staged, range))
}

/// Writes the normal image under a temporary name: each first-hit outward
/// normal `n` as the colour `(n + 1) / 2`; pixels that hit nothing are black.
///
/// # Errors
/// If the file cannot be written.
pub fn stage_normals(frame: &Frame, path: &Path) -> Result<Staged, Error> {
    let data: Vec<u8> = frame
        .first
        .iter()
        .flat_map(|h| match h {
            Some(h) => h.normal.to_array().map(|x| ((x + 1.0) * 127.5).round().clamp(0.0, 255.0) as u8),
            None => [0; 3],
        })
        .collect();
    stage_png(path, frame.width, frame.height, png::ColorType::Rgb, png::BitDepth::Eight, &data, &[])
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;
    use crate::render::texture::linear_to_srgb;

    /// The search in [`SrgbTable::code`] takes one step: no bucket holds
    /// two thresholds.
    #[test]
    fn srgb_buckets_hold_at_most_one_threshold() {
        let t = SrgbTable::get();
        for i in 0..SRGB_BUCKETS {
            let k = usize::from(t.start[i]);
            let end = (i + 1) as f64 / SRGB_BUCKETS as f64;
            assert!(k + 1 >= 256 || t.steps[k + 1] > end, "bucket {i}");
        }
    }

    #[test]
    fn srgb8_rounds_like_the_transfer_function() {
        let values: Vec<f64> =
            (0..=20_000).map(|k| f64::from(k) / 20_000.0).chain([-1.0, 2.0, 0.0031308]).collect();
        let frame = Frame {
            width: values.len() as u32,
            height: 1,
            color: values.iter().map(|&x| DVec3::splat(x)).collect(),
            first: vec![None; values.len()],
            counts: Default::default(),
            seconds: 0.0,
        };
        let got = srgb8(&frame);
        for (k, &x) in values.iter().enumerate() {
            let want = (linear_to_srgb(x) * 255.0).round() as u8;
            // Exactly at a threshold the two may round apart by one.
            assert!(got[3 * k].abs_diff(want) <= 1, "{x}: {} vs {want}", got[3 * k]);
            if got[3 * k] != want {
                let mid = (f64::from(got[3 * k].max(want)) - 0.5) / 255.0;
                assert!((linear_to_srgb(x) - mid).abs() < 1e-12, "{x} is not at a rounding threshold");
            }
        }
    }
}

fn stage_png(
    path: &Path,
    w: u32,
    h: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
    text: &[(&str, String)],
) -> Result<Staged, Error> {
    stage(path, |out| {
        let mut enc = png::Encoder::new(out, w, h);
        enc.set_color(color);
        enc.set_depth(depth);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        enc.set_compression(png::Compression::Fast);
        for (k, v) in text {
            enc.add_text_chunk((*k).to_owned(), v.clone()).map_err(std::io::Error::other)?;
        }
        let mut writer = enc.write_header().map_err(std::io::Error::other)?;
        writer.write_image_data(data).map_err(std::io::Error::other)?;
        writer.finish().map_err(std::io::Error::other)
    })
}

/// A file written under a temporary name beside its destination. It moves
/// into place on [`Staged::commit`]; dropped uncommitted, it is removed.
#[derive(Debug)]
#[must_use = "a staged file is removed unless committed"]
pub struct Staged {
    tmp: PathBuf,
    path: PathBuf,
    committed: bool,
}

impl Staged {
    /// Renames the file over its destination.
    ///
    /// # Errors
    /// If the rename fails (the temporary file is then removed).
    pub fn commit(mut self) -> Result<(), Error> {
        std::fs::rename(&self.tmp, &self.path)
            .map_err(|source| Error::Write { path: self.path.clone(), source })?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes a file through `fill` under a temporary name in the same folder
/// as `path`; nothing at `path` changes until the result is committed. On
/// failure the temporary file is removed.
///
/// # Errors
/// If the file cannot be created or written.
pub fn stage(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<Staged, Error> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name =
        path.file_name().ok_or_else(|| Error::Usage(format!("{}: not a file name", path.display())))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".{}.tmp", std::process::id()));
    let staged = Staged { tmp: dir.join(tmp_name), path: path.to_owned(), committed: false };
    let result = (|| {
        let file = std::fs::File::create(&staged.tmp)?;
        let mut out = std::io::BufWriter::new(file);
        fill(&mut out)?;
        out.flush()?;
        out.into_inner().map_err(std::io::IntoInnerError::into_error)?.sync_all()
    })();
    // On failure `staged` drops here and removes the temporary file.
    result.map(|()| staged).map_err(|source| Error::Write { path: path.to_owned(), source })
}

/// Writes a file through `fill` under a temporary name in the same folder,
/// then renames it over `path`. On any failure the temporary file is
/// removed and `path` is untouched.
///
/// # Errors
/// If the file cannot be created, written or renamed.
pub fn write_atomically(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<(), Error> {
    stage(path, fill)?.commit()
}
