//! What a scene holds: camera, lights, materials, textures, background and
//! one or more solids. The readers produce a [`SceneDesc`]; [`Scene::build`]
//! compiles its solids and fills in every default.

use glam::{DAffine3, DVec2, DVec3};

use crate::aabb::Aabb;
use crate::csg::{MaterialRef, Solid};
use crate::error::{Error, SourcePos};
use crate::model::{BoolOp, Model, ModelNode, NodeKind, Primitive, Rgba};
use crate::render::camera::CameraSpec;
use crate::render::texture::{Mapping, Texture, srgb_to_linear};

/// The most bounces a scene may ask for: deeper recursion is refused, so a
/// scene cannot exhaust the stack.
pub const MAX_TRACE_DEPTH: u32 = 64;

/// A surface's appearance: a colour or texture, and a finish.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Base colour (linear RGB) when there is no texture.
    pub color: DVec3,
    /// A texture, as an index into [`Scene::textures`], replacing `color`.
    pub texture: Option<u32>,
    /// How hit points find their texture coordinates.
    pub mapping: Mapping,
    /// Texture coordinates are `uv × uv_scale + uv_offset`.
    pub uv_scale: DVec2,
    /// See `uv_scale`.
    pub uv_offset: DVec2,
    /// The share of the ambient light reflected.
    pub ambient: f64,
    /// The Lambert (cosine) coefficient.
    pub diffuse: f64,
    /// The Phong highlight's strength.
    pub phong: f64,
    /// The Phong exponent: larger is a smaller, sharper highlight.
    pub phong_size: f64,
    /// Mirror reflectance.
    pub reflect: f64,
    /// The share of light passed through (refracted).
    pub transmit: f64,
    /// Index of refraction of the solid's inside.
    pub ior: f64,
    /// Weight reflection and refraction by Schlick's Fresnel term.
    pub fresnel: bool,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            color: DVec3::splat(0.8),
            texture: None,
            mapping: Mapping::Planar,
            uv_scale: DVec2::ONE,
            uv_offset: DVec2::ZERO,
            ambient: 0.1,
            diffuse: 0.7,
            phong: 0.0,
            phong_size: 40.0,
            reflect: 0.0,
            transmit: 0.0,
            ior: 1.0,
            fresnel: false,
        }
    }
}

/// Where a light is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LightKind {
    /// A point light at a position (w = 1). Its light does not fall off.
    Point {
        /// The position.
        position: DVec3,
    },
    /// A light at infinity (w = 0), shining along a direction.
    Directional {
        /// The direction the light travels, unit length.
        direction: DVec3,
    },
}

/// A light source.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// Point or directional.
    pub kind: LightKind,
    /// Colour times intensity, linear RGB.
    pub radiance: DVec3,
    /// Whether it casts shadows.
    pub shadows: bool,
}

/// Which material the faces cut by a difference show.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize)]
pub enum CutFaces {
    /// The cutter's own material, as in POV-Ray.
    #[default]
    Cutter,
    /// The material of the difference's first operand.
    Host,
}

/// A scene as read, before its solids are compiled.
#[derive(Clone, Debug, Default)]
pub struct SceneDesc {
    /// The camera; `None` frames the objects.
    pub camera: Option<CameraSpec>,
    /// The lights; `None` gives one default light.
    pub lights: Option<Vec<Light>>,
    /// The ambient light's colour.
    pub ambient: Option<DVec3>,
    /// The colour of rays that hit nothing.
    pub background: Option<DVec3>,
    /// The most bounces of reflection and refraction.
    pub max_depth: Option<u32>,
    /// What cut faces show.
    pub cut_faces: CutFaces,
    /// The material table ([`crate::model::ModelNode::material`] indexes it).
    pub materials: Vec<Material>,
    /// The texture table.
    pub textures: Vec<Texture>,
    /// The solids.
    pub objects: Vec<Model>,
    /// True for a file that is a whole scene; a bare solid gets a ground.
    pub is_scene: bool,
    /// The file it came from, for messages.
    pub source: String,
}

impl SceneDesc {
    /// A scene holding one model and nothing else: every default applies,
    /// including a ground.
    #[must_use]
    pub fn from_model(model: Model) -> Self {
        Self { source: model.source.clone(), objects: vec![model], ..Self::default() }
    }

    /// All objects as one model: their union (for the kernel's queries).
    #[must_use]
    pub fn union_model(&self) -> Model {
        if self.objects.len() == 1 {
            return self.objects[0].clone();
        }
        let mut out = Model::new(self.source.clone());
        let root = out.push(ModelNode::new(NodeKind::Bool(BoolOp::Union), SourcePos::default()));
        out.root = Some(root);
        for m in &self.objects {
            let base = out.nodes.len();
            for n in &m.nodes {
                let mut n = n.clone();
                for c in &mut n.children {
                    *c += base;
                }
                out.nodes.push(n);
            }
            if let Some(r) = m.root {
                out.add_child(root, base + r);
            }
        }
        out
    }
}

/// One compiled solid of a scene.
#[derive(Clone, Debug)]
pub struct Object {
    /// The solid.
    pub solid: Solid,
    /// False for the default ground, which the default camera does not frame.
    pub framed: bool,
}

/// A scene ready to render.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The camera as given (framing is resolved per image size).
    pub camera: Option<CameraSpec>,
    /// The lights.
    pub lights: Vec<Light>,
    /// The ambient light's colour.
    pub ambient: DVec3,
    /// The colour of rays that hit nothing.
    pub background: DVec3,
    /// The most bounces of reflection and refraction.
    pub max_depth: u32,
    /// What cut faces show.
    pub cut_faces: CutFaces,
    /// Materials; leaves without one use [`Scene::default_material`].
    pub materials: Vec<Material>,
    /// The material of leaves that have none.
    pub default_material: Material,
    /// Textures.
    pub textures: Vec<Texture>,
    /// The solids.
    pub objects: Vec<Object>,
    /// The file it came from.
    pub source: String,
}

/// The ground under a bare model: this many times the model's diagonal
/// across, so that it reaches the horizon of the default camera.
const GROUND_SPAN: f64 = 40.0;
/// The ground's thickness, as a share of the model's diagonal.
const GROUND_THICKNESS: f64 = 0.02;

impl Scene {
    /// Compiles the scene's solids and fills in defaults. OpenSCAD colours
    /// become materials (alpha below 1 transmits, without bending light); a
    /// bare model gets a checkered ground under it.
    ///
    /// # Errors
    /// If a solid does not compile.
    pub fn build(mut desc: SceneDesc) -> Result<Self, Error> {
        let mut materials = std::mem::take(&mut desc.materials);
        let mut textures = std::mem::take(&mut desc.textures);
        let mut objects = Vec::with_capacity(desc.objects.len() + 1);
        for model in &mut desc.objects {
            colors_to_materials(model, &mut materials);
            objects.push(Object { solid: Solid::build(model)?, framed: true });
        }
        let bounds = objects.iter().fold(Aabb::EMPTY, |b, o| b.union(&o.solid.bounds()));
        if !desc.is_scene && !bounds.is_empty() {
            objects.push(Object {
                solid: ground(&bounds, &mut materials, &mut textures, &desc.source)?,
                framed: false,
            });
        }
        let lights = desc.lights.unwrap_or_else(|| default_lights(&bounds));
        Ok(Self {
            camera: desc.camera,
            lights,
            ambient: desc.ambient.unwrap_or(DVec3::ONE),
            background: desc.background.unwrap_or(DVec3::new(0.06, 0.07, 0.09)),
            max_depth: desc.max_depth.unwrap_or(5),
            cut_faces: desc.cut_faces,
            materials,
            default_material: Material::default(),
            textures,
            objects,
            source: desc.source,
        })
    }

    /// The bounds of the objects the default camera frames (all, if none is framed).
    #[must_use]
    pub fn framed_bounds(&self) -> Aabb {
        let framed =
            self.objects.iter().filter(|o| o.framed).fold(Aabb::EMPTY, |b, o| b.union(&o.solid.bounds()));
        if framed.is_empty() {
            self.objects.iter().fold(Aabb::EMPTY, |b, o| b.union(&o.solid.bounds()))
        } else {
            framed
        }
    }

    /// The material of `r`, or the default.
    #[must_use]
    pub fn material(&self, r: Option<&MaterialRef>) -> &Material {
        r.map_or(&self.default_material, |r| &self.materials[r.id as usize])
    }

    /// The largest model tolerance of the scene's solids.
    #[must_use]
    pub fn linear_tolerance(&self) -> f64 {
        self.objects.iter().map(|o| o.solid.tolerance().linear).fold(0.0, f64::max)
    }
}

/// Gives every coloured node without a material a material of its colour
/// (converted from sRGB to linear).
fn colors_to_materials(model: &mut Model, materials: &mut Vec<Material>) {
    let mut made: Vec<(Rgba, u32)> = Vec::new();
    for node in &mut model.nodes {
        let (Some(c), None) = (node.color, node.material) else { continue };
        let id = if let Some(&(_, id)) = made.iter().find(|(k, _)| *k == c) {
            id
        } else {
            let id = materials.len() as u32;
            materials.push(Material {
                // OpenSCAD's colours are display (sRGB) values; shading is linear.
                color: DVec3::new(srgb_to_linear(c[0]), srgb_to_linear(c[1]), srgb_to_linear(c[2])),
                transmit: 1.0 - c[3],
                phong: 0.3,
                ..Material::default()
            });
            made.push((c, id));
            id
        };
        node.material = Some(id);
    }
}

/// A checkered slab whose top face is the model's lowest z.
fn ground(
    bounds: &Aabb,
    materials: &mut Vec<Material>,
    textures: &mut Vec<Texture>,
    source: &str,
) -> Result<Solid, Error> {
    let diag = bounds.diagonal();
    let c = bounds.center();
    let (span, thick) = (GROUND_SPAN * diag, GROUND_THICKNESS * diag);
    // Checker squares of a round size near a fifth of the model.
    let square = 10f64.powf((diag / 5.0).log10().round());
    textures.push(Texture::Checker { a: DVec3::splat(0.75), b: DVec3::splat(0.45) });
    materials.push(Material {
        texture: Some(textures.len() as u32 - 1),
        uv_scale: DVec2::splat(1.0 / square),
        ..Material::default()
    });
    let mut m = Model::new(source);
    let prim = Primitive::cuboid(DVec3::new(span, span, thick), false).map_err(|e| Error::Usage(e.0))?;
    let mut n = ModelNode::new(NodeKind::Primitive(prim), SourcePos::default());
    n.name = Some("ground".into());
    // World-aligned squares: the frame is the world's, the box is placed in it.
    n.parent_from_local =
        DAffine3::from_translation(DVec3::new(c.x - span / 2.0, c.y - span / 2.0, bounds.min.z - thick));
    let root = m.push(n);
    let mut group = ModelNode::new(NodeKind::Bool(BoolOp::Union), SourcePos::default());
    group.material = Some(materials.len() as u32 - 1);
    group.children = vec![root];
    m.root = Some(m.push(group));
    Solid::build(&m)
}

/// One point light above, to the left of and behind the default camera.
fn default_lights(bounds: &Aabb) -> Vec<Light> {
    let (c, d) = if bounds.is_empty() { (DVec3::ZERO, 1.0) } else { (bounds.center(), bounds.diagonal()) };
    vec![Light {
        kind: LightKind::Point { position: c + DVec3::new(-0.6, -0.9, 1.4) * 2.0 * d },
        radiance: DVec3::ONE,
        shadows: true,
    }]
}
