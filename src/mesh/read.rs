//! Readers for mesh files: STL (ASCII and binary), OFF and OBJ, each into a
//! [`PolygonSoup`].
//!
//! Readers check only what the format says: tokens, counts, index ranges and
//! finite coordinates. Every error names the file, the 1-based line and
//! character column of the offending token (binary STL names the byte
//! offset instead), what was expected and what was found. No reader panics
//! or preallocates more than [`MAX_PREALLOC`] items on the word of a count in
//! the file.
//!
//! STL stores each triangle with its own copies of its corners; the reader
//! welds corners whose f64 coordinates are bitwise identical (with `-0.0`
//! taken as `0.0`), so that neighbouring facets share vertex indices.
//!
//! ```
//! use raycsg::mesh::read::parse_obj;
//! let soup = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "tri.obj")?;
//! assert_eq!(soup.vertices.len(), 3);
//! assert_eq!(soup.faces[0].indices, vec![0, 1, 2]);
//! # Ok::<(), raycsg::error::Error>(())
//! ```

use std::collections::HashMap;
use std::path::Path;

use glam::DVec3;

use crate::error::{Error, SourcePos};
use crate::load::{read_bounded, read_text};
use crate::mesh::{Face, PolygonSoup};

/// The largest coordinate magnitude a mesh file may hold. Reason: the
/// triangulator and the checks after it take differences and cross
/// products of coordinates; below 1e300 a difference stays finite, and the
/// model's own, stricter size limit is applied when the solid is built.
pub const MAX_FILE_COORD: f64 = 1e300;

/// The most items reserved up front from a count read in a file. Reason: a
/// hostile or corrupt header can claim billions of items; beyond this the
/// vectors grow as items actually arrive.
pub const MAX_PREALLOC: usize = 1 << 16;

/// The largest mesh file that is read. Reason: a file is read whole and
/// takes about 6 times its size in memory once welded (290 MB for a 50 MB
/// binary STL of a million triangles), so this keeps the worst case near
/// 6 GB, at 20 million binary STL triangles.
pub const MAX_MESH_BYTES: u64 = 1 << 30;

/// Binary STL: the 80-byte header and the 4-byte triangle count.
const STL_HEADER_BYTES: u64 = 84;
/// Binary STL: normal, three corners (12 f32) and a 2-byte attribute.
const STL_TRIANGLE_BYTES: u64 = 50;
/// A byte-order mark, which some editors put at the start of a text file.
const BOM: char = '\u{feff}';

/// Reads the mesh file at `path`, choosing the format by its extension
/// (`.stl`, `.off`, `.obj`, in any case).
///
/// # Errors
///
/// [`Error::Usage`] for an unknown extension, [`Error::Io`] when the file
/// cannot be read, [`Error::At`] for malformed content.
pub fn read_mesh_file(path: &Path) -> Result<PolygonSoup, Error> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let source = path.display().to_string();
    match ext.as_deref() {
        Some("stl") => parse_stl(&read_bounded(path, MAX_MESH_BYTES, "mesh")?, &source),
        Some("off") => parse_off(&read_text(path, MAX_MESH_BYTES, "mesh")?, &source),
        Some("obj") => parse_obj(&read_text(path, MAX_MESH_BYTES, "mesh")?, &source),
        _ => {
            Err(Error::Usage(format!("{source}: unknown mesh file extension (supported: .stl, .off, .obj)")))
        }
    }
}

/// Parses an STL file, ASCII or binary.
///
/// The file is binary exactly when its length is `84 + 50 × count`, with
/// `count` the little-endian triangle count at byte 80; a binary file may
/// begin with `solid` like an ASCII one, so the length decides. Otherwise
/// the file must be ASCII STL, unless it does not begin with `solid` or has
/// NUL bytes in its first 512: then it is reported as a binary file whose
/// length does not match its count (truncated, or with trailing bytes).
/// Stored normals are ignored: orientation comes from the order of the
/// corners.
///
/// # Errors
///
/// [`Error::At`] for malformed or truncated content and non-finite
/// coordinates.
pub fn parse_stl(bytes: &[u8], source: &str) -> Result<PolygonSoup, Error> {
    let claimed = stl_binary_count(bytes);
    if let Some(count) = claimed
        && STL_HEADER_BYTES + STL_TRIANGLE_BYTES * u64::from(count) == bytes.len() as u64
    {
        return parse_stl_binary(bytes, count, source);
    }
    // A text file starts with `solid` and has no NUL bytes; a binary file
    // of the wrong length is reported as such, which says more than a text
    // error would.
    let looks_ascii =
        bytes.iter().take(512).all(|&b| b != 0) && first_word(bytes).eq_ignore_ascii_case("solid");
    match claimed {
        Some(count) if !looks_ascii => {
            let need = STL_HEADER_BYTES + STL_TRIANGLE_BYTES * u64::from(count);
            let have = bytes.len() as u64;
            let message = if have < need {
                let whole = (have - STL_HEADER_BYTES) / STL_TRIANGLE_BYTES;
                format!(
                    "binary STL truncated: the header promises {count} triangles ({need} bytes), \
                     the file ends at byte offset {have}, inside triangle {whole} \
                     (which starts at byte offset {})",
                    STL_HEADER_BYTES + whole * STL_TRIANGLE_BYTES
                )
            } else {
                format!(
                    "binary STL has {} bytes of trailing data: the header promises {count} \
                     triangles, which end at byte offset {need}",
                    have - need
                )
            };
            Err(Error::at(source, SourcePos::default(), message))
        }
        // Keywords and numbers are ASCII; a solid's name in another encoding
        // only turns into replacement characters.
        _ => parse_stl_ascii(&String::from_utf8_lossy(bytes), source),
    }
}

fn stl_binary_count(bytes: &[u8]) -> Option<u32> {
    let count = bytes.get(80..84)?;
    Some(u32::from_le_bytes([count[0], count[1], count[2], count[3]]))
}

fn first_word(bytes: &[u8]) -> &str {
    let text = match std::str::from_utf8(&bytes[..bytes.len().min(64)]) {
        Ok(t) => t,
        Err(e) => std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or(""),
    };
    text.trim_start_matches(BOM).split_whitespace().next().unwrap_or("")
}

fn parse_stl_binary(bytes: &[u8], count: u32, source: &str) -> Result<PolygonSoup, Error> {
    let mut welder = Welder::with_capacity(count as usize);
    let mut faces = Vec::with_capacity((count as usize).min(MAX_PREALLOC));
    for (k, tri) in bytes[STL_HEADER_BYTES as usize..].chunks_exact(STL_TRIANGLE_BYTES as usize).enumerate() {
        let mut indices = Vec::with_capacity(3);
        for corner in 0..3 {
            let mut p = [0.0; 3];
            for (axis, c) in p.iter_mut().enumerate() {
                let at = 12 + 12 * corner + 4 * axis;
                *c = f64::from(f32::from_le_bytes([tri[at], tri[at + 1], tri[at + 2], tri[at + 3]]));
            }
            let p = DVec3::from_array(p);
            if !p.is_finite() {
                let offset = STL_HEADER_BYTES as usize + k * STL_TRIANGLE_BYTES as usize + 12 + 12 * corner;
                return Err(Error::at(
                    source,
                    SourcePos::default(),
                    format!(
                        "expected finite coordinates, found {p} in corner {corner} of triangle {k} \
                         at byte offset {offset}"
                    ),
                ));
            }
            indices.push(welder.index(p));
        }
        faces.push(Face { indices, pos: SourcePos::default() });
    }
    Ok(PolygonSoup { vertices: welder.vertices, faces })
}

fn parse_stl_ascii(text: &str, source: &str) -> Result<PolygonSoup, Error> {
    let text = text.strip_prefix(BOM).unwrap_or(text);
    let mut toks = Tokens::new(text, None);
    let mut welder = Welder::with_capacity(0);
    let mut faces = Vec::new();
    let mut solids = 0usize;
    loop {
        match toks.next() {
            None if solids > 0 => break,
            None => return Err(toks.expected_eof(source, "`solid`")),
            Some(t) if t.is("solid") => {
                toks.skip_line(t.pos.line);
                solids += 1;
            }
            Some(t) => return Err(t.expected(source, "`solid`")),
        }
        loop {
            let t = toks.require(source, "`facet` or `endsolid`")?;
            if t.is("endsolid") {
                toks.skip_line(t.pos.line);
                break;
            }
            if !t.is("facet") {
                return Err(t.expected(source, "`facet` or `endsolid`"));
            }
            let pos = t.pos;
            toks.keyword(source, "normal")?;
            for _ in 0..3 {
                // The stored normal is not used (any number, even NaN, will
                // do), but it must be there.
                let t = toks.require(source, "a normal component")?;
                if t.text.parse::<f64>().is_err() {
                    return Err(t.expected(source, "a normal component (a number)"));
                }
            }
            toks.keyword(source, "outer")?;
            toks.keyword(source, "loop")?;
            let mut indices = Vec::with_capacity(3);
            loop {
                let t = toks.require(source, "`vertex` or `endloop`")?;
                if t.is("endloop") {
                    if indices.len() < 3 {
                        return Err(t.expected(source, "at least 3 vertices before `endloop`"));
                    }
                    break;
                }
                if !t.is("vertex") {
                    return Err(t.expected(source, "`vertex` or `endloop`"));
                }
                let mut p = [0.0; 3];
                for c in &mut p {
                    *c = toks.coordinate(source)?;
                }
                indices.push(welder.index(DVec3::from_array(p)));
            }
            toks.keyword(source, "endfacet")?;
            faces.push(Face { indices, pos });
        }
    }
    Ok(PolygonSoup { vertices: welder.vertices, faces })
}

/// Parses an OFF file: a header (`OFF`, or a variant with `ST`, `C`, `N`
/// prefixes whose extra per-vertex values are ignored), the counts
/// `vertices faces [edges]`, one vertex per line, then one face per line as
/// `n i0 … i(n-1)` with 0-based indices and optional colour values after
/// them. `#` starts a comment.
///
/// # Errors
///
/// [`Error::At`] at the offending token for a missing header, bad counts,
/// bad or non-finite coordinates, faces with fewer than three indices and
/// indices out of range.
pub fn parse_off(text: &str, source: &str) -> Result<PolygonSoup, Error> {
    let text = text.strip_prefix(BOM).unwrap_or(text);
    let mut lines = text.lines().enumerate().map(|(i, l)| (line_no(i), l)).filter_map(|(n, l)| {
        let toks: Vec<Token<'_>> = line_tokens(n, l, Some('#')).collect();
        (!toks.is_empty()).then_some(toks)
    });
    let eof = end_pos(text);
    let at_eof = |what: &str| Error::at(source, eof, format!("expected {what}, found end of file"));

    let header = lines.next().ok_or_else(|| at_eof("the `OFF` header"))?;
    let kind = header[0];
    let rest = kind.text.strip_prefix("ST").unwrap_or(kind.text);
    let rest = rest.strip_prefix('C').unwrap_or(rest);
    let rest = rest.strip_prefix('N').unwrap_or(rest);
    if rest != "OFF" {
        let what = if kind.text.ends_with("OFF") {
            "the `OFF` header (the variants `4OFF` and `nOFF` are not supported)"
        } else {
            "the `OFF` header"
        };
        return Err(kind.expected(source, what));
    }
    let counts = if header.len() > 1 {
        header[1..].to_vec()
    } else {
        lines.next().ok_or_else(|| at_eof("the counts `vertices faces edges`"))?
    };
    if counts.len() < 2 {
        return Err(Error::at(
            source,
            counts[0].pos,
            format!("expected the counts `vertices faces edges`, found only `{}`", counts[0].text),
        ));
    }
    let nv = counts[0].count(source, "a vertex count")?;
    let nf = counts[1].count(source, "a face count")?;
    if let Some(ne) = counts.get(2) {
        ne.count(source, "an edge count")?;
    }

    let mut vertices = Vec::with_capacity(nv.min(MAX_PREALLOC));
    for k in 0..nv {
        let line = lines.next().ok_or_else(|| at_eof(&format!("vertex {k} of {nv}")))?;
        let mut p = [0.0; 3];
        for (axis, c) in p.iter_mut().enumerate() {
            let t = line.get(axis).ok_or_else(|| {
                let last = line[line.len() - 1];
                Error::at(
                    source,
                    last.end(),
                    format!("expected 3 coordinates for vertex {k}, found {}", line.len()),
                )
            })?;
            *c = t.coordinate(source)?;
        }
        vertices.push(DVec3::from_array(p));
    }

    let mut faces = Vec::with_capacity(nf.min(MAX_PREALLOC));
    for k in 0..nf {
        let line = lines.next().ok_or_else(|| at_eof(&format!("face {k} of {nf}")))?;
        let n = line[0].count(source, "the face's vertex count")?;
        if n < 3 {
            return Err(line[0].expected(source, "a face of at least 3 vertices"));
        }
        if line.len() - 1 < n {
            return Err(Error::at(
                source,
                line[line.len() - 1].end(),
                format!("expected {n} vertex indices for face {k}, found {}", line.len() - 1),
            ));
        }
        let mut indices = Vec::with_capacity(n);
        for t in &line[1..=n] {
            let i = t.count(source, "a vertex index")?;
            if i >= nv {
                return Err(Error::at(
                    source,
                    t.pos,
                    format!("vertex index {i} out of range: the file has {nv} vertices, numbered from 0"),
                ));
            }
            indices.push(i as u32);
        }
        faces.push(Face { indices, pos: line[0].pos });
    }
    Ok(PolygonSoup { vertices, faces })
}

/// Parses a Wavefront OBJ file: `v x y z [w]` vertices (divided by `w`) and
/// `f` faces whose corners are `i`, `i/t`, `i//n` or `i/t/n`, with 1-based
/// indices or negative ones counted back from the latest vertex. Other
/// statements (`vt`, `vn`, `o`, `g`, `s`, `usemtl`, `mtllib`, `l`, …) are
/// ignored. `#` starts a comment.
///
/// # Errors
///
/// [`Error::At`] at the offending token for bad or non-finite coordinates,
/// `w <= 0`, faces with fewer than three corners and indices that are 0 or
/// out of range.
pub fn parse_obj(text: &str, source: &str) -> Result<PolygonSoup, Error> {
    let text = text.strip_prefix(BOM).unwrap_or(text);
    let mut vertices = Vec::new();
    // Each face with the position of each corner's token, for the range
    // check at the end (positive indices may refer to later vertices).
    let mut faces: Vec<(Face, Vec<(i64, SourcePos)>)> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let toks: Vec<Token<'_>> = line_tokens(line_no(i), line, Some('#')).collect();
        let Some(head) = toks.first() else { continue };
        match head.text {
            "v" => {
                let nums = &toks[1..];
                if nums.len() < 3 {
                    let at = toks[toks.len() - 1].end();
                    return Err(Error::at(
                        source,
                        at,
                        format!("expected 3 coordinates after `v`, found {}", nums.len()),
                    ));
                }
                let mut p = DVec3::ZERO;
                for axis in 0..3 {
                    p[axis] = nums[axis].coordinate(source)?;
                }
                // Exactly four numbers: the fourth is the weight. Six or seven
                // are colours after the position, ignored.
                if nums.len() == 4 {
                    let w = nums[3].coordinate(source)?;
                    if !(w > 0.0) {
                        return Err(nums[3].expected(source, "a positive weight `w`"));
                    }
                    if w != 1.0 {
                        p /= w;
                        if !p.is_finite() || p.abs().max_element() > MAX_FILE_COORD {
                            return Err(nums[3].expected(
                                source,
                                &format!("a weight that keeps the point within ±{MAX_FILE_COORD:e}"),
                            ));
                        }
                    }
                }
                vertices.push(p);
            }
            "f" => {
                let corners = &toks[1..];
                if corners.len() < 3 {
                    return Err(Error::at(
                        source,
                        head.pos,
                        format!("expected a face of at least 3 vertex indices, found {}", corners.len()),
                    ));
                }
                let mut raw = Vec::with_capacity(corners.len());
                for c in corners {
                    let index = c.text.split('/').next().unwrap_or("");
                    let parts = c.text.split('/').count();
                    let i: i64 = match index.parse() {
                        Ok(i) if parts <= 3 => i,
                        _ => {
                            return Err(c.expected(
                                source,
                                "a vertex index (an integer, optionally followed by `/t`, `/t/n` or `//n`)",
                            ));
                        }
                    };
                    let resolved = if i > 0 {
                        i - 1
                    } else if i < 0 {
                        let r = vertices.len() as i64 + i;
                        if r < 0 {
                            return Err(Error::at(
                                source,
                                c.pos,
                                format!(
                                    "relative vertex index {i} out of range: only {} vertices precede it",
                                    vertices.len()
                                ),
                            ));
                        }
                        r
                    } else {
                        return Err(Error::at(
                            source,
                            c.pos,
                            "expected a nonzero vertex index (OBJ counts from 1, or back from -1), found 0",
                        ));
                    };
                    raw.push((resolved, c.pos));
                }
                faces.push((Face { indices: Vec::new(), pos: head.pos }, raw));
            }
            _ => {}
        }
    }
    let nv = vertices.len() as i64;
    let faces = faces
        .into_iter()
        .map(|(mut face, raw)| {
            for (i, pos) in raw {
                if i >= nv {
                    return Err(Error::at(
                        source,
                        pos,
                        format!("vertex index {} out of range: the file has {nv} vertices", i + 1),
                    ));
                }
                face.indices.push(i as u32);
            }
            Ok(face)
        })
        .collect::<Result<Vec<_>, Error>>()?;
    Ok(PolygonSoup { vertices, faces })
}

/// Welds points whose coordinates are bitwise identical, `-0.0` counting as
/// `0.0`, handing out one index per distinct point.
pub(crate) struct Welder {
    /// The distinct points, in order of first appearance.
    pub(crate) vertices: Vec<DVec3>,
    seen: HashMap<[u64; 3], u32>,
}

impl Welder {
    pub(crate) fn with_capacity(n: usize) -> Self {
        let n = n.min(MAX_PREALLOC);
        Self { vertices: Vec::with_capacity(n), seen: HashMap::with_capacity(n) }
    }

    /// The index of `p`, new if `p` was not seen before.
    pub(crate) fn index(&mut self, p: DVec3) -> u32 {
        let next = self.vertices.len() as u32;
        let id = *self.seen.entry(weld_key(p)).or_insert(next);
        if id == next {
            self.vertices.push(p);
        }
        id
    }
}

/// The bit pattern that identifies a point for welding. Adding `0.0` turns
/// `-0.0` into `0.0` and leaves every other value unchanged.
pub(crate) fn weld_key(p: DVec3) -> [u64; 3] {
    [(p.x + 0.0).to_bits(), (p.y + 0.0).to_bits(), (p.z + 0.0).to_bits()]
}

/// A whitespace-separated token and where it starts.
#[derive(Clone, Copy, Debug)]
struct Token<'a> {
    text: &'a str,
    pos: SourcePos,
}

impl Token<'_> {
    /// Case-insensitive keyword match.
    fn is(&self, keyword: &str) -> bool {
        self.text.eq_ignore_ascii_case(keyword)
    }

    /// The position just past the token.
    fn end(&self) -> SourcePos {
        SourcePos::new(self.pos.line, self.pos.col + self.text.chars().count() as u32)
    }

    fn expected(&self, source: &str, what: &str) -> Error {
        Error::at(source, self.pos, format!("expected {what}, found `{}`", self.text))
    }

    fn coordinate(&self, source: &str) -> Result<f64, Error> {
        match self.text.parse::<f64>() {
            Ok(x) if x.is_finite() && x.abs() <= MAX_FILE_COORD => Ok(x),
            Ok(_) => Err(self.expected(source, &format!("a finite coordinate within ±{MAX_FILE_COORD:e}"))),
            Err(_) => Err(self.expected(source, "a number")),
        }
    }

    /// A non-negative integer that fits in `u32` (counts and 0-based indices).
    fn count(&self, source: &str, what: &str) -> Result<usize, Error> {
        match self.text.parse::<u32>() {
            Ok(n) => Ok(n as usize),
            Err(_) => Err(self.expected(source, &format!("{what} (a non-negative integer below 2^32)"))),
        }
    }
}

fn line_no(index: usize) -> u32 {
    u32::try_from(index + 1).unwrap_or(u32::MAX)
}

/// The tokens of one line, up to a comment character.
fn line_tokens(line: u32, text: &str, comment: Option<char>) -> impl Iterator<Item = Token<'_>> {
    let text = match comment.and_then(|c| text.find(c)) {
        Some(cut) => &text[..cut],
        None => text,
    };
    let mut col = 0u32;
    let mut start: Option<(usize, u32)> = None;
    let mut out = Vec::new();
    for (i, ch) in text.char_indices() {
        col += 1;
        if ch.is_whitespace() {
            if let Some((s, c)) = start.take() {
                out.push(Token { text: &text[s..i], pos: SourcePos::new(line, c) });
            }
        } else if start.is_none() {
            start = Some((i, col));
        }
    }
    if let Some((s, c)) = start {
        out.push(Token { text: &text[s..], pos: SourcePos::new(line, c) });
    }
    out.into_iter()
}

/// The position just past the end of `text`.
fn end_pos(text: &str) -> SourcePos {
    let line = text.split('\n').count();
    let last = text.rsplit('\n').next().unwrap_or("");
    let last = last.strip_suffix('\r').unwrap_or(last);
    SourcePos::new(line_no(line - 1), last.chars().count() as u32 + 1)
}

/// The tokens of a whole text, line by line.
struct Tokens<'a> {
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    current: std::iter::Peekable<std::vec::IntoIter<Token<'a>>>,
    comment: Option<char>,
    eof: SourcePos,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str, comment: Option<char>) -> Self {
        Self {
            lines: text.lines().enumerate(),
            current: Vec::new().into_iter().peekable(),
            comment,
            eof: end_pos(text),
        }
    }

    fn next(&mut self) -> Option<Token<'a>> {
        loop {
            if let Some(t) = self.current.next() {
                return Some(t);
            }
            let (i, line) = self.lines.next()?;
            self.current =
                line_tokens(line_no(i), line, self.comment).collect::<Vec<_>>().into_iter().peekable();
        }
    }

    /// Drops the rest of line `line` (a name after `solid` or `endsolid`).
    fn skip_line(&mut self, line: u32) {
        while self.current.peek().is_some_and(|t| t.pos.line == line) {
            self.current.next();
        }
    }

    fn expected_eof(&self, source: &str, what: &str) -> Error {
        Error::at(source, self.eof, format!("expected {what}, found end of file"))
    }

    fn require(&mut self, source: &str, what: &str) -> Result<Token<'a>, Error> {
        self.next().ok_or_else(|| self.expected_eof(source, what))
    }

    fn keyword(&mut self, source: &str, keyword: &str) -> Result<(), Error> {
        let what = format!("`{keyword}`");
        let t = self.require(source, &what)?;
        if t.is(keyword) { Ok(()) } else { Err(t.expected(source, &what)) }
    }

    fn coordinate(&mut self, source: &str) -> Result<f64, Error> {
        self.require(source, "a coordinate")?.coordinate(source)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err_at(r: Result<PolygonSoup, Error>) -> (SourcePos, String) {
        match r {
            Err(Error::At { pos, message, .. }) => (pos, message),
            other => panic!("expected a located error, got {other:?}"),
        }
    }

    #[test]
    fn tokens_carry_character_columns() {
        let toks: Vec<_> = line_tokens(3, "  é ab\tc # x", Some('#')).collect();
        let got: Vec<_> = toks.iter().map(|t| (t.text, t.pos.col)).collect();
        assert_eq!(got, vec![("é", 3), ("ab", 5), ("c", 8)]);
    }

    #[test]
    fn end_position_is_past_the_last_character() {
        assert_eq!(end_pos(""), SourcePos::new(1, 1));
        assert_eq!(end_pos("ab\ncd"), SourcePos::new(2, 3));
        assert_eq!(end_pos("ab\n"), SourcePos::new(2, 1));
    }

    #[test]
    fn welder_joins_signed_zeros() {
        let mut w = Welder::with_capacity(4);
        let a = w.index(DVec3::new(0.0, 1.0, 2.0));
        let b = w.index(DVec3::new(-0.0, 1.0, 2.0));
        let c = w.index(DVec3::new(0.0, 1.0, 2.000_000_000_000_001));
        assert_eq!((a, b, c), (0, 0, 1));
    }

    #[test]
    fn stl_ascii_keywords_ignore_case_and_layout() {
        let text = "SOLID x\nFacet Normal 0 0 1 outer\n loop\nvertex 0 0 0 VERTEX 1 0 0\nvertex 0 1 0\n\
                    endloop endfacet\nendsolid x\n";
        let soup = parse_stl(text.as_bytes(), "t.stl").unwrap();
        assert_eq!(soup.vertices.len(), 3);
        assert_eq!(soup.faces[0].pos, SourcePos::new(2, 1));
    }

    #[test]
    fn empty_inputs_are_errors() {
        assert_eq!(err_at(parse_stl(b"", "e.stl")).0, SourcePos::new(1, 1));
        assert!(err_at(parse_off("", "e.off")).1.contains("`OFF` header"));
        // An OBJ without faces is a valid, empty soup; emptiness is caught later.
        assert_eq!(parse_obj("", "e.obj").unwrap(), PolygonSoup::default());
    }

    #[test]
    fn huge_counts_do_not_preallocate() {
        let (pos, message) = err_at(parse_off("OFF\n4000000000 1 0\n", "h.off"));
        assert_eq!(pos, SourcePos::new(3, 1));
        assert!(message.contains("vertex 0 of 4000000000"), "{message}");
    }
}
