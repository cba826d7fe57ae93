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

use glam::{DAffine3, DVec3};
use serde::Deserialize;
use serde::de::{self, Deserializer, SeqAccess, Visitor};

use crate::error::{Error, GeomError, SourcePos};
use crate::model::{BoolOp, Model, ModelNode, NodeKind, Primitive};
use crate::transform;

/// How deep a RON model may nest, in nodes. Deeper files are refused with
/// an error rather than risking the parser's stack (see [`crate::load`]).
pub const MAX_DEPTH: usize = 100_000;

/// The parser counts several recursion steps per node (the variant, the
/// struct, the `children` list, the element): its limit is this many per node.
const STEPS_PER_NODE: usize = 6;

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
                Ok($ty(Leaf { prim, parent_from_local: def.placement(), name: def.name.take() }))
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
    Union(Bool),
    Intersection(Bool),
    Difference(Bool),
}

/// Parses a RON model. `file` names the source in messages.
///
/// # Errors
/// Syntax errors, unknown fields and variants, and out-of-range values, each
/// with the line and column where the parser found them.
pub fn parse_ron(file: &str, text: &str) -> Result<Model, Error> {
    let opts = ron::Options::default()
        .with_recursion_limit(STEPS_PER_NODE * MAX_DEPTH)
        .with_default_extension(ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES)
        .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    let raw: RawNode = opts.from_str(text).map_err(|e| {
        let pos = SourcePos::new(e.span.start.line as u32, e.span.start.col as u32);
        let msg = match &e.code {
            ron::Error::ExceededRecursionLimit => format!("the model nests deeper than {MAX_DEPTH} levels"),
            code => code.to_string(),
        };
        Error::at(file, pos, msg)
    })?;
    let mut model = Model::new(file);
    // Convert without recursion: (node, parent index).
    let mut stack: Vec<(RawNode, Option<usize>)> = vec![(raw, None)];
    while let Some((mut node, parent)) = stack.pop() {
        let (kind, parent_from_local, name, children) = match &mut node {
            RawNode::Sphere(Sphere(l))
            | RawNode::Box(Cuboid(l))
            | RawNode::Cylinder(Cylinder(l))
            | RawNode::Cone(Cone(l)) => {
                (NodeKind::Primitive(l.prim), l.parent_from_local, l.name.take(), Vec::new())
            }
            RawNode::Union(b) => (
                NodeKind::Bool(BoolOp::Union),
                b.parent_from_local,
                b.def.name.take(),
                std::mem::take(&mut b.def.children),
            ),
            RawNode::Intersection(b) => (
                NodeKind::Bool(BoolOp::Intersection),
                b.parent_from_local,
                b.def.name.take(),
                std::mem::take(&mut b.def.children),
            ),
            RawNode::Difference(b) => (
                NodeKind::Bool(BoolOp::Difference),
                b.parent_from_local,
                b.def.name.take(),
                std::mem::take(&mut b.def.children),
            ),
        };
        let mut n = ModelNode::new(kind, SourcePos::default());
        n.parent_from_local = parent_from_local;
        n.name = name;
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
    Ok(model)
}
