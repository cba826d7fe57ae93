//! The model as read from a file: a tree of primitives, booleans and
//! transforms, before it is compiled into a [`Solid`](crate::csg::Solid).
//!
//! The tree is stored flat (an arena of nodes that refer to their children by
//! index) so that models nested hundreds of thousands of levels deep can be
//! built, walked and dropped without recursion.

use std::sync::Arc;

use glam::{DAffine3, DVec3};

use crate::error::{GeomError, SourcePos};
use crate::mesh::trimesh::TriMesh;

/// A shared, checked triangle mesh. Two are equal when they are the same
/// mesh (the same allocation), which is what copies of a model share.
#[derive(Clone)]
pub struct MeshRef(pub Arc<TriMesh>);

impl PartialEq for MeshRef {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

impl std::fmt::Debug for MeshRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Mesh({} triangles)", self.0.triangles().len())
    }
}

impl std::ops::Deref for MeshRef {
    type Target = TriMesh;
    fn deref(&self) -> &TriMesh {
        &self.0
    }
}

/// A primitive in its own local frame, with validated dimensions.
#[derive(Clone, Debug, PartialEq)]
pub enum Primitive {
    /// A ball of radius `r` about the origin.
    Sphere {
        /// Radius, > 0.
        r: f64,
    },
    /// An axis-aligned box from `min` to `max`.
    Cuboid {
        /// Low corner.
        min: DVec3,
        /// High corner, > `min` on every axis.
        max: DVec3,
    },
    /// A cylinder about +z, from `z0` to `z1`.
    Cylinder {
        /// Radius, > 0.
        r: f64,
        /// Bottom.
        z0: f64,
        /// Top, > `z0`.
        z1: f64,
    },
    /// A cone or frustum about +z, radius `r0` at `z0` and `r1` at `z1`.
    /// One radius may be zero (an apex); not both.
    Cone {
        /// Bottom radius, >= 0.
        r0: f64,
        /// Top radius, >= 0.
        r1: f64,
        /// Bottom.
        z0: f64,
        /// Top, > `z0`.
        z1: f64,
    },
    /// A ring torus about +z centred at the origin: the points with
    /// `(√(x² + y²) − major)² + z² <= minor²`. Not convex: a line is inside
    /// it along two intervals at most.
    Torus {
        /// Radius of the tube's centre circle, > `minor`.
        major: f64,
        /// Radius of the tube, > 0.
        minor: f64,
    },
    /// A closed triangle mesh, not necessarily convex.
    Mesh(MeshRef),
}

fn positive(what: &str, x: f64) -> Result<f64, GeomError> {
    if !x.is_finite() {
        return Err(GeomError(format!("{what} must be a finite number, found {x}")));
    }
    if x <= 0.0 {
        return Err(GeomError(format!("{what} must be greater than 0, found {x}")));
    }
    Ok(x)
}

impl Primitive {
    /// A sphere of radius `r`.
    ///
    /// # Errors
    /// If `r` is not a finite positive number.
    pub fn sphere(r: f64) -> Result<Self, GeomError> {
        Ok(Self::Sphere { r: positive("sphere radius", r)? })
    }

    /// A box of `size`, with a corner at the origin or centred on it.
    ///
    /// # Errors
    /// If a side is not a finite positive number.
    pub fn cuboid(size: DVec3, center: bool) -> Result<Self, GeomError> {
        for (axis, s) in ["x", "y", "z"].iter().zip(size.to_array()) {
            positive(&format!("box size along {axis}"), s)?;
        }
        let min = if center { -size * 0.5 } else { DVec3::ZERO };
        Ok(Self::Cuboid { min, max: min + size })
    }

    /// A cylinder of height `h` and radius `r` along +z, from z = 0 or centred.
    ///
    /// # Errors
    /// If `h` or `r` is not a finite positive number.
    pub fn cylinder(h: f64, r: f64, center: bool) -> Result<Self, GeomError> {
        let h = positive("cylinder height", h)?;
        let r = positive("cylinder radius", r)?;
        let z0 = if center { -h / 2.0 } else { 0.0 };
        Ok(Self::Cylinder { r, z0, z1: z0 + h })
    }

    /// A cone or frustum of height `h`, bottom radius `r0`, top radius `r1`.
    /// Equal radii give a cylinder.
    ///
    /// # Errors
    /// If `h` is not finite and positive, a radius is negative or not
    /// finite, or both radii are zero.
    pub fn cone(h: f64, r0: f64, r1: f64, center: bool) -> Result<Self, GeomError> {
        let h = positive("cone height", h)?;
        for (what, r) in [("cone bottom radius", r0), ("cone top radius", r1)] {
            if !r.is_finite() || r < 0.0 {
                return Err(GeomError(format!("{what} must be a finite number >= 0, found {r}")));
            }
        }
        if r0 == 0.0 && r1 == 0.0 {
            return Err(GeomError("a cone needs a radius greater than 0 at one end at least".into()));
        }
        if r0 == r1 {
            return Self::cylinder(h, r0, center);
        }
        let z0 = if center { -h / 2.0 } else { 0.0 };
        Ok(Self::Cone { r0, r1, z0, z1: z0 + h })
    }

    /// A ring torus about +z: tube radius `minor` around the circle of
    /// radius `major` in the z = 0 plane.
    ///
    /// # Errors
    /// If a radius is not a finite positive number, or `minor >= major`
    /// (a horn or spindle torus, whose tube reaches or crosses the axis).
    pub fn torus(major: f64, minor: f64) -> Result<Self, GeomError> {
        let major = positive("torus major radius", major)?;
        let minor = positive("torus minor radius", minor)?;
        if minor >= major {
            return Err(GeomError(format!(
                "torus minor radius {minor} must be less than its major radius {major}: horn and \
                 spindle tori (minor >= major) are not supported"
            )));
        }
        Ok(Self::Torus { major, minor })
    }

    /// The short name of the primitive's kind, as used in leaf labels.
    #[must_use]
    pub fn kind_name(&self) -> &'static str {
        match self {
            Self::Sphere { .. } => "sphere",
            Self::Cuboid { .. } => "box",
            Self::Cylinder { .. } => "cylinder",
            Self::Cone { .. } => "cone",
            Self::Torus { .. } => "torus",
            Self::Mesh(_) => "mesh",
        }
    }

    /// Whether the primitive is convex: a line is inside it along one
    /// interval at most.
    #[must_use]
    pub fn is_convex(&self) -> bool {
        !matches!(self, Self::Mesh(_) | Self::Torus { .. })
    }
}

/// A boolean operation over a node's children.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BoolOp {
    /// Points in any child.
    Union,
    /// Points in every child.
    Intersection,
    /// Points in the first child and in no other.
    Difference,
}

/// What a node is.
#[derive(Clone, Debug, PartialEq)]
pub enum NodeKind {
    /// A leaf.
    Primitive(Primitive),
    /// A boolean of the children. A union with no children is empty; so is a
    /// group, which is a union.
    Bool(BoolOp),
}

/// An RGBA colour, each channel in `[0, 1]`.
pub type Rgba = [f64; 4];

/// One node of a [`Model`].
#[derive(Clone, Debug, PartialEq)]
pub struct ModelNode {
    /// What the node is.
    pub kind: NodeKind,
    /// Maps the node's local frame into its parent's frame.
    pub parent_from_local: DAffine3,
    /// An optional name given by the user.
    pub name: Option<String>,
    /// An optional colour (OpenSCAD's `color()`), kept for rendering.
    pub color: Option<Rgba>,
    /// An optional material, as an index into the scene's material table
    /// (the kernel only passes it down to the leaves).
    pub material: Option<u32>,
    /// Where the node was written.
    pub pos: SourcePos,
    /// The children, as indices into [`Model::nodes`].
    pub children: Vec<usize>,
}

impl ModelNode {
    /// A node of `kind` at `pos` with no transform, name, colour or children.
    #[must_use]
    pub fn new(kind: NodeKind, pos: SourcePos) -> Self {
        Self {
            kind,
            parent_from_local: DAffine3::IDENTITY,
            name: None,
            color: None,
            material: None,
            pos,
            children: Vec::new(),
        }
    }
}

/// A model: a tree of [`ModelNode`]s stored flat, with a root.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Model {
    /// Every node; children refer to each other by index.
    pub nodes: Vec<ModelNode>,
    /// The root node, or `None` for an empty model.
    pub root: Option<usize>,
    /// The name of the file it came from, for messages.
    pub source: String,
}

impl Model {
    /// An empty model read from `source`.
    #[must_use]
    pub fn new(source: impl Into<String>) -> Self {
        Self { nodes: Vec::new(), root: None, source: source.into() }
    }

    /// Adds a node and returns its index.
    pub fn push(&mut self, node: ModelNode) -> usize {
        self.nodes.push(node);
        self.nodes.len() - 1
    }

    /// Appends `child` to the children of `parent`.
    pub fn add_child(&mut self, parent: usize, child: usize) {
        self.nodes[parent].children.push(child);
    }
}
