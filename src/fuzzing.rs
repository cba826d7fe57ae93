//! The bodies of the fuzz targets, shared by the `fuzz/` crate and by the
//! corpus replay test, so that an ordinary `cargo test` runs every input the
//! fuzzer kept through exactly the code the fuzzer ran.
//!
//! Each function takes arbitrary bytes. Errors that the input deserves are
//! fine; a function panics only when an invariant of the kernel is broken:
//!
//! * [`scad`] and [`ron`]: the reader never panics nor overflows its stack;
//!   an error names the file and a line that exists (or line 0, "place
//!   unknown"); a model that loads is a well-formed tree, and a solid built
//!   from it gives regular spans (sorted, disjoint, no NaN) for a few rays.
//! * [`classify`]: the bytes draw a small CSG tree from a bounded domain of
//!   good numbers (sizes and offsets on a quarter grid, angles from a short
//!   list, non-singular scales), written both as OpenSCAD and as RON text,
//!   plus a few rays. Both texts must load; the two solids must agree; and
//!   along every ray the spans must be regular, agree with the reversed ray
//!   and with windowed evaluation, have entry normals facing the ray, and
//!   have midpoints that do not classify as `out`.

use std::fmt::Write as _;

use glam::DVec3;

use crate::csg::Solid;
use crate::error::Error;
use crate::load::{Format, parse_model};
use crate::model::{Model, NodeKind};
use crate::query::Class;
use crate::ray::Ray;
use crate::scene::scad::parse_scad;
use crate::span::SpanList;

/// The file name the targets give their inputs.
const SCAD_NAME: &str = "fuzz.scad";
/// The file name the RON target gives its inputs.
const RON_NAME: &str = "fuzz.ron";

/// Probes closer than this many ray tolerances to a span end are not
/// compared: near a tangency a rounding-level change of a surface moves the
/// ends by up to about the square root of it, far more than one tolerance.
const PROBE_MARGIN: f64 = 1e3;

/// Slack on the sign of `normal · dir` at span ends (normals are unit).
const NORMAL_SLACK: f64 = 1e-6;

/// The OpenSCAD reader on arbitrary bytes (invalid UTF-8 is skipped).
///
/// # Panics
/// If the reader panics, or breaks one of the invariants in the module docs.
pub fn scad(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    // On the calling thread: the reader claims to use no recursion.
    check_loaded(text, SCAD_NAME, parse_scad(SCAD_NAME, text));
}

/// The RON reader on arbitrary bytes (invalid UTF-8 is skipped), through
/// [`parse_model`] as the command line uses it.
///
/// # Panics
/// If the reader panics, or breaks one of the invariants in the module docs.
pub fn ron(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    check_loaded(text, RON_NAME, parse_model(RON_NAME, text, Format::Ron));
}

/// A small structured model and rays drawn from arbitrary bytes; see the
/// module docs for what is checked.
///
/// # Panics
/// If an invariant is broken.
pub fn classify(data: &[u8]) {
    let mut bytes = Bytes { data, at: 0 };
    let mut leaves = 0;
    let tree = gen_node(&mut bytes, 0, &mut leaves);
    let scad_text = tree.scad();
    let ron_text = tree.ron();
    let from_scad = load(SCAD_NAME, &scad_text, Format::Scad);
    let from_ron = load(RON_NAME, &ron_text, Format::Ron);
    let n_rays = 1 + bytes.u8() % 4;
    for _ in 0..n_rays {
        let ray = gen_ray(&mut bytes);
        let window = (bytes.pick(&[0.0, -1.0, 1.5, 3.0]), bytes.pick(&[0.5, 2.0, f64::INFINITY]));
        check_ray(&from_scad, &ray, window, &scad_text);
        check_ray(&from_ron, &ray, window, &ron_text);
        // The two readers must describe the same solid.
        let eps = from_scad.tolerance().for_ray(ray.origin).max(from_ron.tolerance().for_ray(ray.origin));
        let a = from_scad.spans(&ray, f64::NEG_INFINITY, f64::INFINITY);
        let b = from_ron.spans(&ray, f64::NEG_INFINITY, f64::INFINITY);
        if let Some(t) = disagreement(&a, &b, 1.0, f64::NEG_INFINITY, f64::INFINITY, PROBE_MARGIN * eps) {
            panic!(
                "the OpenSCAD and RON forms differ at t = {t} on {ray:?}\nscad: {a:?}\nron: {b:?}\n{scad_text}\n{ron_text}"
            );
        }
    }
}

/// Loads generated text, which must succeed.
fn load(name: &str, text: &str, format: Format) -> Solid {
    let model =
        parse_model(name, text, format).unwrap_or_else(|e| panic!("generated {name} fails: {e}\n{text}"));
    check_model(&model, text);
    Solid::build(&model).unwrap_or_else(|e| panic!("generated {name} does not build: {e}\n{text}"))
}

// ---------------------------------------------------------------------------
// Reader checks

fn check_loaded(text: &str, name: &str, result: Result<Model, Error>) {
    match result {
        Ok(model) => {
            check_model(&model, text);
            match Solid::build(&model) {
                Ok(solid) => check_solid(&solid, text),
                Err(e) => check_error(&e, text, name),
            }
        }
        Err(e) => check_error(&e, text, name),
    }
}

/// An error names the file and a line of it (or line 0: place unknown).
fn check_error(e: &Error, text: &str, name: &str) {
    let Error::At { file, pos, message } = e else {
        panic!("a model text gave an error with no file position: {e}\n{text:?}");
    };
    assert_eq!(file, name, "error names the wrong file: {e}");
    assert!(!message.is_empty(), "empty error message at {pos}");
    let lines = text.split('\n').count();
    assert!(pos.line as usize <= lines, "error at line {} of a {lines}-line text: {e}\n{text:?}", pos.line);
    assert!(pos.line == 0 || pos.col >= 1, "error at column 0: {e}");
}

/// The model is a tree: children in range, no node reached twice,
/// primitives childless.
fn check_model(model: &Model, text: &str) {
    let Some(root) = model.root else { return };
    assert!(root < model.nodes.len(), "root {root} out of range\n{text:?}");
    let mut seen = vec![false; model.nodes.len()];
    let mut stack = vec![root];
    while let Some(i) = stack.pop() {
        assert!(!seen[i], "node {i} is reached twice\n{text:?}");
        seen[i] = true;
        let node = &model.nodes[i];
        if let NodeKind::Primitive(_) = node.kind {
            assert!(node.children.is_empty(), "primitive node {i} has children\n{text:?}");
        }
        for &c in &node.children {
            assert!(c < model.nodes.len(), "child {c} of node {i} out of range\n{text:?}");
            stack.push(c);
        }
    }
}

/// A few rays through the solid's bounds give regular spans.
fn check_solid(solid: &Solid, text: &str) {
    let b = solid.bounds();
    if solid.is_empty() || b.is_empty() {
        return;
    }
    let c = b.center();
    if !c.is_finite() {
        return;
    }
    for dir in [DVec3::X, DVec3::Y, DVec3::Z, DVec3::new(1.0, -2.0, 3.0)] {
        let ray = Ray::new(c, dir);
        let eps = solid.tolerance().for_ray(ray.origin);
        let spans = solid.spans(&ray, f64::NEG_INFINITY, f64::INFINITY);
        assert!(spans.is_regular(eps), "irregular spans {spans:?} at eps {eps} on {ray:?}\n{text:?}");
        for seg in solid.segments(&ray) {
            assert!(0.0 <= seg.t_in() && seg.t_in() <= seg.t_out(), "bad segment {seg:?}\n{text:?}");
        }
    }
    let _ = solid.classify(c);
}

// ---------------------------------------------------------------------------
// Ray checks

/// Whether `t` lies strictly inside a span of `list`.
fn inside(list: &SpanList, t: f64) -> bool {
    list.as_slice().iter().any(|s| s.enter.t < t && t < s.exit.t)
}

/// A parameter in `(lo, hi)`, farther than `margin` from every span end,
/// where `a` at `t` and `b` at `sign * t` disagree, if there is one.
fn disagreement(a: &SpanList, b: &SpanList, sign: f64, lo: f64, hi: f64, margin: f64) -> Option<f64> {
    let mut ends: Vec<f64> = a.as_slice().iter().flat_map(|s| [s.enter.t, s.exit.t]).collect();
    ends.extend(b.as_slice().iter().flat_map(|s| [sign * s.enter.t, sign * s.exit.t]));
    ends.extend([lo, hi].into_iter().filter(|t| t.is_finite()));
    ends.sort_by(f64::total_cmp);
    let (Some(&first), Some(&last)) = (ends.first(), ends.last()) else { return None };
    let mut probes: Vec<f64> = ends.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
    probes.extend([first - 1.0, last + 1.0]);
    probes
        .into_iter()
        .filter(|&t| lo < t && t < hi && ends.iter().all(|e| (t - e).abs() > margin))
        .find(|&t| inside(a, t) != inside(b, sign * t))
}

fn check_ray(solid: &Solid, ray: &Ray, (lo, len): (f64, f64), text: &str) {
    let eps = solid.tolerance().for_ray(ray.origin);
    let margin = PROBE_MARGIN * eps;
    let full = solid.spans(ray, f64::NEG_INFINITY, f64::INFINITY);
    let ctx = || format!("on {ray:?} (eps {eps})\n{text}");
    assert!(full.is_regular(eps), "irregular spans {full:?} {}", ctx());
    for s in full.as_slice() {
        assert!(s.enter.t.is_finite() && s.exit.t.is_finite(), "infinite span {s:?} {}", ctx());
        let n_in = solid.normal(ray, &s.enter);
        let n_out = solid.normal(ray, &s.exit);
        assert!(n_in.is_finite() && n_out.is_finite(), "non-finite normal in {s:?} {}", ctx());
        assert!(
            n_in.dot(ray.dir) <= NORMAL_SLACK,
            "entry normal {n_in} faces along the ray in {s:?} {}",
            ctx()
        );
        assert!(
            n_out.dot(ray.dir) >= -NORMAL_SLACK,
            "exit normal {n_out} faces against the ray in {s:?} {}",
            ctx()
        );
        // Even a sliver at an apex or an edge, whose axis rays may all be
        // shorter than the tolerance, has a midpoint that is in or on.
        {
            let mid = ray.at(0.5 * (s.enter.t + s.exit.t));
            let class = solid.classify(mid);
            assert!(class != Class::Out, "midpoint {mid} of {s:?} classifies as out {}", ctx());
        }
    }
    // Windowed evaluation is exact inside its window.
    let hi = lo + len;
    let windowed = solid.spans(ray, lo, hi);
    assert!(windowed.is_regular(eps), "irregular windowed spans {windowed:?} in [{lo}, {hi}] {}", ctx());
    if let Some(t) = disagreement(&full, &windowed, 1.0, lo, hi, margin) {
        panic!("window [{lo}, {hi}] changes the answer at t = {t}: {full:?} vs {windowed:?} {}", ctx());
    }
    // The reversed ray sees the same solid.
    let back = Ray::new(ray.origin, -ray.dir);
    let reversed = solid.spans(&back, f64::NEG_INFINITY, f64::INFINITY);
    if let Some(t) = disagreement(&full, &reversed, -1.0, f64::NEG_INFINITY, f64::INFINITY, margin) {
        panic!("the reversed ray differs at t = {t}: {full:?} vs {reversed:?} {}", ctx());
    }
    // Segments are the spans for t >= 0, in order.
    let segs = solid.segments(ray);
    for w in segs.windows(2) {
        assert!(w[0].t_out() < w[1].t_in(), "segments out of order: {segs:?} {}", ctx());
    }
    for s in &segs {
        assert!(0.0 <= s.t_in() && s.t_in() < s.t_out(), "bad segment {s:?} {}", ctx());
        let t = 0.5 * (s.t_in() + s.t_out());
        assert!(
            s.t_out() - s.t_in() <= 2.0 * margin || inside(&full, t),
            "segment {s:?} is not inside the spans {full:?} {}",
            ctx()
        );
    }
    // Far outside the bounds is outside.
    let b = solid.bounds();
    if !b.is_empty() {
        let far = b.max + (b.max - b.min) + DVec3::ONE;
        assert_eq!(solid.classify(far), Class::Out, "{far} beyond the bounds {b:?} is not out {}", ctx());
    }
}

// ---------------------------------------------------------------------------
// Drawing a model from bytes

/// Reads bytes in order, then zeros once they run out.
struct Bytes<'a> {
    data: &'a [u8],
    at: usize,
}

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        let b = self.data.get(self.at).copied().unwrap_or(0);
        self.at += 1;
        b
    }

    fn flag(&mut self) -> bool {
        self.u8().is_multiple_of(2)
    }

    fn pick<T: Copy>(&mut self, choices: &[T]) -> T {
        choices[usize::from(self.u8()) % choices.len()]
    }

    /// `k / 4` for `k` in `lo..=hi`.
    fn quarter(&mut self, lo: i32, hi: i32) -> f64 {
        let span = u32::try_from(hi - lo + 1).unwrap_or(1);
        f64::from(lo + i32::try_from(u32::from(self.u8()) % span).unwrap_or(0)) / 4.0
    }

    fn vec3(&mut self, f: impl Fn(&mut Self) -> f64) -> [f64; 3] {
        [f(self), f(self), f(self)]
    }
}

/// The deepest generated boolean nesting, and the most leaves.
const GEN_DEPTH: usize = 5;
const GEN_LEAVES: usize = 24;

#[derive(Clone, Copy, Debug)]
enum GenOp {
    Union,
    Intersection,
    Difference,
}

#[derive(Debug)]
enum GenKind {
    Sphere { r: f64 },
    Box { size: [f64; 3], center: bool },
    Cylinder { h: f64, r: f64, center: bool },
    Cone { h: f64, r1: f64, r2: f64, center: bool },
    Bool { op: GenOp, children: Vec<GenNode> },
}

/// A generated node with its placement, applied as
/// `translate * rotate * mirror * scale` (the order RON applies them in).
#[derive(Debug)]
struct GenNode {
    kind: GenKind,
    translate: Option<[f64; 3]>,
    rotate: Option<[f64; 3]>,
    mirror: Option<[f64; 3]>,
    scale: Option<[f64; 3]>,
}

const ANGLES: &[f64] = &[0.0, 30.0, 45.0, 90.0, 180.0, 17.0, -60.0, 135.0];
const SCALES: &[f64] = &[0.5, 1.0, 2.0, -1.0, 1.5];
const NORMALS: &[[f64; 3]] =
    &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 0.0], [1.0, -1.0, 2.0]];

fn gen_node(b: &mut Bytes, depth: usize, leaves: &mut usize) -> GenNode {
    let kinds = if depth >= GEN_DEPTH || *leaves >= GEN_LEAVES { 4 } else { 7 };
    let tag = b.u8() % kinds;
    let kind = match tag {
        0 => GenKind::Sphere { r: b.quarter(1, 8) },
        1 => GenKind::Box { size: b.vec3(|b| b.quarter(1, 8)), center: b.flag() },
        2 => GenKind::Cylinder { h: b.quarter(1, 8), r: b.quarter(1, 8), center: b.flag() },
        3 => {
            let (h, r1, mut r2) = (b.quarter(1, 8), b.quarter(0, 8), b.quarter(0, 8));
            if r1 == 0.0 && r2 == 0.0 {
                r2 = 0.5;
            }
            GenKind::Cone { h, r1, r2, center: b.flag() }
        }
        _ => {
            let op = [GenOp::Union, GenOp::Intersection, GenOp::Difference][usize::from(tag - 4)];
            let n = 1 + b.u8() % 3;
            let children = (0..n).map(|_| gen_node(b, depth + 1, leaves)).collect();
            GenKind::Bool { op, children }
        }
    };
    if tag < 4 {
        *leaves += 1;
    }
    let flags = b.u8();
    GenNode {
        kind,
        translate: (flags & 1 != 0).then(|| b.vec3(|b| b.quarter(-8, 8))),
        rotate: (flags & 2 != 0).then(|| b.vec3(|b| b.pick(ANGLES))),
        mirror: (flags & 4 != 0).then(|| b.pick(NORMALS)),
        scale: (flags & 8 != 0).then(|| b.vec3(|b| b.pick(SCALES))),
    }
}

/// A ray from a quarter-grid origin (sometimes nudged off it) along a small
/// integer direction (sometimes nudged).
fn gen_ray(b: &mut Bytes) -> Ray {
    let flags = b.u8();
    let mut o = DVec3::from_array(b.vec3(|b| b.quarter(-16, 16)));
    let mut d = DVec3::from_array(b.vec3(|b| f64::from(i32::from(b.u8() % 7) - 3)));
    if flags & 1 != 0 {
        o += DVec3::from_array(b.vec3(|b| f64::from(b.u8()) / 4096.0));
    }
    if flags & 2 != 0 {
        d += DVec3::from_array(b.vec3(|b| f64::from(b.u8()) / 1024.0));
    }
    if d == DVec3::ZERO {
        d = DVec3::X;
    }
    Ray::new(o, d)
}

fn v3(v: [f64; 3], open: char, close: char) -> String {
    format!("{open}{}, {}, {}{close}", v[0], v[1], v[2])
}

impl GenNode {
    fn scad(&self) -> String {
        let mut out = String::new();
        self.write_scad(&mut out);
        out
    }

    fn write_scad(&self, out: &mut String) {
        if let Some(t) = self.translate {
            let _ = write!(out, "translate({}) ", v3(t, '[', ']'));
        }
        if let Some(r) = self.rotate {
            let _ = write!(out, "rotate({}) ", v3(r, '[', ']'));
        }
        if let Some(m) = self.mirror {
            let _ = write!(out, "mirror({}) ", v3(m, '[', ']'));
        }
        if let Some(s) = self.scale {
            let _ = write!(out, "scale({}) ", v3(s, '[', ']'));
        }
        let _ = match &self.kind {
            GenKind::Sphere { r } => writeln!(out, "sphere(r = {r});"),
            GenKind::Box { size, center } => {
                writeln!(out, "cube({}, center = {center});", v3(*size, '[', ']'))
            }
            GenKind::Cylinder { h, r, center } => {
                writeln!(out, "cylinder(h = {h}, r = {r}, center = {center});")
            }
            GenKind::Cone { h, r1, r2, center } => {
                writeln!(out, "cylinder(h = {h}, r1 = {r1}, r2 = {r2}, center = {center});")
            }
            GenKind::Bool { op, children } => {
                let name = match op {
                    GenOp::Union => "union",
                    GenOp::Intersection => "intersection",
                    GenOp::Difference => "difference",
                };
                let _ = writeln!(out, "{name}() {{");
                for c in children {
                    c.write_scad(out);
                }
                writeln!(out, "}}")
            }
        };
    }

    fn ron(&self) -> String {
        let mut out = String::new();
        self.write_ron(&mut out);
        out
    }

    fn write_ron(&self, out: &mut String) {
        let mut fields: Vec<String> = Vec::new();
        let name = match &self.kind {
            GenKind::Sphere { r } => {
                fields.push(format!("r: {r}"));
                "Sphere"
            }
            GenKind::Box { size, center } => {
                fields.push(format!("size: {}, center: {center}", v3(*size, '(', ')')));
                "Box"
            }
            GenKind::Cylinder { h, r, center } => {
                fields.push(format!("h: {h}, r: {r}, center: {center}"));
                "Cylinder"
            }
            GenKind::Cone { h, r1, r2, center } => {
                fields.push(format!("h: {h}, r1: {r1}, r2: {r2}, center: {center}"));
                "Cone"
            }
            GenKind::Bool { op, .. } => match op {
                GenOp::Union => "Union",
                GenOp::Intersection => "Intersection",
                GenOp::Difference => "Difference",
            },
        };
        for (field, v) in [
            ("scale", self.scale),
            ("mirror", self.mirror),
            ("rotate", self.rotate),
            ("translate", self.translate),
        ] {
            if let Some(v) = v {
                fields.push(format!("{field}: {}", v3(v, '(', ')')));
            }
        }
        let _ = write!(out, "{name}(");
        if let GenKind::Bool { children, .. } = &self.kind {
            out.push_str("children: [\n");
            for c in children {
                c.write_ron(out);
                out.push_str(",\n");
            }
            out.push_str("], ");
        }
        let _ = write!(out, "{})", fields.join(", "));
    }
}
