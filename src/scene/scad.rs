//! A reader for the CSG subset of OpenSCAD, in its written form (`.scad`)
//! and in OpenSCAD's flattened export (`.csg`).
//!
//! The subset:
//!
//! * primitives `sphere`, `cube` and `cylinder`, with OpenSCAD's arguments
//!   and defaults (`d` overrides `r`; `r1`/`r2` default to `r`, `d1`/`d2`
//!   override them);
//! * meshes: `polyhedron(points, faces)` (faces of any number of points,
//!   triangulated in their planes) and `import("part.stl")` of an STL, OFF
//!   or OBJ file, relative to the `.scad` file; either must be closed and
//!   manifold (see [`crate::mesh`]);
//! * the torus idiom `rotate_extrude() translate([R, 0]) circle(r);` (or
//!   `translate([R, 0, 0])`, OpenSCAD's `.csg` form with `multmatrix`,
//!   `circle(r = ..)`, `circle(d = ..)`, braces around a body,
//!   `angle = 360`), read as an exact torus about z; any
//!   other `rotate_extrude` is an error;
//! * booleans `union`, `difference`, `intersection`, and `group`, `render`
//!   and `color`, which are unions (`color` also records its colour);
//! * transforms `translate`, `rotate`, `scale`, `mirror` and `multmatrix`;
//! * the modifiers `*` (disabled), `%` (background), both left out of the
//!   model, `#` (debug, kept) and `!` (the subtree becomes the whole model);
//! * constant expressions: numbers, booleans, strings, vectors, and `+ - * /`
//!   folded as the file is read;
//! * the special variables `$fn`, `$fa`, `$fs`, ...: assignments and
//!   arguments are accepted and ignored, since the solids are exact.
//!
//! Anything else (modules, functions, loops, variables, 2-D shapes,
//! extrusions, `hull`, ...) is an error at its line and column that names the
//! construct: a model is never silently read differently from OpenSCAD. So
//! are the values OpenSCAD only warns about before carrying on with a
//! default: a `cube` size of two numbers, a non-boolean `center`, a zero
//! rotation axis, a colour component outside `[0, 1]`, an unknown colour.
//!
//! Statements and expressions are both read with explicit stacks, not
//! recursion: statement nesting is limited only by memory, and expressions
//! to [`MAX_EXPR_DEPTH`] levels of brackets.
//!
//! ```
//! use raycsg::model::{BoolOp, NodeKind};
//! use raycsg::scene::scad::parse_scad;
//!
//! let model = parse_scad("logo.scad", "
//!     $fn = 64;
//!     difference() {
//!         cube(2, center = true);
//!         sphere(r = 1.3);
//!     }
//! ")?;
//! let root = &model.nodes[model.root.unwrap()];
//! let diff = &model.nodes[root.children[0]];
//! assert_eq!(diff.kind, NodeKind::Bool(BoolOp::Difference));
//! assert_eq!(diff.children.len(), 2);
//! # Ok::<(), raycsg::error::Error>(())
//! ```

use std::fmt;
use std::ops::RangeInclusive;

use glam::DVec3;

use crate::error::{Error, GeomError, SourcePos};
use crate::model::{BoolOp, MeshRef, Model, ModelNode, NodeKind, Primitive, Rgba};
use crate::transform;

/// The deepest nesting of brackets and parentheses within one expression.
pub const MAX_EXPR_DEPTH: usize = 256;

/// The tail of every "unsupported construct" message.
const SUBSET: &str = "only the CSG subset (sphere, cube, cylinder, polyhedron, import, the torus idiom `rotate_extrude() translate([R, 0]) circle(r)`, booleans, transforms, color) is supported";

/// OpenSCAD keywords and built-in modules outside the subset.
#[rustfmt::skip]
const UNSUPPORTED: &[&str] = &[
    "module", "function", "for", "intersection_for", "if", "else", "let", "each", "assert", "echo",
    "include", "use", "hull", "minkowski", "linear_extrude", "surface", "text", "square", "circle", "polygon", "offset", "projection", "resize",
    "children", "parent_module", "fill", "roof",
];

/// Reads OpenSCAD source `text` (`.scad` or `.csg`) into a [`Model`].
///
/// The model's root is a union, at the position of the first statement
/// (1:1 for an empty file), whose children are the top-level statements; or,
/// if a statement carries the `!` modifier, that statement alone. `file`
/// names the source in error messages and becomes [`Model::source`].
///
/// # Errors
/// A syntax error, a construct outside the subset, an argument of the wrong
/// name or type, or an invalid solid or transform (a zero size, a singular
/// matrix, ...), each at its line and column.
pub fn parse_scad(file: &str, text: &str) -> Result<Model, Error> {
    Parser::new(file, text).parse()
}

// ---------------------------------------------------------------------------
// Lexer

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Ident(String),
    Num(f64),
    Str(String),
    Sym(&'static str),
    Eof,
}

impl fmt::Display for Tok {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Ident(s) => write!(f, "`{s}`"),
            Self::Num(x) => write!(f, "`{x}`"),
            Self::Str(s) => write!(f, "`{s:?}`"),
            Self::Sym(s) => write!(f, "`{s}`"),
            Self::Eof => f.write_str("end of file"),
        }
    }
}

#[derive(Clone, Debug)]
struct Token {
    tok: Tok,
    pos: SourcePos,
}

impl Token {
    fn is(&self, sym: &str) -> bool {
        matches!(self.tok, Tok::Sym(s) if s == sym)
    }
}

/// Punctuation and operators; two-character ones first so they win.
const SYMBOLS: &[&str] = &[
    "<=", ">=", "==", "!=", "&&", "||", "(", ")", "[", "]", "{", "}", ",", ";", "=", "+", "-", "*", "/", "%",
    "#", "!", "<", ">", "?", ":", "^", ".",
];

/// Splits the source into tokens on demand, so that the first error in the
/// file is the one reported.
struct Lexer<'a> {
    file: &'a str,
    src: &'a str,
    at: usize,
    pos: SourcePos,
}

impl<'a> Lexer<'a> {
    fn new(file: &'a str, src: &'a str) -> Self {
        let src = src.strip_prefix('\u{feff}').unwrap_or(src);
        Self { file, src, at: 0, pos: SourcePos::new(1, 1) }
    }

    fn rest(&self) -> &'a str {
        self.src.get(self.at..).unwrap_or("")
    }

    fn peek(&self) -> Option<char> {
        self.rest().chars().next()
    }

    fn bump(&mut self) -> Option<char> {
        let c = self.peek()?;
        self.at += c.len_utf8();
        if c == '\n' {
            self.pos.line = self.pos.line.saturating_add(1);
            self.pos.col = 1;
        } else {
            self.pos.col = self.pos.col.saturating_add(1);
        }
        Some(c)
    }

    fn bump_while(&mut self, f: impl Fn(char) -> bool) {
        while self.peek().is_some_and(&f) {
            self.bump();
        }
    }

    fn err(&self, pos: SourcePos, msg: impl Into<String>) -> Error {
        Error::at(self.file, pos, msg)
    }

    fn skip_trivia(&mut self) -> Result<(), Error> {
        loop {
            let rest = self.rest();
            if rest.starts_with("//") {
                self.bump_while(|c| c != '\n');
            } else if rest.starts_with("/*") {
                let start = self.pos;
                self.bump();
                self.bump();
                while !self.rest().starts_with("*/") {
                    if self.bump().is_none() {
                        return Err(self.err(start, "unterminated comment: `/*` is never closed by `*/`"));
                    }
                }
                self.bump();
                self.bump();
            } else if self.peek().is_some_and(char::is_whitespace) {
                self.bump();
            } else {
                return Ok(());
            }
        }
    }

    fn next(&mut self) -> Result<Token, Error> {
        self.skip_trivia()?;
        let pos = self.pos;
        let rest = self.rest();
        let Some(c) = self.peek() else { return Ok(Token { tok: Tok::Eof, pos }) };
        let digit_follows = rest.chars().nth(1).is_some_and(|d| d.is_ascii_digit());
        let tok = if c.is_ascii_digit() || (c == '.' && digit_follows) {
            self.number(pos)?
        } else if c.is_ascii_alphabetic() || c == '_' || c == '$' {
            let start = self.at;
            self.bump();
            self.bump_while(|c| c.is_ascii_alphanumeric() || c == '_');
            Tok::Ident(self.src.get(start..self.at).unwrap_or("").to_owned())
        } else if c == '"' {
            self.string(pos)?
        } else if let Some(&sym) = SYMBOLS.iter().find(|s| rest.starts_with(**s)) {
            for _ in 0..sym.len() {
                self.bump();
            }
            Tok::Sym(sym)
        } else {
            return Err(self.err(pos, format!("unexpected character `{c}`")));
        };
        Ok(Token { tok, pos })
    }

    fn number(&mut self, pos: SourcePos) -> Result<Tok, Error> {
        let start = self.at;
        self.bump_while(|c| c.is_ascii_digit());
        if self.peek() == Some('.') {
            self.bump();
            self.bump_while(|c| c.is_ascii_digit());
        }
        let mut ok = true;
        if matches!(self.peek(), Some('e' | 'E')) {
            self.bump();
            if matches!(self.peek(), Some('+' | '-')) {
                self.bump();
            }
            ok = self.peek().is_some_and(|c| c.is_ascii_digit());
            self.bump_while(|c| c.is_ascii_digit());
        }
        let text = self.src.get(start..self.at).unwrap_or("");
        match text.parse::<f64>() {
            Ok(x) if ok && x.is_finite() => Ok(Tok::Num(x)),
            Ok(_) if ok => {
                Err(self.err(pos, format!("number `{text}` is not finite: it overflows a double")))
            }
            _ => Err(self.err(pos, format!("malformed number `{text}`"))),
        }
    }

    fn string(&mut self, pos: SourcePos) -> Result<Tok, Error> {
        self.bump();
        let mut s = String::new();
        loop {
            let at = self.pos;
            match self.bump() {
                None => return Err(self.err(pos, "unterminated string: `\"` is never closed")),
                Some('"') => return Ok(Tok::Str(s)),
                Some('\\') => s.push(match self.bump() {
                    Some('n') => '\n',
                    Some('t') => '\t',
                    Some('r') => '\r',
                    Some(c @ ('\\' | '"')) => c,
                    c => {
                        let c = c.map(String::from).unwrap_or_default();
                        return Err(self.err(at, format!("unsupported escape sequence `\\{c}` in string")));
                    }
                }),
                Some(c) => s.push(c),
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Values and constant folding

/// The value of a constant expression.
#[derive(Clone, Debug, PartialEq)]
enum Value {
    Num(f64),
    Bool(bool),
    Str(String),
    List(Vec<Value>),
}

impl Value {
    fn describe(&self) -> String {
        match self {
            Self::Num(_) => "a number".into(),
            Self::Bool(_) => "a boolean".into(),
            Self::Str(_) => "a string".into(),
            Self::List(v) => format!("a vector of length {}", v.len()),
        }
    }
}

/// A number as a message shows it: plainly where that is short, else with
/// an exponent (`1e308`, not 309 digits).
fn shown(x: f64) -> String {
    if x == 0.0 || (1e-6..1e16).contains(&x.abs()) { format!("{x}") } else { format!("{x:e}") }
}

/// `a op b` for `op` in `+ - * /`: numbers, vectors element-wise for `+ -`,
/// and a vector scaled by a number for `*` and `/`. Recursion is bounded by
/// the nesting of the operands, itself bounded by [`MAX_EXPR_DEPTH`].
fn arith(op: &str, a: Value, b: Value) -> Result<Value, String> {
    use Value::{List, Num};
    let map = |v: Vec<Value>, f: &dyn Fn(Value) -> Result<Value, String>| {
        v.into_iter().map(f).collect::<Result<_, _>>().map(List)
    };
    match (a, b) {
        (Num(x), Num(y)) => {
            let r = match op {
                "+" => x + y,
                "-" => x - y,
                "*" => x * y,
                _ => x / y,
            };
            if r.is_finite() {
                Ok(Num(r))
            } else {
                Err(format!("`{} {op} {}` is not a finite number", shown(x), shown(y)))
            }
        }
        (List(x), List(y)) if matches!(op, "+" | "-") => {
            if x.len() != y.len() {
                return Err(format!(
                    "cannot apply `{op}` to vectors of different lengths ({} and {})",
                    x.len(),
                    y.len()
                ));
            }
            x.into_iter().zip(y).map(|(a, b)| arith(op, a, b)).collect::<Result<_, _>>().map(List)
        }
        (Num(k), List(v)) if op == "*" => map(v, &|e| arith(op, Num(k), e)),
        (List(v), Num(k)) if matches!(op, "*" | "/") => map(v, &|e| arith(op, e, Num(k))),
        (a, b) => Err(format!("cannot apply `{op}` to {} and {}", a.describe(), b.describe())),
    }
}

/// A sign written before `value` (at `pos`), applied.
fn signed(
    file: &str,
    value: Value,
    pos: SourcePos,
    sign: Option<(f64, SourcePos)>,
) -> Result<(Value, SourcePos), Error> {
    let Some((k, at)) = sign else { return Ok((value, pos)) };
    match value {
        Value::Num(_) | Value::List(_) => {
            arith("*", Value::Num(k), value).map(|v| (v, at)).map_err(|m| Error::at(file, at, m))
        }
        _ => Err(Error::at(file, at, format!("cannot apply a sign to {}", value.describe()))),
    }
}

fn precedence(op: &str) -> u8 {
    if matches!(op, "*" | "/") { 2 } else { 1 }
}

/// One open bracket of an expression being read (or the whole expression),
/// with its operands and the operators between them not yet applied.
#[derive(Default)]
struct Level {
    /// The `(` or `[` that opened it, and where; `None` for the whole expression.
    open: Option<(&'static str, SourcePos)>,
    /// A sign written before the bracket.
    sign: Option<(f64, SourcePos)>,
    /// The finished elements of a vector.
    items: Vec<Value>,
    operands: Vec<(Value, SourcePos)>,
    ops: Vec<(&'static str, SourcePos)>,
}

impl Level {
    fn is(&self, bracket: &str) -> bool {
        self.open.is_some_and(|(b, _)| b == bracket)
    }

    /// Applies the pending operators of precedence `min` or higher.
    fn reduce(&mut self, min: u8, file: &str) -> Result<(), Error> {
        while let Some(&(op, pos)) = self.ops.last()
            && precedence(op) >= min
            && self.operands.len() >= 2
        {
            self.ops.pop();
            let (Some((b, _)), Some((a, start))) = (self.operands.pop(), self.operands.pop()) else { break };
            let value = arith(op, a, b).map_err(|m| Error::at(file, pos, m))?;
            self.operands.push((value, start));
        }
        Ok(())
    }

    /// Applies every pending operator and takes the result.
    fn value(&mut self, file: &str) -> Result<(Value, SourcePos), Error> {
        self.reduce(0, file)?;
        let pos = self.open.map_or(SourcePos::default(), |o| o.1);
        Ok(self.operands.pop().unwrap_or((Value::List(Vec::new()), pos)))
    }

    /// Ends this bracket: returns its value, signed, and makes the enclosing
    /// level current again.
    fn close(&mut self, outer: &mut Vec<Level>, file: &str) -> Result<(Value, SourcePos), Error> {
        let parent = outer.pop().unwrap_or_default();
        let mut inner = std::mem::replace(self, parent);
        let pos = inner.open.map_or(SourcePos::default(), |o| o.1);
        let value =
            if inner.is("[") { Value::List(std::mem::take(&mut inner.items)) } else { inner.value(file)?.0 };
        signed(file, value, pos, inner.sign)
    }
}

/// The numbers of a vector whose length is in `lens`, or `None`.
fn numbers(v: &Value, lens: RangeInclusive<usize>) -> Option<Vec<f64>> {
    let Value::List(items) = v else { return None };
    if !lens.contains(&items.len()) {
        return None;
    }
    items.iter().map(|x| if let Value::Num(n) = x { Some(*n) } else { None }).collect()
}

// ---------------------------------------------------------------------------
// Modules and their arguments

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Module {
    Sphere,
    Cube,
    Cylinder,
    Bool(BoolOp),
    Color,
    Translate,
    Rotate,
    Scale,
    Mirror,
    Multmatrix,
    Polyhedron,
    Import,
}

/// The modules of the subset: name, kind, parameters, and how many of the
/// parameters may be given by position.
type ModuleSpec = (&'static str, Module, &'static [&'static str], usize);

const MODULES: &[ModuleSpec] = &[
    ("sphere", Module::Sphere, &["r", "d"], 1),
    ("cube", Module::Cube, &["size", "center"], 2),
    ("cylinder", Module::Cylinder, &["h", "r1", "r2", "center", "r", "d", "d1", "d2"], 4),
    ("union", Module::Bool(BoolOp::Union), &[], 0),
    ("difference", Module::Bool(BoolOp::Difference), &[], 0),
    ("intersection", Module::Bool(BoolOp::Intersection), &[], 0),
    ("group", Module::Bool(BoolOp::Union), &[], 0),
    ("render", Module::Bool(BoolOp::Union), &["convexity"], 1),
    ("color", Module::Color, &["c", "alpha"], 2),
    ("translate", Module::Translate, &["v"], 1),
    ("rotate", Module::Rotate, &["a", "v"], 2),
    ("scale", Module::Scale, &["v"], 1),
    ("mirror", Module::Mirror, &["v"], 1),
    ("multmatrix", Module::Multmatrix, &["m"], 1),
    ("polyhedron", Module::Polyhedron, &["points", "faces", "convexity", "triangles"], 3),
    ("import", Module::Import, &["file", "convexity", "layer", "origin", "scale"], 2),
];

/// One argument as written: `name = value` or a positional `value`.
struct Arg {
    name: Option<(String, SourcePos)>,
    value: Value,
    pos: SourcePos,
}

/// Arguments matched to a module's parameters, with typed getters.
struct Bound<'a> {
    file: &'a str,
    module: &'static str,
    params: &'static [&'static str],
    vals: Vec<Option<(Value, SourcePos)>>,
}

impl<'a> Bound<'a> {
    /// Matches `args` to the parameters of `spec`. Special variables (`$fn`,
    /// ...) are accepted and ignored.
    fn new(file: &'a str, spec: &ModuleSpec, args: Vec<Arg>) -> Result<Self, Error> {
        let &(module, _, params, npos) = spec;
        Self::with(file, (module, params, npos), args)
    }

    /// As [`Bound::new`], for a module given by name, parameters and how
    /// many of them may be positional.
    fn with(
        file: &'a str,
        (module, params, npos): (&'static str, &'static [&'static str], usize),
        args: Vec<Arg>,
    ) -> Result<Self, Error> {
        let mut vals = vec![None; params.len()];
        let mut positional = 0;
        for arg in args {
            let fail = |pos, msg: String| Err(Error::at(file, pos, msg));
            let (i, at) = match &arg.name {
                Some((n, _)) if n.starts_with('$') => continue,
                Some((n, at)) => match params.iter().position(|p| p == n) {
                    Some(i) => (i, *at),
                    None if params.is_empty() => {
                        return fail(*at, format!("`{module}` takes no arguments, found `{n}`"));
                    }
                    None => {
                        let list = params.iter().map(|p| format!("`{p}`")).collect::<Vec<_>>().join(", ");
                        return fail(
                            *at,
                            format!("unknown argument `{n}` to `{module}`: expected one of {list}"),
                        );
                    }
                },
                None if positional < npos => {
                    positional += 1;
                    (positional - 1, arg.pos)
                }
                None => {
                    let msg = format!("too many positional arguments to `{module}`: it takes at most {npos}");
                    return fail(arg.pos, msg);
                }
            };
            if vals[i].is_some() {
                return fail(at, format!("argument `{}` of `{module}` is given twice", params[i]));
            }
            vals[i] = Some((arg.value, arg.pos));
        }
        Ok(Self { file, module, params, vals })
    }

    fn get(&self, name: &str) -> Option<&(Value, SourcePos)> {
        let i = self.params.iter().position(|p| *p == name)?;
        self.vals.get(i)?.as_ref()
    }

    fn bad(&self, name: &str, want: &str, (v, pos): &(Value, SourcePos)) -> Error {
        let msg = format!("argument `{name}` of `{}` must be {want}, found {}", self.module, v.describe());
        Error::at(self.file, *pos, msg)
    }

    fn num(&self, name: &str) -> Result<Option<f64>, Error> {
        match self.get(name) {
            None => Ok(None),
            Some((Value::Num(x), _)) => Ok(Some(*x)),
            Some(arg) => Err(self.bad(name, "a number", arg)),
        }
    }

    /// A diameter `d` halved, else a radius `r`.
    fn radius(&self, r: &str, d: &str) -> Result<Option<f64>, Error> {
        Ok(self.num(d)?.map(|d| d / 2.0).or(self.num(r)?))
    }

    fn flag(&self, name: &str) -> Result<bool, Error> {
        match self.get(name) {
            None => Ok(false),
            Some((Value::Bool(b), _)) => Ok(*b),
            Some(arg) => Err(self.bad(name, "`true` or `false`", arg)),
        }
    }

    /// A vector of `min..=3` numbers, the missing ones set to `fill`; with
    /// `splat`, a single number stands for all three.
    fn vec3(&self, name: &str, min: usize, fill: f64, splat: bool) -> Result<Option<DVec3>, Error> {
        let Some(arg) = self.get(name) else { return Ok(None) };
        if let (Value::Num(x), true) = (&arg.0, splat) {
            return Ok(Some(DVec3::splat(*x)));
        }
        let Some(v) = numbers(&arg.0, min..=3) else {
            let len = ["1 to 3", "1 to 3", "2 or 3", "3"].get(min).unwrap_or(&"3");
            let want = format!("{}a vector of {len} numbers", if splat { "a number or " } else { "" });
            return Err(self.bad(name, &want, arg));
        };
        let mut out = [fill; 3];
        out.iter_mut().zip(v).for_each(|(o, x)| *o = x);
        Ok(Some(DVec3::from_array(out)))
    }

    /// `polyhedron(points, faces)`: points as vectors of 3 numbers, faces
    /// as vectors of point indices (`triangles`, the old name, is read as
    /// faces). Every face is placed at the `faces` argument.
    fn polyhedron(&self, pos: SourcePos) -> Result<crate::mesh::PolygonSoup, Error> {
        let Some(points) = self.get("points") else {
            return Err(Error::at(self.file, pos, "`polyhedron` needs `points`"));
        };
        let bad_points = || self.bad("points", "a vector of points, each a vector of 3 numbers", points);
        let Value::List(list) = &points.0 else { return Err(bad_points()) };
        let mut soup = crate::mesh::PolygonSoup::default();
        for p in list {
            let v = numbers(p, 3..=3).ok_or_else(bad_points)?;
            soup.vertices.push(DVec3::new(v[0], v[1], v[2]));
        }
        let Some(faces) = self.get("faces").or_else(|| self.get("triangles")) else {
            return Err(Error::at(self.file, points.1, "`polyhedron` needs `faces`"));
        };
        let want = "a vector of faces, each a vector of at least 3 point indices";
        let Value::List(list) = &faces.0 else { return Err(self.bad("faces", want, faces)) };
        if list.len() < 4 {
            let msg = format!("`polyhedron` needs at least 4 faces to enclose a solid, found {}", list.len());
            return Err(Error::at(self.file, faces.1, msg));
        }
        for (k, f) in list.iter().enumerate() {
            let Some(ix) = numbers(f, 3..=usize::MAX) else {
                let msg = format!(
                    "face {k} of `polyhedron` must be a vector of at least 3 point indices, found {}",
                    f.describe()
                );
                return Err(Error::at(self.file, faces.1, msg));
            };
            let mut indices = Vec::with_capacity(ix.len());
            for i in ix {
                if i.fract() != 0.0 || i < 0.0 || i >= soup.vertices.len() as f64 {
                    let msg = format!(
                        "face {k} of `polyhedron` refers to point {i}, but there are {} points (indices from 0)",
                        soup.vertices.len()
                    );
                    return Err(Error::at(self.file, faces.1, msg));
                }
                indices.push(i as u32);
            }
            soup.faces.push(crate::mesh::Face { indices, pos: faces.1 });
        }
        Ok(soup)
    }

    /// `m`: 3 or 4 rows of 3 or 4 numbers, completed from the identity.
    fn matrix(&self, name: &str) -> Result<[[f64; 4]; 4], Error> {
        let mut rows =
            [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
        let Some(arg) = self.get(name) else { return Ok(rows) };
        let bad = || self.bad(name, "a 4x4 or 3x4 matrix given as a vector of rows", arg);
        let Value::List(given) = &arg.0 else { return Err(bad()) };
        if !(3..=4).contains(&given.len()) {
            return Err(bad());
        }
        for (row, value) in rows.iter_mut().zip(given) {
            let v = numbers(value, 3..=4).ok_or_else(bad)?;
            row.iter_mut().zip(v).for_each(|(o, x)| *o = x);
        }
        Ok(rows)
    }

    /// `color(c, alpha)`: a vector of 3 or 4 numbers in `[0, 1]`, or a name
    /// or `#rgb[a]` / `#rrggbb[aa]` string; `alpha` overrides the opacity.
    /// OpenSCAD's export writes an unset colour as `[-1, -1, -1, a]`.
    fn color(&self) -> Result<Option<Rgba>, Error> {
        let Some(c) = self.get("c") else { return Ok(None) };
        let rgba = match c {
            (Value::Str(s), pos) => named_color(s).ok_or_else(|| {
                let msg = format!("unknown colour `{s}`: expected an SVG colour name or `#rrggbb`");
                Error::at(self.file, *pos, msg)
            })?,
            _ => {
                let v = numbers(&c.0, 3..=4)
                    .ok_or_else(|| self.bad("c", "a colour name or a vector of 3 or 4 numbers", c))?;
                [v[0], v[1], v[2], v.get(3).copied().unwrap_or(1.0)]
            }
        };
        if rgba[..3] == [-1.0; 3] {
            return Ok(None);
        }
        // Each component with where it was written, for the range check.
        let mut rgba = rgba.map(|x| (x, c.1));
        if let Some(a) = self.num("alpha")? {
            rgba[3] = (a, self.get("alpha").map_or(c.1, |a| a.1));
        }
        if let Some(&(x, pos)) = rgba.iter().find(|(x, _)| !(0.0..=1.0).contains(x)) {
            return Err(Error::at(
                self.file,
                pos,
                format!("colour components must be between 0 and 1, found {x}"),
            ));
        }
        Ok(Some(rgba.map(|(x, _)| x)))
    }
}

/// An SVG/CSS colour name (case-insensitive), `transparent`, or a hex colour.
fn named_color(name: &str) -> Option<Rgba> {
    let name = name.to_ascii_lowercase();
    if let Some(hex) = name.strip_prefix('#') {
        let width = match hex.len() {
            3 | 4 => 1,
            6 | 8 => 2,
            _ => return None,
        };
        if !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
            return None;
        }
        let mut rgba = [1.0; 4];
        for (c, digits) in rgba.iter_mut().zip(hex.as_bytes().chunks(width)) {
            let v = u8::from_str_radix(std::str::from_utf8(digits).ok()?, 16).ok()?;
            *c = f64::from(if width == 1 { v * 17 } else { v }) / 255.0;
        }
        return Some(rgba);
    }
    if name == "transparent" {
        return Some([0.0; 4]);
    }
    let &(_, rgb) = COLOURS.iter().find(|(n, _)| *n == name)?;
    let channel = |shift: u32| f64::from((rgb >> shift) & 0xff) / 255.0;
    Some([channel(16), channel(8), channel(0), 1.0])
}

/// The SVG 1.1 / CSS colour names, as OpenSCAD accepts them.
#[rustfmt::skip]
const COLOURS: &[(&str, u32)] = &[
    ("aliceblue", 0xf0f8ff), ("antiquewhite", 0xfaebd7), ("aqua", 0x00ffff),
    ("aquamarine", 0x7fffd4), ("azure", 0xf0ffff), ("beige", 0xf5f5dc), ("bisque", 0xffe4c4),
    ("black", 0x000000), ("blanchedalmond", 0xffebcd), ("blue", 0x0000ff),
    ("blueviolet", 0x8a2be2), ("brown", 0xa52a2a), ("burlywood", 0xdeb887),
    ("cadetblue", 0x5f9ea0), ("chartreuse", 0x7fff00), ("chocolate", 0xd2691e),
    ("coral", 0xff7f50), ("cornflowerblue", 0x6495ed), ("cornsilk", 0xfff8dc),
    ("crimson", 0xdc143c), ("cyan", 0x00ffff), ("darkblue", 0x00008b), ("darkcyan", 0x008b8b),
    ("darkgoldenrod", 0xb8860b), ("darkgray", 0xa9a9a9), ("darkgreen", 0x006400),
    ("darkgrey", 0xa9a9a9), ("darkkhaki", 0xbdb76b), ("darkmagenta", 0x8b008b),
    ("darkolivegreen", 0x556b2f), ("darkorange", 0xff8c00), ("darkorchid", 0x9932cc),
    ("darkred", 0x8b0000), ("darksalmon", 0xe9967a), ("darkseagreen", 0x8fbc8f),
    ("darkslateblue", 0x483d8b), ("darkslategray", 0x2f4f4f), ("darkslategrey", 0x2f4f4f),
    ("darkturquoise", 0x00ced1), ("darkviolet", 0x9400d3), ("deeppink", 0xff1493),
    ("deepskyblue", 0x00bfff), ("dimgray", 0x696969), ("dimgrey", 0x696969),
    ("dodgerblue", 0x1e90ff), ("firebrick", 0xb22222), ("floralwhite", 0xfffaf0),
    ("forestgreen", 0x228b22), ("fuchsia", 0xff00ff), ("gainsboro", 0xdcdcdc),
    ("ghostwhite", 0xf8f8ff), ("gold", 0xffd700), ("goldenrod", 0xdaa520), ("gray", 0x808080),
    ("grey", 0x808080), ("green", 0x008000), ("greenyellow", 0xadff2f), ("honeydew", 0xf0fff0),
    ("hotpink", 0xff69b4), ("indianred", 0xcd5c5c), ("indigo", 0x4b0082), ("ivory", 0xfffff0),
    ("khaki", 0xf0e68c), ("lavender", 0xe6e6fa), ("lavenderblush", 0xfff0f5),
    ("lawngreen", 0x7cfc00), ("lemonchiffon", 0xfffacd), ("lightblue", 0xadd8e6),
    ("lightcoral", 0xf08080), ("lightcyan", 0xe0ffff), ("lightgoldenrodyellow", 0xfafad2),
    ("lightgray", 0xd3d3d3), ("lightgreen", 0x90ee90), ("lightgrey", 0xd3d3d3),
    ("lightpink", 0xffb6c1), ("lightsalmon", 0xffa07a), ("lightseagreen", 0x20b2aa),
    ("lightskyblue", 0x87cefa), ("lightslategray", 0x778899), ("lightslategrey", 0x778899),
    ("lightsteelblue", 0xb0c4de), ("lightyellow", 0xffffe0), ("lime", 0x00ff00),
    ("limegreen", 0x32cd32), ("linen", 0xfaf0e6), ("magenta", 0xff00ff), ("maroon", 0x800000),
    ("mediumaquamarine", 0x66cdaa), ("mediumblue", 0x0000cd), ("mediumorchid", 0xba55d3),
    ("mediumpurple", 0x9370db), ("mediumseagreen", 0x3cb371), ("mediumslateblue", 0x7b68ee),
    ("mediumspringgreen", 0x00fa9a), ("mediumturquoise", 0x48d1cc), ("mediumvioletred", 0xc71585),
    ("midnightblue", 0x191970), ("mintcream", 0xf5fffa), ("mistyrose", 0xffe4e1),
    ("moccasin", 0xffe4b5), ("navajowhite", 0xffdead), ("navy", 0x000080), ("oldlace", 0xfdf5e6),
    ("olive", 0x808000), ("olivedrab", 0x6b8e23), ("orange", 0xffa500), ("orangered", 0xff4500),
    ("orchid", 0xda70d6), ("palegoldenrod", 0xeee8aa), ("palegreen", 0x98fb98),
    ("paleturquoise", 0xafeeee), ("palevioletred", 0xdb7093), ("papayawhip", 0xffefd5),
    ("peachpuff", 0xffdab9), ("peru", 0xcd853f), ("pink", 0xffc0cb), ("plum", 0xdda0dd),
    ("powderblue", 0xb0e0e6), ("purple", 0x800080), ("rebeccapurple", 0x663399), ("red", 0xff0000),
    ("rosybrown", 0xbc8f8f), ("royalblue", 0x4169e1), ("saddlebrown", 0x8b4513),
    ("salmon", 0xfa8072), ("sandybrown", 0xf4a460), ("seagreen", 0x2e8b57), ("seashell", 0xfff5ee),
    ("sienna", 0xa0522d), ("silver", 0xc0c0c0), ("skyblue", 0x87ceeb), ("slateblue", 0x6a5acd),
    ("slategray", 0x708090), ("slategrey", 0x708090), ("snow", 0xfffafa),
    ("springgreen", 0x00ff7f), ("steelblue", 0x4682b4), ("tan", 0xd2b48c), ("teal", 0x008080),
    ("thistle", 0xd8bfd8), ("tomato", 0xff6347), ("turquoise", 0x40e0d0), ("violet", 0xee82ee),
    ("wheat", 0xf5deb3), ("white", 0xffffff), ("whitesmoke", 0xf5f5f5), ("yellow", 0xffff00),
    ("yellowgreen", 0x9acd32),
];

/// The node a module call makes, before its children.
fn build(file: &str, spec: &ModuleSpec, pos: SourcePos, b: &Bound) -> Result<ModelNode, Error> {
    let geom = |e: GeomError| Error::at(file, pos, e.0);
    let leaf =
        |p: Result<Primitive, GeomError>| Ok(ModelNode::new(NodeKind::Primitive(p.map_err(geom)?), pos));
    let mut node = ModelNode::new(NodeKind::Bool(BoolOp::Union), pos);
    let local = match spec.1 {
        Module::Sphere => return leaf(Primitive::sphere(b.radius("r", "d")?.unwrap_or(1.0))),
        Module::Cube => {
            let size = b.vec3("size", 3, 1.0, true)?.unwrap_or(DVec3::ONE);
            return leaf(Primitive::cuboid(size, b.flag("center")?));
        }
        Module::Cylinder => {
            let h = b.num("h")?.unwrap_or(1.0);
            let r = b.radius("r", "d")?.unwrap_or(1.0);
            let (r1, r2) = (b.radius("r1", "d1")?.unwrap_or(r), b.radius("r2", "d2")?.unwrap_or(r));
            return leaf(Primitive::cone(h, r1, r2, b.flag("center")?));
        }
        Module::Bool(op) => {
            node.kind = NodeKind::Bool(op);
            return Ok(node);
        }
        Module::Color => {
            node.color = b.color()?;
            return Ok(node);
        }
        Module::Translate => transform::translate(b.vec3("v", 2, 0.0, false)?.unwrap_or(DVec3::ZERO)),
        Module::Rotate => {
            let axis = b.vec3("v", 2, 0.0, false)?;
            match (b.get("a"), axis) {
                (Some((Value::Num(deg), _)), Some(axis)) => transform::rotate_axis(*deg, axis),
                (Some((Value::Num(deg), _)), None) => transform::rotate_xyz(DVec3::new(0.0, 0.0, *deg)),
                _ => transform::rotate_xyz(b.vec3("a", 1, 0.0, false)?.unwrap_or(DVec3::ZERO)),
            }
        }
        Module::Scale => transform::scale(b.vec3("v", 2, 1.0, true)?.unwrap_or(DVec3::ONE)),
        Module::Mirror => transform::mirror(b.vec3("v", 2, 0.0, false)?.unwrap_or(DVec3::X)),
        Module::Multmatrix => transform::from_rows(b.matrix("m")?),
        Module::Polyhedron => {
            let soup = b.polyhedron(pos)?;
            let mesh = crate::mesh::from_soup(&soup, false, file)?;
            return leaf(Ok(Primitive::Mesh(MeshRef(std::sync::Arc::new(mesh)))));
        }
        Module::Import => {
            let Some((Value::Str(name), at)) = b.get("file") else {
                let msg = "`import` needs the name of a mesh file (.stl, .off or .obj) as `file`";
                return Err(Error::at(file, pos, msg));
            };
            for unsupported in ["layer", "origin", "scale"] {
                if let Some((_, p)) = b.get(unsupported) {
                    let msg =
                        format!("argument `{unsupported}` of `import` is for 2-D files, which are not read");
                    return Err(Error::at(file, *p, msg));
                }
            }
            let base = std::path::Path::new(file).parent().unwrap_or(std::path::Path::new(""));
            let mesh = crate::mesh::load_file(&base.join(name), false)
                .map_err(|e| Error::at(file, *at, format!("cannot import `{name}`: {e}")))?;
            return leaf(Ok(Primitive::Mesh(MeshRef(std::sync::Arc::new(mesh)))));
        }
    };
    node.parent_from_local = local.map_err(geom)?;
    Ok(node)
}

// ---------------------------------------------------------------------------
// Parser

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    /// The file: ends at end of file.
    Top,
    /// `op() { ... }`: ends at `}`.
    Block,
    /// A bare `{ ... }`, whose statements belong to the enclosing node.
    Flat,
    /// `op() child`: ends when its one child statement does.
    Single,
}

/// A node whose children are being read.
#[derive(Clone, Copy, Debug)]
struct Frame {
    node: usize,
    mode: Mode,
    /// The `{` of a block, for messages.
    open: SourcePos,
    name: &'static str,
    /// Modifier `*` or `%`: drop the subtree when it ends.
    skip: bool,
    /// This frame or an ancestor is dropped.
    hidden: bool,
    /// Modifier `!`.
    solo: bool,
}

impl Frame {
    fn new(node: usize, mode: Mode, open: SourcePos, name: &'static str) -> Self {
        Self { node, mode, open, name, skip: false, hidden: false, solo: false }
    }
}

struct Parser<'a> {
    file: &'a str,
    lex: Lexer<'a>,
    /// Tokens read ahead and put back, the next one last.
    ahead: Vec<Token>,
    model: Model,
    stack: Vec<Frame>,
    /// The node range `start..end` of the subtree marked `!`, if any.
    solo: Option<(usize, usize)>,
}

impl<'a> Parser<'a> {
    fn new(file: &'a str, text: &'a str) -> Self {
        let lex = Lexer::new(file, text);
        Self { file, lex, ahead: Vec::new(), model: Model::new(file), stack: Vec::new(), solo: None }
    }

    fn err(&self, pos: SourcePos, msg: impl Into<String>) -> Error {
        Error::at(self.file, pos, msg)
    }

    fn next(&mut self) -> Result<Token, Error> {
        match self.ahead.pop() {
            Some(t) => Ok(t),
            None => self.lex.next(),
        }
    }

    fn peek(&mut self) -> Result<Token, Error> {
        let t = self.next()?;
        self.ahead.push(t.clone());
        Ok(t)
    }

    /// Consumes the next token if it is `sym`.
    fn eat(&mut self, sym: &str) -> Result<bool, Error> {
        let t = self.next()?;
        let found = t.is(sym);
        if !found {
            self.ahead.push(t);
        }
        Ok(found)
    }

    fn expect(&mut self, sym: &str, context: &str) -> Result<Token, Error> {
        let t = self.next()?;
        if t.is(sym) {
            Ok(t)
        } else {
            Err(self.err(t.pos, format!("expected `{sym}` {context}, found {}", t.tok)))
        }
    }

    fn parse(mut self) -> Result<Model, Error> {
        let first = self.peek()?;
        let pos = if first.tok == Tok::Eof { SourcePos::new(1, 1) } else { first.pos };
        let root = self.model.push(ModelNode::new(NodeKind::Bool(BoolOp::Union), pos));
        self.model.root = Some(root);
        self.stack.push(Frame::new(root, Mode::Top, pos, ""));
        while let Some(&frame) = self.stack.last() {
            let t = self.next()?;
            match t.tok {
                Tok::Eof if frame.mode == Mode::Top => break,
                Tok::Eof => {
                    let msg = format!("expected `}}` to close the `{{` at {}, found end of file", frame.open);
                    return Err(self.err(t.pos, msg));
                }
                Tok::Sym("}") if matches!(frame.mode, Mode::Block | Mode::Flat) => {
                    self.stack.pop();
                    if frame.mode == Mode::Block {
                        self.finish(frame);
                    }
                }
                Tok::Sym(";") if frame.mode != Mode::Single => {}
                Tok::Sym("{") if frame.mode != Mode::Single => {
                    // A bare block adds its statements to the enclosing node.
                    self.stack.push(Frame {
                        hidden: frame.hidden,
                        ..Frame::new(frame.node, Mode::Flat, t.pos, frame.name)
                    });
                }
                _ => self.statement(t, frame)?,
            }
        }
        Ok(self.into_model())
    }

    /// Attaches a finished node to its parent (or drops it if disabled), and
    /// finishes the parents that were waiting for this single child.
    fn finish(&mut self, mut f: Frame) {
        loop {
            if f.skip {
                self.model.nodes.truncate(f.node);
            } else {
                // The first `!` in the file wins: an earlier start is an ancestor.
                if f.solo && !f.hidden && self.solo.is_none_or(|(start, _)| f.node < start) {
                    self.solo = Some((f.node, self.model.nodes.len()));
                }
                if let Some(parent) = self.stack.last() {
                    self.model.add_child(parent.node, f.node);
                }
            }
            if !self.stack.last().is_some_and(|p| p.mode == Mode::Single) {
                return;
            }
            match self.stack.pop() {
                Some(p) => f = p,
                None => return,
            }
        }
    }

    /// A statement starting with `first` (a modifier or a name) in `parent`.
    fn statement(&mut self, first: Token, parent: Frame) -> Result<(), Error> {
        let (mut t, mut skip, mut solo, mut modified) = (first, false, false, false);
        while let Tok::Sym(m @ ("*" | "%" | "#" | "!")) = t.tok {
            skip |= m != "#" && m != "!";
            solo |= m == "!";
            modified = true;
            t = self.next()?;
        }
        let Tok::Ident(name) = &t.tok else {
            let want = if modified { "a module after the modifier" } else { "a statement" };
            return Err(self.err(t.pos, format!("expected {want}, found {}", t.tok)));
        };
        let pos = t.pos;
        if UNSUPPORTED.contains(&name.as_str()) {
            return Err(self.err(pos, format!("unsupported OpenSCAD construct `{name}`: {SUBSET}")));
        }
        if name == "rotate_extrude" && !self.peek()?.is("=") {
            return self.torus(pos, skip, solo, parent);
        }
        if self.eat("=")? {
            if !name.starts_with('$') {
                return Err(self.err(pos, format!("variables are not supported (assignment to `{name}`)")));
            }
            if modified || parent.mode == Mode::Single {
                return Err(self.err(pos, format!("expected a module, found an assignment to `{name}`")));
            }
            self.expr()?;
            self.expect(";", &format!("after the assignment to `{name}`"))?;
            return Ok(());
        }
        let Some(spec) = MODULES.iter().find(|m| m.0 == name) else {
            let next = self.peek()?;
            if !next.is("(") {
                return Err(
                    self.err(next.pos, format!("expected `(` or `=` after `{name}`, found {}", next.tok))
                );
            }
            let msg = format!("unsupported OpenSCAD construct `{name}` (a user-defined module?): {SUBSET}");
            return Err(self.err(pos, msg));
        };
        if let Some(ModelNode { kind: NodeKind::Primitive(_), .. }) = self.model.nodes.get(parent.node) {
            return Err(self.err(pos, format!("`{}` cannot have children, found `{name}`", parent.name)));
        }
        self.expect("(", &format!("after `{name}`"))?;
        let args = self.args(spec.0)?;
        let bound = Bound::new(self.file, spec, args)?;
        let node = build(self.file, spec, pos, &bound)?;
        let node = self.model.push(node);
        let hidden = skip || parent.hidden;
        let mut f = Frame { skip, hidden, solo, ..Frame::new(node, Mode::Single, pos, spec.0) };
        let next = self.next()?;
        match &next.tok {
            Tok::Sym(";") => self.finish(f),
            Tok::Sym("{") => {
                f.mode = Mode::Block;
                f.open = next.pos;
                self.stack.push(f);
            }
            Tok::Ident(_) | Tok::Sym("*" | "%" | "#" | "!") => {
                self.ahead.push(next);
                self.stack.push(f);
            }
            other => {
                let msg = format!("expected `;` or `{{` after `{}(...)`, found {other}", spec.0);
                return Err(self.err(next.pos, msg));
            }
        }
        Ok(())
    }

    /// `rotate_extrude() translate([R, 0]) circle(r);` (also with
    /// `translate([R, 0, 0])` or a `multmatrix` moving along x only, as
    /// OpenSCAD's `.csg` export writes it, `circle(r = ..)` or `circle(d = ..)`, braces
    /// around either body, `angle = 360`, `convexity` and special variables
    /// such as `$fn`, which are ignored): OpenSCAD's idiom for a torus, read
    /// as an exact torus of major radius `|R|`. Any other body is refused.
    fn torus(&mut self, pos: SourcePos, skip: bool, solo: bool, parent: Frame) -> Result<(), Error> {
        const EXTRUDE: (&str, &[&str], usize) = ("rotate_extrude", &["angle", "convexity"], 0);
        const TRANSLATE: (&str, &[&str], usize) = ("translate", &["v"], 1);
        const CIRCLE: (&str, &[&str], usize) = ("circle", &["r", "d"], 1);
        const MULTMATRIX: (&str, &[&str], usize) = ("multmatrix", &["m"], 1);
        if let Some(ModelNode { kind: NodeKind::Primitive(_), .. }) = self.model.nodes.get(parent.node) {
            return Err(
                self.err(pos, format!("`{}` cannot have children, found `rotate_extrude`", parent.name))
            );
        }
        let idiom = "only the torus idiom `rotate_extrude() translate([R, 0]) circle(r);` is read";
        let unsupported = |p: &Self, t: &Token| {
            let msg = format!("unsupported OpenSCAD construct `rotate_extrude` of {}: {idiom}", t.tok);
            p.err(t.pos, msg)
        };
        if !self.eat("(")? {
            return Err(self.err(pos, format!("unsupported OpenSCAD construct `rotate_extrude`: {idiom}")));
        }
        let args = self.args("rotate_extrude")?;
        let b = Bound::with(self.file, EXTRUDE, args)?;
        if let Some(angle) = b.num("angle")?
            && angle != 360.0
        {
            let at = b.get("angle").map_or(pos, |a| a.1);
            return Err(
                self.err(at, format!("`rotate_extrude` of a partial turn (angle = {angle}): {idiom}"))
            );
        }
        let mut braces = 0;
        let mut module = |p: &mut Self, names: &[&str]| -> Result<Token, Error> {
            let mut t = p.next()?;
            while t.is("{") {
                braces += 1;
                t = p.next()?;
            }
            match &t.tok {
                Tok::Ident(n) if names.contains(&n.as_str()) && p.peek()?.is("(") => {
                    p.next()?;
                    Ok(t)
                }
                _ => Err(unsupported(p, &t)),
            }
        };
        // `translate([R, 0])` as written, or `multmatrix` of a translation
        // along x as OpenSCAD's `.csg` export writes it.
        let shift = module(self, &["translate", "multmatrix"])?;
        let v = if shift.tok == Tok::Ident("multmatrix".into()) {
            let args = self.args("multmatrix")?;
            let m = Bound::with(self.file, MULTMATRIX, args)?.matrix("m")?;
            let mut rest = m;
            rest[0][3] = 0.0;
            let identity =
                [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
            if rest != identity {
                let msg = format!(
                    "`rotate_extrude` of a circle under a `multmatrix` that is not a move along x: {idiom}"
                );
                return Err(self.err(shift.pos, msg));
            }
            DVec3::new(m[0][3], 0.0, 0.0)
        } else {
            let args = self.args("translate")?;
            Bound::with(self.file, TRANSLATE, args)?.vec3("v", 2, 0.0, false)?.unwrap_or(DVec3::ZERO)
        };
        if v.y != 0.0 || v.z != 0.0 {
            let msg = format!(
                "`rotate_extrude` of a circle moved by [{}, {}, {}]: {idiom} (the circle moved along x only)",
                v.x, v.y, v.z
            );
            return Err(self.err(shift.pos, msg));
        }
        module(self, &["circle"])?;
        let args = self.args("circle")?;
        let r = Bound::with(self.file, CIRCLE, args)?.radius("r", "d")?.unwrap_or(1.0);
        self.expect(";", "after `circle(...)`")?;
        for _ in 0..braces {
            while self.eat(";")? {}
            self.expect("}", "to close the body of `rotate_extrude`")?;
        }
        let prim = Primitive::torus(v.x.abs(), r).map_err(|e| self.err(pos, e.0))?;
        let node = self.model.push(ModelNode::new(NodeKind::Primitive(prim), pos));
        let hidden = skip || parent.hidden;
        self.finish(Frame { skip, hidden, solo, ..Frame::new(node, Mode::Single, pos, "rotate_extrude") });
        Ok(())
    }

    /// The arguments after `module(`, through the closing `)`.
    fn args(&mut self, module: &str) -> Result<Vec<Arg>, Error> {
        let mut args = Vec::new();
        while !self.eat(")")? {
            let t = self.next()?;
            let name = match &t.tok {
                Tok::Ident(n) if self.eat("=")? => Some((n.clone(), t.pos)),
                _ => {
                    self.ahead.push(t);
                    None
                }
            };
            let (value, pos) = self.expr()?;
            args.push(Arg { name, value, pos });
            let t = self.next()?;
            if t.is(")") {
                break;
            }
            if !t.is(",") {
                let msg = format!("expected `,` or `)` in the arguments of `{module}(...)`, found {}", t.tok);
                return Err(self.err(t.pos, msg));
            }
        }
        Ok(args)
    }

    /// A constant expression, folded, with the position where it starts.
    ///
    /// Read iteratively, as operator precedence over a stack of open
    /// brackets, so that deep nesting costs heap, not stack.
    fn expr(&mut self) -> Result<(Value, SourcePos), Error> {
        let file = self.file;
        let mut cur = Level::default();
        let mut outer: Vec<Level> = Vec::new();
        let mut sign: Option<(f64, SourcePos)> = None;
        loop {
            // Expecting an operand: signs, then an atom or an opening bracket.
            let t = self.next()?;
            let mut operand = match t.tok {
                Tok::Sym(s @ ("+" | "-")) => {
                    let k = if s == "-" { -1.0 } else { 1.0 };
                    sign = Some(sign.map_or((k, t.pos), |(k0, at)| (k0 * k, at)));
                    continue;
                }
                Tok::Sym(open @ ("(" | "[")) => {
                    if outer.len() >= MAX_EXPR_DEPTH {
                        let msg = format!(
                            "expression nested too deeply: more than {MAX_EXPR_DEPTH} levels of brackets"
                        );
                        return Err(self.err(t.pos, msg));
                    }
                    let inner = Level { open: Some((open, t.pos)), sign: sign.take(), ..Level::default() };
                    outer.push(std::mem::replace(&mut cur, inner));
                    continue;
                }
                // `]` where an element could start: `[]` or a trailing comma.
                Tok::Sym("]") if cur.is("[") && cur.operands.is_empty() && sign.is_none() => {
                    cur.close(&mut outer, file)?
                }
                _ => {
                    let (value, pos) = self.atom(t)?;
                    signed(file, value, pos, sign.take())?
                }
            };
            // Expecting an operator, a separator or the end.
            loop {
                cur.operands.push(operand);
                let t = self.next()?;
                match t.tok {
                    Tok::Sym(op @ ("+" | "-" | "*" | "/")) => {
                        cur.reduce(precedence(op), file)?;
                        cur.ops.push((op, t.pos));
                        break;
                    }
                    Tok::Sym(",") if cur.is("[") => {
                        let item = cur.value(file)?.0;
                        cur.items.push(item);
                        break;
                    }
                    Tok::Sym("]") if cur.is("[") => {
                        let item = cur.value(file)?.0;
                        cur.items.push(item);
                        operand = cur.close(&mut outer, file)?;
                    }
                    Tok::Sym(")") if cur.is("(") => operand = cur.close(&mut outer, file)?,
                    Tok::Sym(":") if cur.is("[") => {
                        return Err(self.err(t.pos, "ranges (`[a : b]`) are not supported"));
                    }
                    Tok::Sym(
                        op @ ("%" | "^" | "<" | ">" | "<=" | ">=" | "==" | "!=" | "&&" | "||" | "?"),
                    ) => {
                        let msg = format!(
                            "operator `{op}` is not supported: only constant arithmetic with + - * / is"
                        );
                        return Err(self.err(t.pos, msg));
                    }
                    Tok::Sym(op @ ("[" | ".")) => {
                        return Err(self.err(t.pos, format!("indexing with `{op}` is not supported")));
                    }
                    _ => match cur.open {
                        None => {
                            self.ahead.push(t);
                            return cur.value(file);
                        }
                        Some(("[", at)) => {
                            let msg =
                                format!("expected `,` or `]` in the vector opened at {at}, found {}", t.tok);
                            return Err(self.err(t.pos, msg));
                        }
                        Some((_, at)) => {
                            let msg = format!("expected `)` to close the `(` at {at}, found {}", t.tok);
                            return Err(self.err(t.pos, msg));
                        }
                    },
                }
            }
        }
    }

    /// A number, string, `true` or `false`; any other name is an error.
    fn atom(&mut self, t: Token) -> Result<(Value, SourcePos), Error> {
        let value = match t.tok {
            Tok::Num(x) => Value::Num(x),
            Tok::Str(s) => Value::Str(s),
            Tok::Ident(n) => match n.as_str() {
                "true" => Value::Bool(true),
                "false" => Value::Bool(false),
                "undef" => return Err(self.err(t.pos, "`undef` is not supported")),
                "for" | "let" | "each" | "if" | "else" | "function" => {
                    return Err(self.err(t.pos, format!("unsupported OpenSCAD construct `{n}`: {SUBSET}")));
                }
                _ if self.eat("(")? => {
                    return Err(self.err(t.pos, format!("function calls are not supported (found `{n}`)")));
                }
                _ => return Err(self.err(t.pos, format!("variables are not supported (found `{n}`)"))),
            },
            Tok::Sym("!") => {
                let msg = "operator `!` is not supported: only constant arithmetic with + - * / is";
                return Err(self.err(t.pos, msg));
            }
            other => return Err(self.err(t.pos, format!("expected an expression, found {other}"))),
        };
        Ok((value, t.pos))
    }

    /// The finished model; with a `!` subtree, that subtree alone under the root.
    fn into_model(mut self) -> Model {
        if let Some((start, end)) = self.solo {
            let pos = self.model.nodes.first().map_or(SourcePos::new(1, 1), |n| n.pos);
            let mut root = ModelNode::new(NodeKind::Bool(BoolOp::Union), pos);
            root.children.push(1);
            let subtree = self.model.nodes.drain(start..end).map(|mut n| {
                n.children.iter_mut().for_each(|c| *c = *c - start + 1);
                n
            });
            self.model.nodes = std::iter::once(root).chain(subtree).collect();
            self.model.root = Some(0);
        }
        self.model
    }
}
