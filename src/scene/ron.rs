//! The RON model format: a tree of primitives and booleans, written by hand.
//!
//! ```ron
//! // A drilled, rounded block.
//! Difference(
//!     name: "block",
//!     children: [
//!         Intersection(children: [
//!             Box(size: 2, center: true),
//!             Sphere(r: 1.3),
//!         ]),
//!         Cylinder(h: 3, r: 0.5, center: true),
//!         Cylinder(h: 3, r: 0.5, center: true, rotate: (90, 0, 0)),
//!     ],
//!     rotate: (0, 0, 30),
//!     translate: (0, 0, 1),
//! )
//! ```
//!
//! Every node takes the optional fields `name`, `matrix`, `scale`,
//! `mirror`, `rotate`, `rotate_about` and `translate`; they apply to the
//! node in that order (a 4×4 `matrix` first, `translate` last). Vectors are
//! written `(x, y, z)` or `[x, y, z]`; `scale` and `Box.size` also take one
//! number for all three axes. Unknown fields are errors.
//!
//! `Torus(major: 2, minor: 0.5)` is a ring torus about +z, centred at the
//! origin: a tube of radius `minor` around the circle of radius `major`
//! (both required, `minor < major`).
//!
//! `Mesh(file: "part.stl")` is a closed triangle mesh read from an STL, OFF
//! or OBJ file (relative to the scene's folder); `allow_non_manifold: true`
//! accepts edges shared by more than two faces (see [`crate::mesh`]).

use std::collections::BTreeMap;

use glam::{DAffine3, DVec2, DVec3};
use serde::Deserialize;
use serde::de::{self, Deserializer, SeqAccess, Visitor};

use crate::error::{Error, GeomError, SourcePos};
use crate::model::{BoolOp, MeshRef, Model, ModelNode, NodeKind, Primitive};
use crate::render::camera::{CameraSpec, DEFAULT_FOV, DEFAULT_SIZE, Fov};
use crate::render::job::MAX_PIXELS;
use crate::render::scene::{CutFaces, Light, LightKind, MAX_TRACE_DEPTH, Material, SceneDesc};
use crate::render::texture::{ImageTexture, Mapping, Texture};
use crate::transform;

/// How deep a RON model may nest, in nodes. Deeper files are refused with
/// an error rather than risking the parser's stack (see [`crate::load`]).
pub const MAX_DEPTH: usize = 100_000;

/// The parser counts several recursion steps per node (the variant, the
/// struct, the `children` list, the element): its limit is this many per node.
const STEPS_PER_NODE: usize = 6;

/// The recursion steps a scene adds above its objects (the `Scene`
/// variant, its struct, the `objects` list), with room to spare.
const SCENE_STEPS: usize = 8;

/// A vector written as `(x, y, z)`, `[x, y, z]`, or (where allowed) one number.
#[derive(Clone, Copy, Debug, PartialEq)]
enum V3 {
    Scalar(f64),
    Vec(DVec3),
}

impl V3 {
    fn vector(self, what: &str) -> Result<DVec3, GeomError> {
        match self {
            Self::Vec(v) => Ok(v),
            Self::Scalar(x) => {
                Err(GeomError(format!("{what} must be a vector (x, y, z), found the number {x}")))
            }
        }
    }
    fn splat(self) -> DVec3 {
        match self {
            Self::Vec(v) => v,
            Self::Scalar(x) => DVec3::splat(x),
        }
    }
}

impl<'de> Deserialize<'de> for V3 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = V3;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or a vector of three numbers")
            }
            fn visit_f64<E: de::Error>(self, x: f64) -> Result<V3, E> {
                if x.is_finite() {
                    Ok(V3::Scalar(x))
                } else {
                    Err(E::custom(format!("expected a finite number, found {x}")))
                }
            }
            fn visit_i64<E: de::Error>(self, x: i64) -> Result<V3, E> {
                Ok(V3::Scalar(x as f64))
            }
            fn visit_u64<E: de::Error>(self, x: u64) -> Result<V3, E> {
                Ok(V3::Scalar(x as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<V3, A::Error> {
                let mut v = [0.0f64; 3];
                for (i, slot) in v.iter_mut().enumerate() {
                    *slot = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(i, &self))?;
                }
                if seq.next_element::<f64>()?.is_some() {
                    return Err(de::Error::invalid_length(4, &self));
                }
                if let Some(x) = v.iter().find(|x: &&f64| !x.is_finite()) {
                    return Err(de::Error::custom(format!("expected finite numbers, found {x}")));
                }
                Ok(V3::Vec(DVec3::from_array(v)))
            }
        }
        d.deserialize_any(V)
    }
}

/// `N` numbers written `(a, b, ..)` or `[a, b, ..]`; `Rows<Row<4>>` is a
/// matrix given by rows.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Seq<T, const N: usize>([T; N]);

impl<T: Default + Copy, const N: usize> Default for Seq<T, N> {
    fn default() -> Self {
        Self([T::default(); N])
    }
}

impl<'de, T: Deserialize<'de> + Copy + Default, const N: usize> Deserialize<'de> for Seq<T, N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T, const N: usize>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de> + Copy + Default, const N: usize> Visitor<'de> for V<T, N> {
            type Value = Seq<T, N>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(f, "a list of {N} elements")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                let mut v = [T::default(); N];
                for (i, slot) in v.iter_mut().enumerate() {
                    *slot = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(i, &self))?;
                }
                if seq.next_element::<T>()?.is_some() {
                    return Err(de::Error::invalid_length(N + 1, &self));
                }
                Ok(Seq(v))
            }
        }
        d.deserialize_any(V(std::marker::PhantomData))
    }
}

/// A 4×4 matrix by rows.
type Matrix = Seq<Seq<f64, 4>, 4>;

/// `rotate_about: (axis: (x, y, z), angle: degrees)`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisAngle {
    axis: V3,
    angle: f64,
}

/// A transform field, validated as soon as it is parsed so that an error
/// points at the field.
#[derive(Clone, Copy, Debug)]
struct Placed<K>(DAffine3, std::marker::PhantomData<K>);

/// How one kind of transform field is read and built.
trait TransformField {
    type Raw: for<'de> Deserialize<'de>;
    fn build(raw: Self::Raw) -> Result<DAffine3, GeomError>;
}

impl<'de, K: TransformField> Deserialize<'de> for Placed<K> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let raw = K::Raw::deserialize(d)?;
        K::build(raw).map(|a| Placed(a, std::marker::PhantomData)).map_err(|e| de::Error::custom(e.0))
    }
}

macro_rules! transform_field {
    ($name:ident, $raw:ty, |$x:ident| $build:expr) => {
        #[derive(Clone, Copy, Debug)]
        struct $name;
        impl TransformField for $name {
            type Raw = $raw;
            fn build($x: $raw) -> Result<DAffine3, GeomError> {
                $build
            }
        }
    };
}

transform_field!(MatrixField, Matrix, |m| transform::from_rows(m.0.map(|r| r.0)));
transform_field!(ScaleField, V3, |s| transform::scale(s.splat()));
transform_field!(MirrorField, V3, |n| transform::mirror(n.vector("mirror")?));
transform_field!(RotateField, V3, |r| transform::rotate_xyz(r.vector("rotate")?));
transform_field!(RotateAboutField, AxisAngle, |r| transform::rotate_axis(
    r.angle,
    r.axis.vector("rotate_about axis")?
));
transform_field!(TranslateField, V3, |t| transform::translate(t.vector("translate")?));

/// The fields every node takes, spelled out per variant (serde cannot
/// combine `flatten` with `deny_unknown_fields`).
macro_rules! node_struct {
    ($(#[$m:meta])* $name:ident { $($(#[$fm:meta])* $field:ident : $ty:ty),* $(,)? }) => {
        #[derive(Debug, Default, Deserialize)]
        #[serde(deny_unknown_fields)]
        $(#[$m])*
        struct $name {
            $($(#[$fm])* $field: $ty,)*
            #[serde(default)] name: Option<String>,
            #[serde(default)] material: Option<MaterialName>,
            #[serde(default)] matrix: Option<Placed<MatrixField>>,
            #[serde(default)] scale: Option<Placed<ScaleField>>,
            #[serde(default)] mirror: Option<Placed<MirrorField>>,
            #[serde(default)] rotate: Option<Placed<RotateField>>,
            #[serde(default)] rotate_about: Option<Placed<RotateAboutField>>,
            #[serde(default)] translate: Option<Placed<TranslateField>>,
        }
        impl $name {
            /// The node's `parent_from_local`: the fields in their fixed order.
            fn placement(&self) -> DAffine3 {
                [
                    self.translate.map(|p| p.0),
                    self.rotate_about.map(|p| p.0),
                    self.rotate.map(|p| p.0),
                    self.mirror.map(|p| p.0),
                    self.scale.map(|p| p.0),
                    self.matrix.map(|p| p.0),
                ]
                .into_iter()
                .flatten()
                .fold(DAffine3::IDENTITY, |acc, a| acc * a)
            }
        }
    };
}

node_struct!(#[serde(rename = "Sphere")] SphereDef { #[serde(default)] r: Option<Len>, #[serde(default)] d: Option<Len> });
node_struct!(#[serde(rename = "Box")] BoxDef { #[serde(default)] size: Option<V3>, #[serde(default)] center: bool });
node_struct!(#[serde(rename = "Cylinder")] CylinderDef {
    #[serde(default)] h: Option<Len>,
    #[serde(default)] r: Option<Len>,
    #[serde(default)] d: Option<Len>,
    #[serde(default)] center: bool,
});
node_struct!(#[serde(rename = "Cone")] ConeDef {
    #[serde(default)] h: Option<Len>,
    #[serde(default)] r1: Option<Radius>,
    #[serde(default)] r2: Option<Radius>,
    #[serde(default)] center: bool,
});
node_struct!(
    #[serde(rename = "Torus")]
    TorusDef { major: Len, minor: Len }
);
node_struct!(
    #[serde(rename = "Mesh")]
    MeshDef {
        file: String,
        #[serde(default)]
        allow_non_manifold: bool
    }
);
node_struct!(#[serde(rename = "Boolean")] BoolDef { #[serde(default)] children: Vec<RawNode> });

impl Drop for BoolDef {
    /// Drops deep trees without recursion.
    fn drop(&mut self) {
        let mut stack = std::mem::take(&mut self.children);
        while let Some(mut n) = stack.pop() {
            if let RawNode::Union(b) | RawNode::Intersection(b) | RawNode::Difference(b) = &mut n {
                stack.append(&mut b.def.children);
            }
        }
    }
}

/// A number checked as soon as it is parsed: finite, and `> 0` (`POSITIVE`)
/// or `>= 0`.
#[derive(Clone, Copy, Debug, Default)]
struct Checked<const POSITIVE: bool>(f64);

impl<'de, const POSITIVE: bool> Deserialize<'de> for Checked<POSITIVE> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let x = f64::deserialize(d)?;
        if !x.is_finite() {
            return Err(de::Error::custom(format!("expected a finite number, found {x}")));
        }
        match (POSITIVE, x) {
            (true, x) if x <= 0.0 => {
                Err(de::Error::custom(format!("expected a number greater than 0, found {x}")))
            }
            (false, x) if x < 0.0 => Err(de::Error::custom(format!("expected a number >= 0, found {x}"))),
            _ => Ok(Self(x)),
        }
    }
}

/// A length: finite and positive.
type Len = Checked<true>;
/// A radius that may be zero (a cone's apex).
type Radius = Checked<false>;

/// A checked primitive with its placement; built while parsing, so that
/// errors carry the parser's position.
#[derive(Debug)]
struct Leaf {
    prim: Primitive,
    parent_from_local: DAffine3,
    name: Option<String>,
    material: Option<u32>,
    /// Its ordinal among the file's primitives.
    ordinal: u32,
}

macro_rules! checked_leaf {
    ($ty:ident, $def:ident, $build:expr) => {
        #[derive(Debug)]
        struct $ty(Leaf);
        impl<'de> Deserialize<'de> for $ty {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let mut def = $def::deserialize(d)?;
                let prim: Result<Primitive, GeomError> = $build(&def);
                let prim = prim.map_err(|e| de::Error::custom(e.0))?;
                let (ordinal, stop) = CONTEXT.with_borrow_mut(|c| {
                    c.leaves += 1;
                    (c.leaves - 1, c.stop_at_leaf == Some(c.leaves - 1))
                });
                if stop {
                    return Err(de::Error::custom(PLACE_FOUND));
                }
                Ok($ty(Leaf {
                    ordinal,
                    prim,
                    parent_from_local: def.placement(),
                    name: def.name.take(),
                    material: def.material.map(|m| m.0),
                }))
            }
        }
    };
}

fn radius(r: Option<Len>, d: Option<Len>, what: &str) -> Result<f64, GeomError> {
    match (r, d) {
        (Some(_), Some(_)) => {
            Err(GeomError(format!("give the {what} radius `r` or the diameter `d`, not both")))
        }
        (Some(r), None) => Ok(r.0),
        (None, Some(d)) => Ok(d.0 / 2.0),
        (None, None) => Ok(1.0),
    }
}

checked_leaf!(Sphere, SphereDef, |s: &SphereDef| Primitive::sphere(radius(s.r, s.d, "sphere")?));
checked_leaf!(Cuboid, BoxDef, |b: &BoxDef| Primitive::cuboid(b.size.map_or(DVec3::ONE, V3::splat), b.center));
checked_leaf!(Cylinder, CylinderDef, |c: &CylinderDef| Primitive::cylinder(
    c.h.map_or(1.0, |h| h.0),
    radius(c.r, c.d, "cylinder")?,
    c.center
));
checked_leaf!(Cone, ConeDef, |c: &ConeDef| Primitive::cone(
    c.h.map_or(1.0, |h| h.0),
    c.r1.map_or(1.0, |r| r.0),
    c.r2.map_or(0.0, |r| r.0),
    c.center
));

checked_leaf!(Torus, TorusDef, |t: &TorusDef| Primitive::torus(t.major.0, t.minor.0));
checked_leaf!(Mesh, MeshDef, |m: &MeshDef| load_mesh(&m.file, m.allow_non_manifold));

/// Reads a mesh file named in the scene, relative to the scene's folder;
/// a file named twice (with the same flag) is read once.
fn load_mesh(file: &str, allow_non_manifold: bool) -> Result<Primitive, GeomError> {
    let path = CONTEXT.with_borrow(|c| c.base_dir.join(file));
    let key = (path.clone(), allow_non_manifold);
    if let Some(m) = CONTEXT.with_borrow(|c| c.meshes.get(&key).cloned()) {
        return Ok(Primitive::Mesh(m));
    }
    let mesh = crate::mesh::load_file(&path, allow_non_manifold)
        .map_err(|e| GeomError(format!("cannot use mesh `{file}`: {e}")))?;
    let mesh = MeshRef(std::sync::Arc::new(mesh));
    CONTEXT.with_borrow_mut(|c| c.meshes.insert(key, mesh.clone()));
    Ok(Primitive::Mesh(mesh))
}

/// A boolean node with its placement.
#[derive(Debug)]
struct Bool {
    def: BoolDef,
    parent_from_local: DAffine3,
}

impl<'de> Deserialize<'de> for Bool {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let def = BoolDef::deserialize(d)?;
        let parent_from_local = def.placement();
        Ok(Self { def, parent_from_local })
    }
}

/// A node of the file, as written.
#[derive(Debug, Deserialize)]
#[serde(rename = "Node")]
enum RawNode {
    Sphere(Sphere),
    Box(Cuboid),
    Cylinder(Cylinder),
    Cone(Cone),
    Torus(Torus),
    Mesh(Mesh),
    Union(Bool),
    Intersection(Bool),
    Difference(Bool),
}

/// Parses a RON file, a whole scene or a bare solid. `file` names the
/// source in messages; relative texture paths are read from its folder.
///
/// # Errors
/// Syntax errors, unknown fields, variants and names, out-of-range values
/// and unreadable textures, each with the line and column where the parser
/// found them.
pub fn parse_ron_scene(file: &str, text: &str) -> Result<SceneDesc, Error> {
    parse_until(file, text, None)
}

/// Where the `ordinal`-th primitive (from 0) of a RON file is written (the
/// end of its constructor, where the reader reports its other errors):
/// found by parsing the file again, up to that primitive, since the reader
/// keeps no positions. `None` if the file no longer has it.
#[must_use]
pub fn place_leaf(file: &str, text: &str, ordinal: u32) -> Option<SourcePos> {
    match parse_until(file, text, Some(ordinal)) {
        Err(Error::At { pos, message, .. }) if message == PLACE_FOUND => Some(pos),
        _ => None,
    }
}

/// [`parse_ron_scene`], stopping with [`PLACE_FOUND`] at the primitive
/// `stop_at_leaf` if given.
fn parse_until(file: &str, text: &str, stop_at_leaf: Option<u32>) -> Result<SceneDesc, Error> {
    let opts = ron::Options::default()
        .with_recursion_limit(STEPS_PER_NODE * MAX_DEPTH + SCENE_STEPS)
        .with_default_extension(ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES)
        .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    let located = |e: ron::error::SpannedError| {
        let pos = SourcePos::new(e.span.start.line as u32, e.span.start.col as u32);
        let msg = match &e.code {
            ron::Error::ExceededRecursionLimit => format!("the model nests deeper than {MAX_DEPTH} levels"),
            ron::Error::Eof => "expected a value or a closing bracket, found the end of the file".into(),
            // The reader's own messages say what it expected; add what is there.
            code @ (ron::Error::ExpectedFloat
            | ron::Error::ExpectedInteger
            | ron::Error::ExpectedBoolean
            | ron::Error::ExpectedMapColon
            | ron::Error::ExpectedComma
            | ron::Error::ExpectedIdentifier
            | ron::Error::ExpectedString
            | ron::Error::ExpectedArray
            | ron::Error::ExpectedArrayEnd
            | ron::Error::ExpectedMap
            | ron::Error::ExpectedMapEnd
            | ron::Error::ExpectedStructLike
            | ron::Error::ExpectedStructLikeEnd
            | ron::Error::TrailingCharacters) => format!("{code}, found {}", found_at(text, pos)),
            code => code.to_string(),
        };
        Error::at(file, pos, msg)
    };
    // First pass: the names of the scene's materials and textures, so that
    // references can be checked (with their position) in any order.
    // It reads the objects as `IgnoredAny`, which takes more recursion steps
    // per level than the typed reader (but less stack), so its cap is doubled.
    let names = match opts
        .clone()
        .with_recursion_limit(2 * (STEPS_PER_NODE * MAX_DEPTH + SCENE_STEPS))
        .from_str::<NamesFile>(text)
    {
        Ok(NamesFile::Scene(n)) => n,
        Err(e) if matches!(e.code, ron::Error::NoSuchEnumVariant { .. }) => Names::default(),
        Err(e) => return Err(located(e)),
    };
    let base_dir = std::path::Path::new(file).parent().map(std::path::Path::to_path_buf).unwrap_or_default();
    CONTEXT.with_borrow_mut(|c| {
        *c = Context {
            materials: names.materials.into_keys().collect(),
            textures: names.textures.into_keys().collect(),
            base_dir,
            meshes: Default::default(),
            leaves: 0,
            stop_at_leaf,
        };
    });
    let parsed = opts.from_str::<FileDef>(text);
    CONTEXT.with_borrow_mut(|c| *c = Context::default());
    let raw = parsed.map_err(located)?;
    match raw {
        FileDef::Scene(s) => Ok(s.into_desc(file)),
        FileDef::Sphere(x) => Ok(SceneDesc::from_model(convert(file, RawNode::Sphere(x)))),
        FileDef::Box(x) => Ok(SceneDesc::from_model(convert(file, RawNode::Box(x)))),
        FileDef::Cylinder(x) => Ok(SceneDesc::from_model(convert(file, RawNode::Cylinder(x)))),
        FileDef::Cone(x) => Ok(SceneDesc::from_model(convert(file, RawNode::Cone(x)))),
        FileDef::Torus(x) => Ok(SceneDesc::from_model(convert(file, RawNode::Torus(x)))),
        FileDef::Mesh(x) => Ok(SceneDesc::from_model(convert(file, RawNode::Mesh(x)))),
        FileDef::Union(x) => Ok(SceneDesc::from_model(convert(file, RawNode::Union(x)))),
        FileDef::Intersection(x) => Ok(SceneDesc::from_model(convert(file, RawNode::Intersection(x)))),
        FileDef::Difference(x) => Ok(SceneDesc::from_model(convert(file, RawNode::Difference(x)))),
    }
}

/// The token at `pos` in `text` (after any white space), quoted, for a
/// message: a string literal, a word or number, or one other character.
fn found_at(text: &str, pos: SourcePos) -> String {
    let line = text.split('\n').nth(pos.line.saturating_sub(1) as usize).unwrap_or("");
    let rest = line.chars().skip(pos.col.saturating_sub(1) as usize).collect::<String>();
    let rest = rest.trim_start();
    let word = |c: char| c.is_alphanumeric() || "_.+-".contains(c);
    let token = match rest.chars().next() {
        None if text.split('\n').skip(pos.line as usize).all(|l| l.trim().is_empty()) => {
            return "the end of the file".into();
        }
        None => return "the end of the line".into(),
        Some('"') => rest[1..].find('"').map_or(rest, |end| &rest[..end + 2]),
        Some(c) if word(c) => rest.split(|c| !word(c)).next().unwrap_or(rest),
        Some(c) => &rest[..c.len_utf8()],
    };
    format!("`{token}`")
}

/// Parses a RON model: a bare solid, or the union of a scene's objects.
///
/// # Errors
/// As [`parse_ron_scene`].
pub fn parse_ron(file: &str, text: &str) -> Result<Model, Error> {
    parse_ron_scene(file, text).map(|d| d.union_model())
}

/// Converts a parsed tree into a model, without recursion.
fn convert(file: &str, raw: RawNode) -> Model {
    let mut model = Model::new(file);
    // Convert without recursion: (node, parent index).
    let mut stack: Vec<(RawNode, Option<usize>)> = vec![(raw, None)];
    while let Some((mut node, parent)) = stack.pop() {
        let op = match node {
            RawNode::Intersection(_) => BoolOp::Intersection,
            RawNode::Difference(_) => BoolOp::Difference,
            _ => BoolOp::Union,
        };
        let (kind, pos, parent_from_local, name, material, children) = match &mut node {
            RawNode::Sphere(Sphere(l))
            | RawNode::Box(Cuboid(l))
            | RawNode::Cylinder(Cylinder(l))
            | RawNode::Cone(Cone(l))
            | RawNode::Torus(Torus(l))
            | RawNode::Mesh(Mesh(l)) => (
                NodeKind::Primitive(l.prim.clone()),
                SourcePos::ron_leaf(l.ordinal),
                l.parent_from_local,
                l.name.take(),
                l.material,
                Vec::new(),
            ),
            RawNode::Union(b) | RawNode::Intersection(b) | RawNode::Difference(b) => (
                NodeKind::Bool(op),
                SourcePos::default(),
                b.parent_from_local,
                b.def.name.take(),
                b.def.material.map(|m| m.0),
                std::mem::take(&mut b.def.children),
            ),
        };
        let mut n = ModelNode::new(kind, pos);
        n.parent_from_local = parent_from_local;
        n.name = name;
        n.material = material;
        let id = model.push(n);
        match parent {
            Some(p) => model.add_child(p, id),
            None => model.root = Some(id),
        }
        // Pushed reversed, so that children pop, and are added, in file order.
        for c in children.into_iter().rev() {
            stack.push((c, Some(id)));
        }
    }
    model
}

// ---------------------------------------------------------------------------
// Scenes: camera, lights, materials, textures and objects.

/// What the second pass needs to check references: the names defined by
/// the scene (sorted, so a name's index is its id) and where files are.
#[derive(Debug, Default)]
struct Context {
    materials: Vec<String>,
    textures: Vec<String>,
    base_dir: std::path::PathBuf,
    /// Meshes read so far, by path and flag.
    meshes: std::collections::HashMap<(std::path::PathBuf, bool), MeshRef>,
    /// Primitives parsed so far (each one's ordinal, for its place).
    leaves: u32,
    /// The ordinal of the primitive at which to stop with [`PLACE_FOUND`],
    /// when [`place_leaf`] reads the file again.
    stop_at_leaf: Option<u32>,
}

/// The message of the error [`place_leaf`] provokes to learn where the
/// parser is (no user-facing message is ever this).
const PLACE_FOUND: &str = "\u{0}place found";

thread_local! {
    static CONTEXT: std::cell::RefCell<Context> = std::cell::RefCell::default();
}

/// The first pass reads only the names.
#[derive(Debug, Deserialize)]
enum NamesFile {
    Scene(Names),
}

#[derive(Debug, Default, Deserialize)]
struct Names {
    #[serde(default)]
    materials: BTreeMap<String, de::IgnoredAny>,
    #[serde(default)]
    textures: BTreeMap<String, de::IgnoredAny>,
}

/// A reference to a named entry, resolved to its index while parsing.
fn resolve<E: de::Error>(name: &str, what: &str, names: &[String]) -> Result<u32, E> {
    match names.binary_search_by(|n| n.as_str().cmp(name)) {
        Ok(i) => Ok(i as u32),
        Err(_) if names.is_empty() => {
            Err(E::custom(format!("unknown {what} `{name}`: the scene defines no {what}s")))
        }
        Err(_) => Err(E::custom(format!(
            "unknown {what} `{name}`: expected one of {}",
            names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
        ))),
    }
}

/// A reference by name, resolved to its index as it is parsed: to a
/// material (`MATERIAL`, `material: "name"` on a node) or to a texture
/// (`texture: "name"` in a material).
#[derive(Clone, Copy, Debug)]
struct NameRef<const MATERIAL: bool>(u32);

type MaterialName = NameRef<true>;
type TextureName = NameRef<false>;

impl<'de, const MATERIAL: bool> Deserialize<'de> for NameRef<MATERIAL> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        CONTEXT
            .with_borrow(|c| {
                if MATERIAL {
                    resolve(&name, "material", &c.materials)
                } else {
                    resolve(&name, "texture", &c.textures)
                }
            })
            .map(Self)
    }
}

/// A number in `[lo, hi]`, checked as it is parsed (`HI_OPEN`: below `hi`).
#[derive(Clone, Copy, Debug)]
struct Ranged<const LO: i64, const HI: i64, const HI_OPEN: bool>(f64);

impl<'de, const LO: i64, const HI: i64, const HI_OPEN: bool> Deserialize<'de> for Ranged<LO, HI, HI_OPEN> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let x = f64::deserialize(d)?;
        let (lo, hi) = (LO as f64, HI as f64);
        let ok = x >= lo && if HI_OPEN { x < hi } else { x <= hi };
        if ok {
            Ok(Self(x))
        } else {
            let close = if HI_OPEN { ")" } else { "]" };
            Err(de::Error::custom(format!("expected a number in [{lo}, {hi}{close}, found {x}")))
        }
    }
}

/// A share: a number in `[0, 1]`.
type Unit = Ranged<0, 1, false>;
/// A light's intensity.
type Intensity = Ranged<0, 1_000_000, false>;

/// A colour `(r, g, b)`, each in `[0, 1]` (linear).
#[derive(Clone, Copy, Debug)]
struct Color(DVec3);

impl<'de> Deserialize<'de> for Color {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = V3::deserialize(d)?.vector("a colour").map_err(|e| de::Error::custom(e.0))?;
        if v.cmpge(DVec3::ZERO).all() && v.cmple(DVec3::ONE).all() {
            Ok(Self(v))
        } else {
            Err(de::Error::custom(format!("expected a colour (r, g, b) with each in [0, 1], found {v}")))
        }
    }
}

/// A pair `(u, v)` of finite numbers.
#[derive(Clone, Copy, Debug)]
struct Pair(DVec2);

impl<'de> Deserialize<'de> for Pair {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let Seq([u, v]) = Seq::<f64, 2>::deserialize(d)?;
        if u.is_finite() && v.is_finite() {
            Ok(Self(DVec2::new(u, v)))
        } else {
            Err(de::Error::custom(format!("expected finite numbers, found ({u}, {v})")))
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename = "Material")]
struct MaterialDef {
    #[serde(default)]
    color: Option<Color>,
    #[serde(default)]
    texture: Option<TextureName>,
    #[serde(default)]
    mapping: Option<Mapping>,
    #[serde(default)]
    uv_scale: Option<Pair>,
    #[serde(default)]
    uv_offset: Option<Pair>,
    #[serde(default)]
    ambient: Option<Unit>,
    #[serde(default)]
    diffuse: Option<Unit>,
    #[serde(default)]
    phong: Option<Unit>,
    #[serde(default)]
    phong_size: Option<Len>,
    #[serde(default)]
    reflect: Option<Unit>,
    #[serde(default)]
    transmit: Option<Unit>,
    #[serde(default)]
    ior: Option<Ranged<1, 10, false>>,
    #[serde(default)]
    fresnel: bool,
}

/// A material, checked as it is parsed.
#[derive(Debug)]
struct MaterialChecked(Material);

impl<'de> Deserialize<'de> for MaterialChecked {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let m = MaterialDef::deserialize(d)?;
        if m.color.is_some() && m.texture.is_some() {
            return Err(de::Error::custom("give a material `color` or a `texture`, not both"));
        }
        if m.texture.is_none() && (m.mapping.is_some() || m.uv_scale.is_some() || m.uv_offset.is_some()) {
            return Err(de::Error::custom("`mapping`, `uv_scale` and `uv_offset` need a `texture`"));
        }
        let dflt = Material::default();
        let mat = Material {
            color: m.color.map_or(dflt.color, |c| c.0),
            texture: m.texture.map(|t| t.0),
            mapping: m.mapping.unwrap_or_default(),
            uv_scale: m.uv_scale.map_or(dflt.uv_scale, |p| p.0),
            uv_offset: m.uv_offset.map_or(dflt.uv_offset, |p| p.0),
            ambient: m.ambient.map_or(dflt.ambient, |x| x.0),
            diffuse: m.diffuse.map_or(dflt.diffuse, |x| x.0),
            phong: m.phong.map_or(dflt.phong, |x| x.0),
            phong_size: m.phong_size.map_or(dflt.phong_size, |x| x.0),
            reflect: m.reflect.map_or(dflt.reflect, |x| x.0),
            transmit: m.transmit.map_or(dflt.transmit, |x| x.0),
            ior: m.ior.map_or(dflt.ior, |x| x.0),
            fresnel: m.fresnel,
        };
        if mat.reflect + mat.transmit > 1.0 {
            return Err(de::Error::custom(format!(
                "`reflect` + `transmit` must be at most 1, found {} + {}",
                mat.reflect, mat.transmit
            )));
        }
        Ok(Self(mat))
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
enum TextureDef {
    Checker { a: Color, b: Color },
    Stripes { a: Color, b: Color },
    Image { file: ImageFile },
}

/// An image file named in a texture, read (relative to the scene's folder)
/// as soon as its name is parsed, so that errors point at the name.
#[derive(Debug)]
struct ImageFile(ImageTexture);

impl<'de> Deserialize<'de> for ImageFile {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let file = String::deserialize(d)?;
        let path = CONTEXT.with_borrow(|c| c.base_dir.join(&file));
        ImageTexture::load(&path).map(Self).map_err(de::Error::custom)
    }
}

/// A texture; image files are read (relative to the scene's folder) as
/// they are parsed, so an unreadable one is reported where it is named.
#[derive(Debug)]
struct TextureChecked(Texture);

impl<'de> Deserialize<'de> for TextureChecked {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Ok(Self(match TextureDef::deserialize(d)? {
            TextureDef::Checker { a, b } => Texture::Checker { a: a.0, b: b.0 },
            TextureDef::Stripes { a, b } => Texture::Stripes { a: a.0, b: b.0 },
            TextureDef::Image { file } => Texture::Image(file.0),
        }))
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
enum LightDef {
    Point {
        position: V3,
        #[serde(default)]
        color: Option<Color>,
        #[serde(default)]
        intensity: Option<Intensity>,
        #[serde(default)]
        shadows: Option<bool>,
    },
    Directional {
        direction: V3,
        #[serde(default)]
        color: Option<Color>,
        #[serde(default)]
        intensity: Option<Intensity>,
        #[serde(default)]
        shadows: Option<bool>,
    },
}

#[derive(Debug)]
struct LightChecked(Light);

impl<'de> Deserialize<'de> for LightChecked {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let err = |e: GeomError| de::Error::custom(e.0);
        let (kind, color, intensity, shadows) = match LightDef::deserialize(d)? {
            LightDef::Point { position, color, intensity, shadows } => (
                LightKind::Point { position: position.vector("position").map_err(err)? },
                color,
                intensity,
                shadows,
            ),
            LightDef::Directional { direction, color, intensity, shadows } => {
                let v = direction.vector("direction").map_err(err)?;
                let Some(direction) = v.try_normalize() else {
                    return Err(de::Error::custom(format!(
                        "a light's direction must not be zero, found {v}"
                    )));
                };
                (LightKind::Directional { direction }, color, intensity, shadows)
            }
        };
        let radiance = color.map_or(DVec3::ONE, |c| c.0) * intensity.map_or(1.0, |i| i.0);
        Ok(Self(Light { kind, radiance, shadows: shadows.unwrap_or(true) }))
    }
}

/// The largest image side a scene or command line may ask for.
pub const MAX_IMAGE_SIDE: u32 = 16_384;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename = "Camera")]
struct CameraDef {
    #[serde(default)]
    eye: Option<V3>,
    #[serde(default)]
    look_at: Option<V3>,
    #[serde(default)]
    up: Option<V3>,
    #[serde(default)]
    fov: Option<FieldOfView>,
    #[serde(default)]
    hfov: Option<FieldOfView>,
    #[serde(default)]
    width: Option<ImageSide<true>>,
    #[serde(default)]
    height: Option<ImageSide<false>>,
}

/// A field of view in degrees, above 0 and below 180, checked as parsed.
#[derive(Clone, Copy, Debug)]
struct FieldOfView(f64);

impl<'de> Deserialize<'de> for FieldOfView {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let x = f64::deserialize(d)?;
        if x > 0.0 && x < 180.0 {
            Ok(Self(x))
        } else {
            Err(de::Error::custom(format!(
                "the field of view must be above 0 and below 180 degrees, found {x}"
            )))
        }
    }
}

/// An image side in pixels (`WIDTH`: the width, else the height), 1 to
/// [`MAX_IMAGE_SIDE`], checked as parsed.
#[derive(Clone, Copy, Debug)]
struct ImageSide<const WIDTH: bool>(u32);

impl<'de, const WIDTH: bool> Deserialize<'de> for ImageSide<WIDTH> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let n = u64::deserialize(d)?;
        let what = if WIDTH { "width" } else { "height" };
        match u32::try_from(n) {
            Ok(s) if (1..=MAX_IMAGE_SIDE).contains(&s) => Ok(Self(s)),
            _ => Err(de::Error::custom(format!("the image {what} must be 1 to {MAX_IMAGE_SIDE}, found {n}"))),
        }
    }
}

#[derive(Debug)]
struct CameraChecked(CameraSpec);

impl<'de> Deserialize<'de> for CameraChecked {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let c = CameraDef::deserialize(d)?;
        let err = |e: GeomError| de::Error::custom(e.0);
        let vec = |v: Option<V3>, what| v.map(|v| v.vector(what)).transpose().map_err(err);
        let (eye, look_at) = (vec(c.eye, "eye")?, vec(c.look_at, "look_at")?);
        let up = vec(c.up, "up")?.unwrap_or(DVec3::Z);
        let fov = match (c.fov, c.hfov) {
            (Some(_), Some(_)) => {
                return Err(de::Error::custom("give the vertical `fov` or the horizontal `hfov`, not both"));
            }
            (_, Some(h)) => Fov::Horizontal(h.0),
            (Some(v), None) => Fov::Vertical(v.0),
            (None, None) => Fov::Vertical(DEFAULT_FOV),
        };
        let (width, height) =
            (c.width.map_or(DEFAULT_SIZE.0, |s| s.0), c.height.map_or(DEFAULT_SIZE.1, |s| s.0));
        if u64::from(width) * u64::from(height) > MAX_PIXELS {
            return Err(de::Error::custom(format!(
                "{width}x{height} is {} pixels, more than the supported {MAX_PIXELS}",
                u64::from(width) * u64::from(height)
            )));
        }
        if let (Some(e), Some(l)) = (eye, look_at) {
            let view = l - e;
            if view.length() == 0.0 {
                return Err(de::Error::custom("the camera's `eye` and `look_at` must differ"));
            }
            if view.cross(up).length() <= 1e-9 * view.length() * up.length() {
                return Err(de::Error::custom(
                    "the camera's `up` must not be parallel to its view direction",
                ));
            }
        }
        if up.length() == 0.0 {
            return Err(de::Error::custom("the camera's `up` must not be zero"));
        }
        Ok(Self(CameraSpec { eye, look_at, up, fov, width, height }))
    }
}

/// The deepest recursion a scene's `max_depth` may ask for.
#[derive(Clone, Copy, Debug)]
struct TraceDepth(u32);

impl<'de> Deserialize<'de> for TraceDepth {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let n = u32::deserialize(d)?;
        if n <= MAX_TRACE_DEPTH {
            Ok(Self(n))
        } else {
            Err(de::Error::custom(format!("`max_depth` must be at most {MAX_TRACE_DEPTH}, found {n}")))
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename = "Scene")]
struct SceneDef {
    #[serde(default)]
    camera: Option<CameraChecked>,
    #[serde(default)]
    lights: Option<Vec<LightChecked>>,
    #[serde(default)]
    ambient: Option<Color>,
    #[serde(default)]
    background: Option<Color>,
    #[serde(default)]
    max_depth: Option<TraceDepth>,
    #[serde(default)]
    cut_faces: Option<CutFaces>,
    #[serde(default)]
    textures: BTreeMap<String, TextureChecked>,
    #[serde(default)]
    materials: BTreeMap<String, MaterialChecked>,
    #[serde(default)]
    objects: Vec<RawNode>,
}

impl SceneDef {
    fn into_desc(self, file: &str) -> SceneDesc {
        SceneDesc {
            camera: self.camera.map(|c| c.0),
            lights: self.lights.map(|l| l.into_iter().map(|l| l.0).collect()),
            ambient: self.ambient.map(|c| c.0),
            background: self.background.map(|c| c.0),
            max_depth: self.max_depth.map(|d| d.0),
            cut_faces: self.cut_faces.unwrap_or_default(),
            materials: self.materials.into_values().map(|m| m.0).collect(),
            textures: self.textures.into_values().map(|t| t.0).collect(),
            objects: self.objects.into_iter().map(|o| convert(file, o)).collect(),
            is_scene: true,
            source: file.to_owned(),
        }
    }
}

/// A file: a scene, or a bare solid.
#[derive(Debug, Deserialize)]
#[serde(rename = "File")]
enum FileDef {
    Scene(SceneDef),
    Sphere(Sphere),
    Box(Cuboid),
    Cylinder(Cylinder),
    Cone(Cone),
    Torus(Torus),
    Mesh(Mesh),
    Union(Bool),
    Intersection(Bool),
    Difference(Bool),
}
