//! Loading models from files, chosen by extension.
//!
//! Parsing runs on a thread with a large stack: the RON reader is a serde
//! deserializer, which recurses once per nesting level. Its depth is capped
//! ([`crate::scene::ron::MAX_DEPTH`]) and the stack is sized for the cap, so
//! a deep file gets an error, never a stack overflow. The OpenSCAD reader
//! and everything after parsing use explicit stacks.

use std::path::Path;

use crate::csg::Solid;
use crate::error::{Error, Result};
use crate::model::Model;
use crate::render::scene::SceneDesc;
use crate::scene::{ron::parse_ron_scene, scad::parse_scad};

/// The parser thread's stack: enough for [`crate::scene::ron::MAX_DEPTH`]
/// levels at about 15 KiB each, as measured for the serde-derived reader in
/// a release build (1.5 GB at 100 000 levels). It is reserved, not
/// committed, until used.
const PARSER_STACK: usize = 4 << 30;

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
    let worker = std::thread::Builder::new().stack_size(PARSER_STACK).spawn(move || match format {
        Format::Ron => parse_ron_scene(&name, &text),
        Format::Scad => parse_scad(&name, &text).map(SceneDesc::from_model),
    });
    match worker {
        Ok(handle) => handle.join().unwrap_or_else(|_| Err(Error::Usage("the model parser failed".into()))),
        Err(e) => Err(Error::Usage(format!("cannot start the model parser: {e}"))),
    }
}

/// Reads and parses a model file.
///
/// # Errors
/// If the file cannot be read, has an unknown extension, or does not parse.
pub fn load_model(path: &Path) -> Result<Model> {
    let format = Format::of(path)?;
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_owned(), source })?;
    parse_model(&path.display().to_string(), &text, format)
}

/// Reads and parses a scene file (see [`parse_scene`]).
///
/// # Errors
/// If the file cannot be read, has an unknown extension, or does not parse.
pub fn load_scene(path: &Path) -> Result<SceneDesc> {
    let format = Format::of(path)?;
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_owned(), source })?;
    parse_scene(&path.display().to_string(), &text, format)
}

/// Reads, parses and compiles a model file.
///
/// # Errors
/// As [`load_model`], and if the model does not compile.
pub fn load_solid(path: &Path) -> Result<Solid> {
    Solid::build(&load_model(path)?)
}
