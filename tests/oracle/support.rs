//! Shared by the differential tests against mesh kernels
//! (`tests/oracle_random.rs`, `tests/oracle_openscad.rs`): models to and
//! from the oracle's JSON tree format (documented at the top of
//! `tests/oracle/manifold_oracle.py`), which points a tessellated mesh must
//! classify as the exact solid does, a deterministic point generator,
//! triangle meshes (volume, winding number, binary STL), and the checks
//! for whether a peer program is installed.
//!
//! `tests/oracle.rs` keeps its own copy of the model-to-JSON conversion,
//! with a unit test of every field; the one here is exercised by the
//! random-tree test, which would disagree with manifold3d on nearly every
//! tree if a field were lost.

// Each test crate uses a different subset of these helpers.
#![allow(dead_code)]

use std::f64::consts::PI;
use std::process::Command;

use glam::{DAffine3, DMat3, DVec3};
use raycsg::csg::{Leaf, Solid};
use raycsg::error::SourcePos;
use raycsg::model::{BoolOp, Model, ModelNode, NodeKind, Primitive};
use serde_json::{Value, json};

// ---------------------------------------------------------------------------
// Model ↔ oracle JSON
// ---------------------------------------------------------------------------

/// The 12 numbers of `a` as a row-major 3×4 matrix.
fn matrix_rows(a: &DAffine3) -> Vec<f64> {
    let (m, t) = (a.matrix3, a.translation);
    (0..3).flat_map(|i| [m.x_axis[i], m.y_axis[i], m.z_axis[i], t[i]]).collect()
}

fn primitive_json(p: &Primitive) -> Value {
    match *p {
        Primitive::Sphere { r } => json!({"prim": "sphere", "r": r}),
        Primitive::Cuboid { min, max } => {
            json!({"prim": "cuboid", "min": min.to_array(), "max": max.to_array()})
        }
        Primitive::Cylinder { r, z0, z1 } => json!({"prim": "cylinder", "r": r, "z0": z0, "z1": z1}),
        Primitive::Cone { r0, r1, z0, z1 } => json!({"prim": "cone", "r0": r0, "r1": r1, "z0": z0, "z1": z1}),
        Primitive::Mesh(_) | Primitive::Torus { .. } => {
            unreachable!("the oracle trees are built from spheres, boxes, cylinders and cones")
        }
    }
}

fn op_name(op: BoolOp) -> &'static str {
    match op {
        BoolOp::Union => "union",
        BoolOp::Intersection => "intersection",
        BoolOp::Difference => "difference",
    }
}

/// `model` in the oracle's JSON tree format, built without recursion: the
/// nodes are listed parents first, then converted children first.
///
/// # Panics
/// If the model has no root.
#[must_use]
pub fn model_json(model: &Model) -> Value {
    let root = model.root.expect("the trees here have a root");
    let mut order = vec![root];
    let mut i = 0;
    while i < order.len() {
        order.extend_from_slice(&model.nodes[order[i]].children);
        i += 1;
    }
    let mut done: Vec<Option<Value>> = vec![None; model.nodes.len()];
    for &n in order.iter().rev() {
        let node = &model.nodes[n];
        let mut v = match &node.kind {
            NodeKind::Primitive(p) => primitive_json(p),
            NodeKind::Bool(op) => {
                let kids: Vec<Value> =
                    node.children.iter().map(|&c| done[c].take().expect("children come first")).collect();
                json!({"op": op_name(*op), "children": kids})
            }
        };
        if node.parent_from_local != DAffine3::IDENTITY {
            v["matrix"] = json!(matrix_rows(&node.parent_from_local));
        }
        done[n] = Some(v);
    }
    done[root].take().expect("the root was converted")
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("a number, found {v}"))
}

fn vec3(v: &Value) -> DVec3 {
    let a = v.as_array().unwrap_or_else(|| panic!("three numbers, found {v}"));
    assert_eq!(a.len(), 3, "three numbers, found {v}");
    DVec3::new(num(&a[0]), num(&a[1]), num(&a[2]))
}

/// The node's `matrix`, or the identity.
fn matrix_of(v: &Value) -> DAffine3 {
    let Some(m) = v.get("matrix") else { return DAffine3::IDENTITY };
    let m: Vec<f64> = m.as_array().expect("a matrix is a list").iter().map(num).collect();
    assert_eq!(m.len(), 12, "a matrix has 12 numbers");
    DAffine3::from_mat3_translation(
        DMat3::from_cols(
            DVec3::new(m[0], m[4], m[8]),
            DVec3::new(m[1], m[5], m[9]),
            DVec3::new(m[2], m[6], m[10]),
        ),
        DVec3::new(m[3], m[7], m[11]),
    )
}

/// The model a JSON tree describes (the inverse of [`model_json`]), built
/// without recursion.
///
/// # Panics
/// If the tree is not in the format (the committed corpus always is).
#[must_use]
pub fn json_model(tree: &Value) -> Model {
    let mut m = Model::new("oracle corpus");
    // Each entry: a JSON node, and the arena index of its parent.
    let mut stack: Vec<(&Value, Option<usize>)> = vec![(tree, None)];
    while let Some((v, parent)) = stack.pop() {
        let kind = if let Some(prim) = v.get("prim") {
            let p = match prim.as_str().expect("a primitive name") {
                "sphere" => Primitive::Sphere { r: num(&v["r"]) },
                "cuboid" => Primitive::Cuboid { min: vec3(&v["min"]), max: vec3(&v["max"]) },
                "cylinder" => Primitive::Cylinder { r: num(&v["r"]), z0: num(&v["z0"]), z1: num(&v["z1"]) },
                "cone" => Primitive::Cone {
                    r0: num(&v["r0"]),
                    r1: num(&v["r1"]),
                    z0: num(&v["z0"]),
                    z1: num(&v["z1"]),
                },
                other => panic!("unknown primitive {other}"),
            };
            NodeKind::Primitive(p)
        } else {
            NodeKind::Bool(match v["op"].as_str().expect("an operation") {
                "union" => BoolOp::Union,
                "intersection" => BoolOp::Intersection,
                "difference" => BoolOp::Difference,
                other => panic!("unknown operation {other}"),
            })
        };
        let mut node = ModelNode::new(kind, SourcePos::default());
        node.parent_from_local = matrix_of(v);
        let id = m.push(node);
        match parent {
            Some(p) => m.add_child(p, id),
            None => m.root = Some(id),
        }
        // Pushed in reverse, so that children are added in order.
        if let Some(kids) = v.get("children").and_then(Value::as_array) {
            stack.extend(kids.iter().rev().map(|k| (k, Some(id))));
        }
    }
    m
}

// ---------------------------------------------------------------------------
// Which points a mesh decides
// ---------------------------------------------------------------------------

/// How far a tessellated curved primitive may be from its true surface, in
/// units of `R π² / n²` (R its largest radius, n the segment count).
///
/// Reason: an inscribed polygon with n sides is `R (1 − cos(π/n)) ≈
/// R π² / (2 n²)` inside its circle. manifold3d's sphere is a subdivided
/// octahedron whose triangles are up to about twice as wide as 2π/n near
/// the octant centres, and a triangle's centre sinks `θ² R / 6` for an edge
/// angle θ, about `2.7 R π² / n²`; OpenSCAD's sphere has rings 2π/n apart
/// and flat polar caps `R (1 − cos(π/n))` below the poles. Ten covers them
/// all with room to spare; the cost is only that fewer points are checked.
/// (The same constant as in `tests/oracle.rs`.)
pub const TESSELLATION_SAGITTA_UNITS: f64 = 10.0;

/// How far the leaf's tessellation at `segments` may be from its surface,
/// in world units (zero for a box, whose mesh is exact).
#[must_use]
pub fn tessellation_error(l: &Leaf, segments: f64) -> f64 {
    let radius = match l.prim {
        Primitive::Sphere { r } | Primitive::Cylinder { r, .. } => r,
        Primitive::Cone { r0, r1, .. } => r0.max(r1),
        // OpenSCAD sweeps an n-gon around an n-gon: both sagittas, the
        // larger at the outer radius.
        Primitive::Torus { major, minor } => major + minor,
        // Both sides read the same polyhedron.
        Primitive::Cuboid { .. } | Primitive::Mesh(_) => return 0.0,
    };
    // The Frobenius norm bounds the largest stretch of the frame.
    let m = l.world_from_local.matrix3;
    let stretch = (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()).sqrt();
    TESSELLATION_SAGITTA_UNITS * radius * stretch * (PI / segments).powi(2)
}

/// Extra distance from every leaf surface asked of a point, in units of
/// the solid's tolerance, beyond the tessellation error.
///
/// Reason: boxes mesh exactly (their tessellation error is zero), yet a
/// point within the tolerance of a face is `on` for the kernel, never `in`
/// or `out`. Sixteen tolerances keep checked points clear of that band
/// under any rounding of the test's own arithmetic; at 1e-9 of the
/// diagonal they cost nothing in coverage.
pub const CLEARANCE_TOLS: f64 = 16.0;

/// Whether every leaf surface is so far from `p` that a mesh whose leaves
/// lie within `tessellation_error(leaf, segments) + extra` of their
/// surfaces must classify it as the exact solid does. A point farther
/// than that from every leaf surface is inside each meshed leaf exactly
/// when it is inside the leaf, so in the boolean too.
#[must_use]
pub fn class_is_certain(s: &Solid, p: DVec3, segments: f64, extra: f64) -> bool {
    let clear = CLEARANCE_TOLS * s.tolerance().linear + extra;
    s.leaves().iter().all(|l| l.surface_distance_bound(p) > tessellation_error(l, segments) + clear)
}

/// The largest tessellation error of the solid's leaves.
#[must_use]
pub fn max_tessellation_error(s: &Solid, segments: f64) -> f64 {
    s.leaves().iter().map(|l| tessellation_error(l, segments)).fold(0.0, f64::max)
}

/// Numbers in a tree may come back from the corpus an ulp or two away:
/// serde_json's default float parser does not always round correctly.
pub const TREE_NUMBER_REL: f64 = 1e-15;

/// Whether two JSON trees are equal, numbers within [`TREE_NUMBER_REL`].
pub fn same_tree(a: &Value, b: &Value) -> bool {
    let mut stack = vec![(a, b)];
    while let Some((a, b)) = stack.pop() {
        match (a, b) {
            (Value::Number(x), Value::Number(y)) => {
                let (x, y) = (x.as_f64().unwrap_or(f64::NAN), y.as_f64().unwrap_or(f64::NAN));
                // Written so that a NaN counts as different.
                let close = (x - y).abs() <= TREE_NUMBER_REL * x.abs().max(y.abs());
                if !close {
                    return false;
                }
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => stack.extend(x.iter().zip(y)),
            (Value::Object(x), Value::Object(y)) if x.len() == y.len() => {
                for (k, v) in x {
                    let Some(w) = y.get(k) else { return false };
                    stack.push((v, w));
                }
            }
            (Value::Array(_) | Value::Object(_) | Value::Number(_), _) => return false,
            _ if a != b => return false,
            _ => {}
        }
    }
    true
}

// ---------------------------------------------------------------------------
// Random points
// ---------------------------------------------------------------------------

/// A small deterministic generator (SplitMix64).
pub struct SplitMix(pub u64);

impl SplitMix {
    /// A seed from a name (FNV-1a).
    #[must_use]
    pub fn from_name(name: &str) -> Self {
        Self(
            name.bytes()
                .fold(0xcbf2_9ce4_8422_2325_u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)),
        )
    }

    /// A number in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `count` points in the solid's box grown by a tenth on each side (the
/// union of its leaves' boxes when the solid is empty).
#[must_use]
pub fn points_in(s: &Solid, rng: &mut SplitMix, count: usize) -> Vec<DVec3> {
    let mut b = s.bounds();
    if s.is_empty() || b.is_empty() {
        let mut leaves = s.leaves().iter().map(|l| l.bounds);
        let Some(first) = leaves.next() else { return Vec::new() };
        b = leaves.fold(first, |a, l| a.union(&l));
    }
    let pad = (b.max - b.min) * 0.1;
    let (lo, size) = (b.min - pad, b.max - b.min + pad * 2.0);
    (0..count).map(|_| lo + size * DVec3::new(rng.unit(), rng.unit(), rng.unit())).collect()
}

// ---------------------------------------------------------------------------
// Triangle meshes
// ---------------------------------------------------------------------------

/// A triangle soup, each triangle counter-clockwise seen from outside.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Corners of each triangle.
    pub triangles: Vec<[DVec3; 3]>,
}

impl Mesh {
    /// The triangles of a binary STL file (header, count, then per
    /// triangle a normal, three corners as float32 and two spare bytes).
    ///
    /// # Errors
    /// If the data is not a complete binary STL.
    pub fn from_binary_stl(bytes: &[u8]) -> Result<Self, String> {
        if bytes.len() < 84 {
            return Err(format!("{} bytes is too short for a binary STL", bytes.len()));
        }
        let count = u32::from_le_bytes(bytes[80..84].try_into().expect("four bytes")) as usize;
        if bytes.len() != 84 + 50 * count {
            return Err(format!(
                "a binary STL of {count} triangles has {} bytes, not {}",
                84 + 50 * count,
                bytes.len()
            ));
        }
        let f = |at: usize| f64::from(f32::from_le_bytes(bytes[at..at + 4].try_into().expect("four bytes")));
        let triangles = (0..count)
            .map(|i| {
                let base = 84 + 50 * i + 12;
                let v = |k: usize| DVec3::new(f(base + 12 * k), f(base + 12 * k + 4), f(base + 12 * k + 8));
                [v(0), v(1), v(2)]
            })
            .collect();
        Ok(Self { triangles })
    }

    /// The enclosed volume (the divergence theorem over signed tetrahedra
    /// from the origin).
    #[must_use]
    pub fn volume(&self) -> f64 {
        self.triangles.iter().map(|[a, b, c]| a.dot(b.cross(*c))).sum::<f64>() / 6.0
    }

    /// The total area.
    #[must_use]
    pub fn area(&self) -> f64 {
        self.triangles.iter().map(|[a, b, c]| 0.5 * (*b - *a).cross(*c - *a).length()).sum()
    }

    /// The largest absolute coordinate.
    #[must_use]
    pub fn max_coordinate(&self) -> f64 {
        self.triangles.iter().flatten().map(|v| v.abs().max_element()).fold(0.0, f64::max)
    }

    /// The generalized winding number about `p`: the solid angle of every
    /// triangle (Van Oosterom and Strackee) over 4π; 1 inside a closed
    /// mesh, 0 outside.
    #[must_use]
    pub fn winding_number(&self, p: DVec3) -> f64 {
        let total: f64 = self
            .triangles
            .iter()
            .map(|&[a, b, c]| {
                let (a, b, c) = (a - p, b - p, c - p);
                let (la, lb, lc) = (a.length(), b.length(), c.length());
                let det = a.dot(b.cross(c));
                let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
                det.atan2(den)
            })
            .sum();
        total / (2.0 * PI)
    }
}

// ---------------------------------------------------------------------------
// Peers
// ---------------------------------------------------------------------------

/// Starts `tests/oracle/<script>` with python3, its stdin and stdout piped
/// to the test and its stderr shown.
///
/// # Panics
/// If python3 cannot be started.
#[must_use]
pub fn spawn_oracle(script: &str) -> std::process::Child {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/oracle").join(script);
    Command::new("python3")
        .arg(path)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .expect("python3 runs")
}

/// Why manifold3d cannot run here, if it cannot.
#[must_use]
pub fn manifold_missing() -> Option<String> {
    match Command::new("python3").args(["-c", "import manifold3d, numpy"]).output() {
        Err(e) => Some(format!("python3 not runnable: {e}")),
        Ok(o) if !o.status.success() => Some(format!(
            "python3 cannot import manifold3d and numpy: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        )),
        Ok(_) => None,
    }
}

/// Why OpenSCAD cannot run here, if it cannot.
#[must_use]
pub fn openscad_missing() -> Option<String> {
    match Command::new("openscad").arg("--version").output() {
        Err(e) => Some(format!("openscad not runnable: {e}")),
        Ok(o) if !o.status.success() => {
            Some(format!("openscad --version failed: {}", String::from_utf8_lossy(&o.stderr).trim()))
        }
        Ok(_) => None,
    }
}
