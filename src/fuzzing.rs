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
//!   from it gives regular spans (sorted, disjoint, no NaN) for a few rays;
//!   every primitive of a RON model is found again at a line of the text
//!   ([`place_leaf`], which places errors found when compiling).
//! * [`classify`]: the bytes draw a small CSG tree from a bounded domain of
//!   good numbers (spheres, boxes, cylinders, cones and tori, sizes and
//!   offsets on a quarter grid, angles from a short list, non-singular
//!   scales), written both as OpenSCAD and as RON text,
//!   plus a few rays. Both texts must load; the two solids must agree; and
//!   along every ray the spans must be regular, agree with the reversed ray
//!   and with windowed evaluation, have entry normals facing the ray, and
//!   have midpoints that do not classify as `out`. Then up to two rays
//!   from anywhere (origins up to 1e300 or raw `f64` bits, directions of
//!   any scale): no panic, no NaN, regular spans with finite ends and
//!   normals, and a first crossing that agrees with the spans.
//! * [`mesh`]: the first byte picks a mesh format (STL, OFF, OBJ) and
//!   whether non-manifold edges are allowed; the rest is the file. The
//!   readers never panic, and their errors name the file and a line that
//!   exists; a soup that reads has faces of at least three indices in range
//!   and finite coordinates. A mesh that builds within the kernel's
//!   coordinate range has a finite, positive volume, and every ray through
//!   it (through the bounds' centre along the axes and diagonals, exactly
//!   through vertices, along edges and across triangles) crosses it as often
//!   inwards as outwards, flags every crossing alike relative to its facet's
//!   normal (where the normal is decisive), gives sorted, disjoint spans,
//!   and where a span's midpoint is certainly off the surface, its winding
//!   number, counted along the ray and along two other directions, agrees
//!   and is not zero.
//! * [`spans`]: the span algebra on arbitrary span lists and expressions
//!   over them: results are regular, hold exactly the parameters their
//!   boolean formula says (away from the ends), obey the set identities,
//!   and label their ends with the surfaces they came from (see
//!   [`mod@spans`]).

mod spans;
pub use spans::spans;

use std::fmt::Write as _;

use glam::DVec3;

use crate::csg::{Scratch, Solid};
use crate::error::Error;
use crate::load::{Format, parse_model};
use crate::mesh::read::{MAX_FILE_COORD, parse_obj, parse_off, parse_stl};
use crate::mesh::trimesh::{Crossing, MeshSpan, TriMesh};
use crate::mesh::{PolygonSoup, from_soup};
use crate::model::{Model, NodeKind};
use crate::query::Class;
use crate::ray::Ray;
use crate::scene::ron::place_leaf;
use crate::scene::scad::parse_scad;
use crate::span::SpanList;
use crate::tol::{MAX_COORD, MIN_SIZE, Tolerance};

/// The file name the targets give their inputs.
const SCAD_NAME: &str = "fuzz.scad";
/// The file name the RON target gives its inputs.
const RON_NAME: &str = "fuzz.ron";

/// The file names the mesh target gives its inputs, by format.
const STL_NAME: &str = "fuzz.stl";
/// See [`STL_NAME`].
const OFF_NAME: &str = "fuzz.off";
/// See [`STL_NAME`].
const OBJ_NAME: &str = "fuzz.obj";

/// Probes closer than this many ray tolerances to a span end are not
/// compared: near a tangency a rounding-level change of a surface moves the
/// ends by up to about the square root of it, far more than one tolerance.
const PROBE_MARGIN: f64 = 1e3;

/// RON primitives placed again per input, at most (each is a parse).
const MAX_PLACED: usize = 8;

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
    // Then rays from anywhere, in any direction (none once the bytes run
    // out, so that the inputs kept before these existed mean what they did).
    for _ in 0..bytes.u8() % 3 {
        if let Some(ray) = gen_wild_ray(&mut bytes) {
            check_wild_ray(&from_scad, &ray, &scad_text);
        }
    }
}

/// A mesh file after a selector byte: `selector & 0x7f` modulo 3 picks
/// STL, OFF or OBJ (text formats must be UTF-8), and bit `0x80` allows
/// non-manifold edges. See the module docs for what is checked.
///
/// # Panics
/// If a reader or the mesh builder panics, or an invariant is broken.
pub fn mesh(data: &[u8]) {
    let Some((&selector, file)) = data.split_first() else { return };
    let allow_non_manifold = selector & 0x80 != 0;
    let (name, read) = match (selector & 0x7f) % 3 {
        0 => (STL_NAME, parse_stl(file, STL_NAME)),
        format => {
            let Ok(text) = std::str::from_utf8(file) else { return };
            if format == 1 {
                (OFF_NAME, parse_off(text, OFF_NAME))
            } else {
                (OBJ_NAME, parse_obj(text, OBJ_NAME))
            }
        }
    };
    let text = String::from_utf8_lossy(file);
    let soup = match read {
        Ok(soup) => soup,
        Err(e) => return check_error(&e, &text, name),
    };
    check_soup(&soup, &text);
    match from_soup(&soup, allow_non_manifold, name) {
        Ok(m) => check_mesh(&m, fnv1a(file), &text),
        Err(e) => check_error(&e, &text, name),
    }
}

/// FNV-1a, to draw the rays of [`mesh`] from its input.
fn fnv1a(data: &[u8]) -> u64 {
    data.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// Faces of at least three indices, in range; finite coordinates within
/// the readers' limit.
fn check_soup(soup: &PolygonSoup, text: &str) {
    for v in &soup.vertices {
        assert!(
            v.is_finite() && v.abs().max_element() <= MAX_FILE_COORD,
            "the reader kept the vertex {v}\n{text:?}"
        );
    }
    for (k, f) in soup.faces.iter().enumerate() {
        assert!(f.indices.len() >= 3, "face {k} has {} indices\n{text:?}", f.indices.len());
        assert!(
            f.indices.iter().all(|&i| (i as usize) < soup.vertices.len()),
            "face {k} has an index out of range: {:?} of {} vertices\n{text:?}",
            f.indices,
            soup.vertices.len()
        );
    }
}

/// Directions of the second and third lines through a span's midpoint:
/// not parallel to each other, to an axis, to a diagonal or to the edge of
/// a grid mesh, so that no face plane of a small file contains them.
const WINDING_DIRS: [DVec3; 2] =
    [DVec3::new(0.314_159, 0.271_828, 1.0), DVec3::new(-0.702_913, 1.0, 0.161_803)];

/// At most this many span midpoints per ray have their winding counted.
const MAX_MIDPOINTS: usize = 4;

/// The invariants of a mesh that built; see the module docs.
fn check_mesh(m: &TriMesh, seed: u64, text: &str) {
    let b = m.bounds();
    let tol = Tolerance::for_bounds(&b);
    // Beyond these the solid would be refused when the model is built, and
    // the crossing tests may overflow or underflow: only not panicking is
    // promised.
    if b.is_empty() || tol.max_coord > MAX_COORD || (b.max - b.min).max_element() < MIN_SIZE {
        return;
    }
    let volume = m.volume();
    assert!(volume.is_finite() && volume > 0.0, "volume {volume} of a mesh in {b:?}\n{text:?}");
    let (verts, tris) = (m.vertices(), m.triangles());
    assert!(!verts.is_empty() && !tris.is_empty(), "a mesh without triangles built\n{text:?}");

    let c = b.center();
    let mut rays: Vec<(DVec3, DVec3)> =
        [DVec3::X, DVec3::Y, DVec3::Z, DVec3::ONE, DVec3::new(1.0, -2.0, 3.0), DVec3::new(-3.0, 1.0, 2.0)]
            .into_iter()
            .map(|d| (c, d))
            .collect();
    // Corner to corner of the bounds.
    rays.push((b.min, b.max - b.min));
    // Exactly through vertices, along the axes, a diagonal and an edge or a
    // chord to another vertex.
    let pick = |k: u32, n: usize| (seed.rotate_left(7 * k) % n as u64) as usize;
    for k in 0..3 {
        let p = verts[pick(k, verts.len())];
        let q = verts[pick(k + 3, verts.len())];
        let [i, j, _] = tris[pick(k + 6, tris.len())];
        let edge = verts[j as usize] - verts[i as usize];
        for d in [DVec3::X, DVec3::Y, DVec3::Z, DVec3::new(1.0, 1.0, -1.0), q - p] {
            rays.push((p, d));
        }
        rays.push((verts[i as usize], edge));
    }
    // Across triangles, along their normals.
    for k in 0..2 {
        let t = pick(k + 9, tris.len());
        let [a, b2, c2] = tris[t].map(|i| verts[i as usize]);
        rays.push(((a + b2 + c2) / 3.0, m.normal(t as u32)));
    }
    for (o, d) in rays {
        if d.is_finite() && d != DVec3::ZERO {
            check_mesh_ray(m, o, d, &tol, text);
        }
    }
}

/// Whether crossing `x` of the line `o + t d` is flagged `enters` exactly
/// when its facet faces the ray, or `None` when the facet is too close to
/// parallel to the line for its rounded normal to tell.
fn facing_agrees(m: &TriMesh, o: DVec3, d: DVec3, x: &Crossing) -> Option<bool> {
    let corners = m.triangles()[x.tri as usize].map(|i| m.vertices()[i as usize]);
    let n = m.normal(x.tri);
    let reach = corners.iter().map(|&v| (v - o).length()).fold(0.0, f64::max);
    let edge = (0..3).map(|e| (corners[(e + 1) % 3] - corners[e]).length()).fold(0.0, f64::max);
    // The crossing test shears coordinates relative to the origin, each
    // rounded by a few ulps of `reach`: it decides the facet's orientation
    // seen along the ray as exactly as the normal tells it only above this.
    let facing = n.dot(d.normalize());
    (facing.abs() > FACING_REL * reach * edge).then_some(x.enters == (facing < 0.0))
}

/// See [`facing_agrees`]: about 4 500 units of rounding.
const FACING_REL: f64 = 1e-12;

/// Crossings balance; spans are regular; span midpoints off the surface
/// have the same, non-zero winding number along three lines.
///
/// A crossing enters exactly when its facet faces the ray (wherever the
/// rounded normal can tell).
fn check_mesh_ray(m: &TriMesh, o: DVec3, d: DVec3, tol: &Tolerance, text: &str) {
    let n_tris = m.triangles().len();
    let ctx = || format!("on the line {o} + t {d}\n{text:?}");
    let mut xs: Vec<Crossing> = Vec::new();
    m.crossings(o, d, &mut xs);
    for x in &xs {
        assert!(x.t.is_finite() && (x.tri as usize) < n_tris, "bad crossing {x:?} {}", ctx());
    }
    for x in &xs {
        if let Some(agrees) = facing_agrees(m, o, d, x) {
            assert!(
                agrees,
                "crossing {x:?} is flagged against its facet's normal {} {}",
                m.normal(x.tri),
                ctx()
            );
        }
    }
    let enters = xs.iter().filter(|x| x.enters).count();
    assert_eq!(2 * enters, xs.len(), "{enters} of {} crossings enter {}\n{xs:?}", xs.len(), ctx());

    let mut spans: smallvec::SmallVec<[MeshSpan; 4]> = smallvec::SmallVec::new();
    m.spans(o, d, &mut spans);
    assert!(spans.len() <= enters, "{} spans from {enters} entries {}", spans.len(), ctx());
    for s in &spans {
        assert!(s.t0.is_finite() && s.t1.is_finite() && s.t0 <= s.t1, "bad span {s:?} {}", ctx());
        assert!((s.tri0 as usize) < n_tris && (s.tri1 as usize) < n_tris, "bad span {s:?} {}", ctx());
    }
    for w in spans.windows(2) {
        assert!(w[0].t1 <= w[1].t0, "spans out of order: {spans:?} {}", ctx());
    }

    // A point farther than `gap` from every crossed triangle along the
    // line's main axis is on a certain side of it, whatever the rounding.
    let gap = PROBE_MARGIN * tol.for_ray(o);
    for s in spans.iter().take(MAX_MIDPOINTS) {
        let p = o + 0.5 * (s.t0 + s.t1) * d;
        if !p.is_finite() || !(m.distance(p) > gap) {
            continue;
        }
        let Some(along) = winding(m, p, d, &xs, gap) else { continue };
        assert!(along != 0, "the midpoint {p} of {s:?} has winding number 0 {}", ctx());
        for d2 in WINDING_DIRS {
            let mut ys: Vec<Crossing> = Vec::new();
            m.crossings(p, d2, &mut ys);
            if let Some(across) = winding(m, p, d2, &ys, gap) {
                assert_eq!(
                    along,
                    across,
                    "the midpoint {p} of {s:?} has winding number {along} along the line and {across} along {d2} {}",
                    ctx()
                );
            }
        }
    }
}

/// The winding number at `p` from the crossings `xs` of a line through it
/// along `d`: exits ahead of `p` less entries ahead of it. A crossing is
/// ahead or behind when its whole triangle is, by more than `gap` along
/// the main axis of `d`; `None` when one is neither.
fn winding(m: &TriMesh, p: DVec3, d: DVec3, xs: &[Crossing], gap: f64) -> Option<i32> {
    let a = d.abs();
    let k = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    let sign = d[k].signum();
    let verts = m.vertices();
    let mut w = 0;
    for x in xs {
        let ahead = m.triangles()[x.tri as usize].map(|i| (verts[i as usize][k] - p[k]) * sign);
        if ahead.iter().all(|&s| s > gap) {
            w += if x.enters { -1 } else { 1 };
        } else if !ahead.iter().all(|&s| s < -gap) {
            return None;
        }
    }
    Some(w)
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
            // A RON primitive's place is found again by parsing up to it.
            for node in model.nodes.iter().filter(|n| n.pos.ron_leaf > 0).take(MAX_PLACED) {
                let pos = place_leaf(name, text, node.pos.ron_leaf - 1)
                    .unwrap_or_else(|| panic!("no place for RON primitive {}\n{text:?}", node.pos.ron_leaf));
                check_error(&Error::at(name, pos, "placed"), text, name);
                assert!(pos.line > 0, "RON primitive {} placed at line 0\n{text:?}", node.pos.ron_leaf);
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

/// [`Solid::first_crossing`] over `[lo, hi]` finds the first end past `lo`
/// of the full classification `full`, when it lies within the window; an
/// end within `margin` of `lo` or `hi` may go either way.
///
/// # Panics
/// If it does not.
pub fn check_first_crossing(
    solid: &Solid,
    ray: &Ray,
    full: &SpanList,
    lo: f64,
    hi: f64,
    margin: f64,
    ctx: &dyn Fn() -> String,
) {
    let ends = full.as_slice().iter().flat_map(|s| [(s.enter, true), (s.exit, false)]);
    let mut ends = ends.filter(|(h, _)| h.t > lo);
    let expected = ends.next();
    if expected.is_some_and(|(h, _)| h.t < lo + margin) {
        return;
    }
    // Both ways a first crossing is found: as the solid's size picks, and
    // opening every union with a BVH lazily (which a small solid skips).
    let mut scratch = Scratch::default();
    let lazily = solid.first_crossing_lazily(ray, lo, hi, &mut scratch);
    for (how, got) in [("", solid.first_crossing(ray, lo, hi, &mut scratch)), (" (lazily)", lazily)] {
        match (expected, got) {
            (Some((e, e_in)), Some((g, g_in))) if e.t <= hi - margin => assert!(
                (e.t - g.t).abs() <= margin && e_in == g_in,
                "first crossing{how} in [{lo}, {hi}]: {g:?} (entering {g_in}), but the spans give {e:?} \
                 (entering {e_in}) {}",
                ctx()
            ),
            (Some((e, _)), None) if e.t <= hi - margin => {
                panic!("no first crossing{how} in [{lo}, {hi}], but the spans give {e:?} {}", ctx())
            }
            (None | Some(_), Some((g, _))) => assert!(
                g.t >= expected.map_or(hi, |(e, _)| e.t.min(hi)) - margin,
                "first crossing{how} {g:?} in [{lo}, {hi}], but the spans give {expected:?} {}",
                ctx()
            ),
            _ => {}
        }
    }
}

/// A ray from anywhere, at any scale: no panic, no NaN, regular spans with
/// finite ends and normals, segments in order, and a first crossing that
/// agrees with the spans. (The finer checks of [`check_ray`] assume a ray
/// near the model, where the tolerance is small against the features.)
fn check_wild_ray(solid: &Solid, ray: &Ray, text: &str) {
    let eps = solid.tolerance().for_ray(ray.origin);
    let ctx = || format!("on {ray:?} (eps {eps})\n{text}");
    assert!(eps.is_finite() && eps > 0.0, "tolerance {eps} {}", ctx());
    let full = solid.spans(ray, f64::NEG_INFINITY, f64::INFINITY);
    assert!(full.is_regular(eps), "irregular spans {full:?} {}", ctx());
    for s in full.as_slice() {
        assert!(s.enter.t.is_finite() && s.exit.t.is_finite(), "infinite span {s:?} {}", ctx());
        for h in [s.enter, s.exit] {
            let n = solid.normal(ray, &h);
            assert!(n.is_finite(), "non-finite normal {n} at {h:?} {}", ctx());
        }
    }
    check_first_crossing(solid, ray, &full, 0.0, f64::INFINITY, PROBE_MARGIN * eps, &ctx);
    let segs = solid.segments(ray);
    for w in segs.windows(2) {
        assert!(w[0].t_out() < w[1].t_in(), "segments out of order: {segs:?} {}", ctx());
    }
    for s in &segs {
        assert!(0.0 <= s.t_in() && s.t_in() < s.t_out(), "bad segment {s:?} {}", ctx());
    }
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
    check_first_crossing(solid, ray, &full, lo, hi, margin, &ctx);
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
    Torus { major: f64, minor: f64 },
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
            let (h, r1, r2) = (b.quarter(1, 8), b.quarter(0, 8), b.quarter(0, 8));
            if r1 == 0.0 && r2 == 0.0 {
                // No cone has two zero radii: these bytes draw a torus
                // instead (so the corpus kept for the other kinds keeps
                // its meaning), its tube 1/8 to 1 across, `h` inside it.
                let minor = b.quarter(1, 8) / 2.0;
                GenKind::Torus { major: minor + h, minor }
            } else {
                GenKind::Cone { h, r1, r2, center: b.flag() }
            }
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

/// Scales of the origins of [`gen_wild_ray`]: near the model to far past
/// the kernel's coordinate range.
const WILD_SCALES: &[f64] = &[1.0, 1e3, 1e8, 1e15, 1e50, 1e100, 1e200, 1e300];
/// Scales of its directions (normalized by the ray).
const WILD_DIR_SCALES: &[f64] = &[1.0, 1e-300, 1e-10, 1e300, f64::MIN_POSITIVE];

/// A ray from anywhere: grid values at a drawn scale, or raw `f64` bits
/// (when they are finite), along any direction; `None` when the ray is
/// not a ray (a zero or non-finite direction).
fn gen_wild_ray(b: &mut Bytes) -> Option<Ray> {
    let flags = b.u8();
    let raw = |b: &mut Bytes| f64::from_bits(u64::from_le_bytes(std::array::from_fn(|_| b.u8())));
    let scale = b.pick(WILD_SCALES);
    let o = if flags & 1 != 0 {
        DVec3::from_array(b.vec3(raw))
    } else {
        DVec3::from_array(b.vec3(|b| b.quarter(-16, 16))) * scale
    };
    let d = if flags & 2 != 0 {
        DVec3::from_array(b.vec3(raw))
    } else {
        DVec3::from_array(b.vec3(|b| b.quarter(-8, 8))) * b.pick(WILD_DIR_SCALES)
    };
    Ray::try_new(o, d)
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
            GenKind::Torus { major, minor } => {
                writeln!(out, "rotate_extrude() translate([{major}, 0]) circle(r = {minor});")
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
            GenKind::Torus { major, minor } => {
                fields.push(format!("major: {major}, minor: {minor}"));
                "Torus"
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A cone's bytes with both radii zero draw a torus, in both texts
    /// (the corpus seed `torus-through-the-hole`).
    #[test]
    fn zero_radius_cone_bytes_draw_a_torus() {
        let data = [3, 4, 0, 0, 2, 0];
        let tree = gen_node(&mut Bytes { data: &data, at: 0 }, 0, &mut 0);
        assert_eq!(tree.scad(), "rotate_extrude() translate([1.625, 0]) circle(r = 0.375);\n");
        assert_eq!(tree.ron(), "Torus(major: 1.625, minor: 0.375)");
        classify(&[3, 4, 0, 0, 2, 0, 0, 0, 16, 16, 16, 4, 3, 3, 0, 2]);
    }
}
