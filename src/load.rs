//! Loading models from files, chosen by extension.
//!
//! Parsing runs on a thread with a large stack: the RON reader is a serde
//! deserializer, which recurses once per nesting level. Its depth is capped
//! ([`crate::scene::ron::MAX_DEPTH`]) and the stack is sized for the cap, so
//! a deep file gets an error, never a stack overflow. The OpenSCAD reader
//! and everything after parsing use explicit stacks.

use std::io::Read;
use std::path::Path;

use crate::csg::Solid;
use crate::error::{Error, Result, SourcePos};
use crate::model::Model;
use crate::render::scene::SceneDesc;
use crate::scene::ron::{parse_ron_scene, place_leaf};
use crate::scene::scad::parse_scad;

/// The parser thread's stack: enough for [`crate::scene::ron::MAX_DEPTH`]
/// levels at about 15 KiB each, as measured for the serde-derived reader in
/// a release build (1.5 GB at 100 000 levels). It is reserved, not
/// committed, until used.
const PARSER_STACK: usize = 4 << 30;

/// The largest model file that is read. Reason: a model is read whole and
/// parsed into nodes, and a file dense with primitives takes about 40 times
/// its size in memory (2 GB for 50 MB of `translate([x, y, z]) sphere(r);`
/// lines), so this keeps the worst case near 10 GB; a file that is no model
/// at all (a disk image, `/dev/zero`) is refused before it is read.
pub const MAX_MODEL_BYTES: u64 = 256 << 20;

/// The model formats, by file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `.ron`: the raycsg DSL.
    Ron,
    /// `.scad` or `.csg`: the CSG subset of OpenSCAD.
    Scad,
}

impl Format {
    /// The format of a file, from its extension.
    ///
    /// # Errors
    /// If the extension is not `.ron`, `.scad` or `.csg`.
    pub fn of(path: &Path) -> Result<Self> {
        match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("ron") => Ok(Self::Ron),
            Some("scad" | "csg") => Ok(Self::Scad),
            _ => Err(Error::Usage(format!(
                "{}: unknown model format: expected a .ron, .scad or .csg file",
                path.display()
            ))),
        }
    }
}

/// Parses model text of a given format; `name` is used in messages.
///
/// # Errors
/// Any parse or validation error, with its position.
pub fn parse_model(name: &str, text: &str, format: Format) -> Result<Model> {
    parse_scene(name, text, format).map(|d| d.union_model())
}

/// Parses a scene of a given format: a RON scene, or a bare solid (RON or
/// OpenSCAD) with every default. `name` is used in messages, and relative
/// texture paths are read from its folder.
///
/// # Errors
/// Any parse or validation error, with its position.
pub fn parse_scene(name: &str, text: &str, format: Format) -> Result<SceneDesc> {
    let name = name.to_owned();
    let text = text.to_owned();
    on_parser_stack(move || match format {
        Format::Ron => parse_ron_scene(&name, &text),
        Format::Scad => parse_scad(&name, &text).map(SceneDesc::from_model),
    })
}

/// Runs `parse` on a thread with the parser's stack ([`PARSER_STACK`]).
fn on_parser_stack<T: Send + 'static>(parse: impl FnOnce() -> Result<T> + Send + 'static) -> Result<T> {
    match std::thread::Builder::new().stack_size(PARSER_STACK).spawn(parse) {
        Ok(handle) => handle.join().unwrap_or_else(|_| Err(Error::Usage("the model parser failed".into()))),
        Err(e) => Err(Error::Usage(format!("cannot start the model parser: {e}"))),
    }
}

/// Gives an error about a primitive of a RON file its line and column.
///
/// The RON reader keeps no positions past parsing, so an error found
/// when the solid is compiled (a composed transform that is singular, a
/// coordinate beyond the kernel's range, a primitive too small for the
/// model) knows only the primitive's ordinal. This reads the file named in
/// the error again and parses it up to that primitive. Any other error,
/// or one whose file can no longer be read, is returned as it is (its
/// message names the primitive).
#[must_use]
pub fn place(e: Error) -> Error {
    let Error::At { file, pos, message } = e else { return e };
    let path = Path::new(&file);
    let placed = (pos.ron_leaf > 0 && matches!(Format::of(path), Ok(Format::Ron)))
        .then(|| read_text(path, MAX_MODEL_BYTES, "model").ok())
        .flatten()
        .and_then(|text| {
            let name = file.clone();
            on_parser_stack(move || Ok(place_leaf(&name, &text, pos.ron_leaf - 1))).ok().flatten()
        });
    Error::At { file, pos: placed.unwrap_or(pos), message }
}

/// Reads and parses a model file.
///
/// # Errors
/// If the file cannot be read, has an unknown extension, or does not parse.
pub fn load_model(path: &Path) -> Result<Model> {
    let format = Format::of(path)?;
    let text = read_text(path, MAX_MODEL_BYTES, "model")?;
    parse_model(&path.display().to_string(), &text, format)
}

/// Reads and parses a scene file (see [`parse_scene`]).
///
/// # Errors
/// If the file cannot be read, has an unknown extension, or does not parse.
pub fn load_scene(path: &Path) -> Result<SceneDesc> {
    let format = Format::of(path)?;
    let text = read_text(path, MAX_MODEL_BYTES, "model")?;
    parse_scene(&path.display().to_string(), &text, format)
}

/// Reads, parses and compiles a model file.
///
/// # Errors
/// As [`load_model`], and if the model does not compile.
pub fn load_solid(path: &Path) -> Result<Solid> {
    Solid::build(&load_model(path)?)
}

/// Reads a file of at most `max_bytes`, refusing a longer one before
/// reading it; `what` names the kind of file in the message.
///
/// # Errors
/// If the file cannot be read or is longer than `max_bytes`.
pub fn read_bounded(path: &Path, max_bytes: u64, what: &str) -> Result<Vec<u8>> {
    let io = |source| Error::Io { path: path.to_owned(), source };
    let file = std::fs::File::open(path).map_err(io)?;
    let too_long = |found: &str| {
        Error::at(
            &path.display().to_string(),
            SourcePos::default(),
            format!(
                "expected a {what} file of at most {max_bytes} bytes ({} MiB), found {found}",
                max_bytes >> 20
            ),
        )
    };
    let len = file.metadata().map_err(io)?.len();
    if len > max_bytes {
        return Err(too_long(&format!("{len} bytes")));
    }
    let mut bytes = Vec::new();
    // One byte past the limit tells a file at the limit from a longer one,
    // also for files whose size is not known in advance (a pipe, a device).
    file.take(max_bytes + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_long("more"));
    }
    Ok(bytes)
}

/// Reads a UTF-8 text file of at most `max_bytes` (see [`read_bounded`]).
///
/// # Errors
/// As [`read_bounded`], and at the first byte that is not UTF-8.
pub fn read_text(path: &Path, max_bytes: u64, what: &str) -> Result<String> {
    String::from_utf8(read_bounded(path, max_bytes, what)?).map_err(|e| {
        let bytes = e.as_bytes();
        let valid = e.utf8_error().valid_up_to();
        let before = std::str::from_utf8(&bytes[..valid]).unwrap_or_default();
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let pos = SourcePos::new(line as u32, before[line_start..].chars().count() as u32 + 1);
        Error::at(
            &path.display().to_string(),
            pos,
            format!("expected UTF-8 text, found the byte 0x{:02x}", bytes[valid]),
        )
    })
}
