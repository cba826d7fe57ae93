//! Writes a scene as POV-Ray 3.7 scene description language, so that
//! POV-Ray can render it side by side with raycsg (as
//! `csg-scenes/bench1.pov` does by hand for `bench1.ron`).
//!
//! * The camera: `location`, `look_at`, `sky` (the up direction),
//!   `right -x*image_width/image_height` (a right-handed image) and
//!   `angle`, the horizontal field of view. A camera left to the default
//!   framing is resolved first, for the scene's own image size.
//! * Lights: point lights as `light_source`, directional ones as `parallel`
//!   lights far away along their direction; `shadowless` when they cast no
//!   shadows. The ambient light goes in `global_settings`, `max_depth` is
//!   `max_trace_level`.
//! * Objects: `union`, `intersection` and `difference` of `sphere`, `box`,
//!   `cylinder`, `cone`, `torus` (turned from POV-Ray's y axis to z) and
//!   `mesh2`, each node's `parent_from_local` as a `matrix`.
//! * Materials: `texture { pigment { .. } finish { ambient diffuse phong
//!   phong_size reflection } }` on the node that sets the material (before
//!   its `matrix`, so the texture moves with the node, as in raycsg), with
//!   `rgbt` colours and `interior { ior }` when they transmit. Checker and
//!   stripe textures with planar mapping become POV-Ray patterns; other
//!   mappings and image textures fall back, with a comment that says so.
//!
//! A bare model's default ground and light are written as raycsg adds
//! them. What POV-Ray cannot say (Schlick's Fresnel weighting, cut faces
//! showing the host's material) is noted in comments.

use std::fmt::Write as _;

use glam::{DAffine3, DVec3};

use super::{Num, Xyz, comment_text, indent};
use crate::error::Error;
use crate::model::{BoolOp, Model, NodeKind, Primitive};
use crate::render::camera::{CameraSpec, Fov};
use crate::render::scene::{CutFaces, LightKind, Material, Scene, SceneDesc};
use crate::render::texture::{Mapping, Texture, srgb_to_linear};

/// A directional light is placed this many scene diagonals away from the
/// scene's centre, against its direction.
const PARALLEL_DISTANCE: f64 = 1000.0;

/// A pattern is squeezed this much along z, so a planar pattern (which
/// POV-Ray evaluates in 3-D) is constant across the height of any object.
const PLANAR_SQUEEZE: f64 = 1e9;

/// The scene as POV-Ray source.
///
/// # Errors
/// If a solid of the scene does not compile (the scene's default camera,
/// lights and ground need its bounds).
pub fn to_pov(desc: &SceneDesc) -> Result<String, Error> {
    let scene = Scene::build(desc.clone())?;
    let mut out = String::new();
    let _ =
        writeln!(out, "// {} as POV-Ray 3.7 SDL, written by raycsg. z is up.", comment_text(&desc.source));
    let spec = scene.camera.unwrap_or_default();
    let _ = writeln!(
        out,
        "// Render: povray +I<this> +W{} +H{} -D -A +O<out>.png\n#version 3.7;",
        spec.width, spec.height
    );
    let _ = writeln!(
        out,
        "global_settings {{ assumed_gamma 1.0 max_trace_level {} adc_bailout {} ambient_light rgb <{}> }}\n",
        scene.max_depth.max(1),
        Num(crate::render::trace::MIN_WEIGHT),
        Xyz(scene.ambient)
    );
    if scene.cut_faces == CutFaces::Host {
        out.push_str("// raycsg shows cut faces in the host's material here; POV-Ray shows the cutter's.\n");
    }
    let bounds = scene.framed_bounds();
    camera(&mut out, &spec, &scene);
    let _ = writeln!(out, "background {{ color rgb <{}> }}\n", Xyz(scene.background));
    let (centre, diag) =
        if bounds.is_empty() { (DVec3::ZERO, 1.0) } else { (bounds.center(), bounds.diagonal()) };
    for light in &scene.lights {
        let shadowless = if light.shadows { "" } else { " shadowless" };
        match light.kind {
            LightKind::Point { position } => {
                let _ = writeln!(
                    out,
                    "light_source {{ <{}> color rgb <{}>{shadowless} }}",
                    Xyz(position),
                    Xyz(light.radiance)
                );
            }
            LightKind::Directional { direction } => {
                let far = centre - direction * (PARALLEL_DISTANCE * diag);
                let _ = writeln!(
                    out,
                    "light_source {{ <{}> color rgb <{}> parallel point_at <{}>{shadowless} }}",
                    Xyz(far),
                    Xyz(light.radiance),
                    Xyz(centre)
                );
            }
        }
    }
    out.push('\n');
    let w = Writer { scene: &scene };
    for model in &desc.objects {
        w.object(&mut out, model);
    }
    // What Scene::build added for a bare model: the ground, a single leaf.
    for object in scene.objects.iter().filter(|o| !o.framed) {
        out.push_str("// the default ground\n");
        for leaf in object.solid.leaves() {
            out.push_str("object { ");
            primitive(&mut out, &leaf.prim);
            out.push(' ');
            matrix(&mut out, &leaf.world_from_local);
            out.push_str(" }\n  ");
            let material = leaf.material.as_ref();
            w.texture(
                &mut out,
                scene.material(material),
                &material.map_or(DAffine3::IDENTITY, |r| r.frame_from_world.inverse()),
            );
            out.push_str("}\n");
        }
    }
    Ok(out)
}

fn camera(out: &mut String, spec: &CameraSpec, scene: &Scene) {
    let bounds = scene.framed_bounds();
    let cam = spec.resolve(&bounds, spec.width, spec.height);
    let look_at = spec.look_at.unwrap_or(if bounds.is_empty() { DVec3::ZERO } else { bounds.center() });
    let hfov = match spec.fov {
        Fov::Horizontal(deg) => deg,
        Fov::Vertical(deg) => {
            let aspect = f64::from(spec.width) / f64::from(spec.height);
            2.0 * ((deg.to_radians() / 2.0).tan() * aspect).atan().to_degrees()
        }
    };
    if matches!(spec.fov, Fov::Vertical(_)) {
        let _ = writeln!(
            out,
            "// raycsg keeps the vertical field of view; this angle holds at {}x{}.",
            spec.width, spec.height
        );
    }
    let _ = writeln!(
        out,
        "camera {{\n  perspective\n  location <{}>\n  sky <{}>\n  right -x*image_width/image_height  // right-handed image\n  angle {}\n  look_at <{}>\n}}\n",
        Xyz(cam.eye),
        Xyz(spec.up),
        Num(hfov),
        Xyz(look_at)
    );
}

/// `matrix <..>`: POV-Ray maps `(x, y, z)` to `x*v0 + y*v1 + z*v2 + v3`,
/// so the twelve numbers are the images of the axes, then the translation.
fn matrix(out: &mut String, m: &DAffine3) {
    let _ = write!(
        out,
        "matrix <{}, {}, {}, {}>",
        Xyz(m.matrix3.x_axis),
        Xyz(m.matrix3.y_axis),
        Xyz(m.matrix3.z_axis),
        Xyz(m.translation)
    );
}

fn primitive(out: &mut String, p: &Primitive) {
    let _ = match *p {
        Primitive::Sphere { r } => write!(out, "sphere {{ <0, 0, 0>, {}", Num(r)),
        Primitive::Cuboid { min, max } => write!(out, "box {{ <{}>, <{}>", Xyz(min), Xyz(max)),
        Primitive::Cylinder { r, z0, z1 } => {
            write!(out, "cylinder {{ <0, 0, {}>, <0, 0, {}>, {}", Num(z0), Num(z1), Num(r))
        }
        Primitive::Cone { r0, r1, z0, z1 } => {
            write!(out, "cone {{ <0, 0, {}>, {}, <0, 0, {}>, {}", Num(z0), Num(r0), Num(z1), Num(r1))
        }
        // POV-Ray's torus lies in its x–z plane about the y axis: turned
        // a quarter about x, its axis is raycsg's z.
        Primitive::Torus { major, minor } => {
            write!(out, "torus {{ {}, {} rotate <90, 0, 0>", Num(major), Num(minor))
        }
        Primitive::Mesh(ref m) => {
            // A mesh2 with an inside vector is a solid in POV-Ray's CSG.
            let _ = write!(out, "mesh2 {{ vertex_vectors {{ {}", m.vertices().len());
            for v in m.vertices() {
                let _ = write!(out, ", <{}>", Xyz(*v));
            }
            let _ = write!(out, " }} face_indices {{ {}", m.triangles().len());
            for [a, b, c] in m.triangles() {
                let _ = write!(out, ", <{a}, {b}, {c}>");
            }
            // A generic direction, so that POV-Ray's inside test does not
            // run along the edges of an axis-aligned mesh.
            write!(out, " }} inside_vector <0.5773, 0.5774, 0.5775>")
        }
    };
}

/// A colour, with its transmitted share when there is one.
fn color(c: DVec3, transmit: f64) -> String {
    if transmit > 0.0 {
        format!("color rgbt <{}, {}>", Xyz(c), Num(transmit))
    } else {
        format!("color rgb <{}>", Xyz(c))
    }
}

struct Writer<'a> {
    scene: &'a Scene,
}

impl Writer<'_> {
    /// One object of the scene. Leaves without a material of their own or
    /// of an ancestor get the scene's default one (a texture given to a
    /// whole POV-Ray object would replace its parts' textures).
    fn object(&self, out: &mut String, model: &Model) {
        // Each entry: a node to write at a depth, with whether an ancestor
        // sets a material; or the end of a node's block.
        enum Step {
            Open(usize, usize, bool),
            Close(usize, usize, bool),
        }
        let mut stack = Vec::new();
        match model.root {
            Some(root) => stack.push(Step::Open(root, 0, false)),
            None => out.push_str(&format!("{EMPTY}\n")),
        }
        while let Some(step) = stack.pop() {
            match step {
                Step::Open(id, depth, inherited) => {
                    let node = &model.nodes[id];
                    let pad = indent(depth);
                    if let Some(name) = &node.name {
                        let _ = writeln!(out, "{pad}// {}", comment_text(name));
                    }
                    match &node.kind {
                        NodeKind::Primitive(p) => {
                            out.push_str(pad);
                            primitive(out, p);
                            out.push('\n');
                        }
                        NodeKind::Bool(_) if node.children.is_empty() => {
                            // Nothing inside, but still closed below with
                            // the node's modifiers.
                            let _ = writeln!(out, "{pad}object {{ {EMPTY}");
                        }
                        NodeKind::Bool(op) => {
                            let keyword = match (op, node.children.len()) {
                                (_, 1) => "object",
                                (BoolOp::Union, _) => "union",
                                (BoolOp::Intersection, _) => "intersection",
                                (BoolOp::Difference, _) => "difference",
                            };
                            let _ = writeln!(out, "{pad}{keyword} {{");
                            let below = inherited || node.material.is_some() || node.color.is_some();
                            stack.push(Step::Close(id, depth, inherited));
                            stack
                                .extend(node.children.iter().rev().map(|&c| Step::Open(c, depth + 1, below)));
                            continue;
                        }
                    }
                    self.close(out, model, id, depth, inherited);
                }
                Step::Close(id, depth, inherited) => self.close(out, model, id, depth, inherited),
            }
        }
        out.push('\n');
    }

    /// The end of a node: its material, then its transform, then `}`.
    fn close(&self, out: &mut String, model: &Model, id: usize, depth: usize, inherited: bool) {
        let node = &model.nodes[id];
        let pad = indent(depth + 1);
        let material = match (node.material, node.color) {
            (Some(m), _) => self.scene.materials.get(m as usize).cloned(),
            (None, Some(c)) => Some(color_material(c)),
            (None, None) if !inherited && matches!(node.kind, NodeKind::Primitive(_)) => {
                Some(self.scene.default_material.clone())
            }
            (None, None) => None,
        };
        if let Some(m) = material {
            out.push_str(pad);
            // In the node's own frame: written before its matrix, the
            // texture is carried by it.
            self.texture(out, &m, &DAffine3::IDENTITY);
        }
        if node.parent_from_local != DAffine3::IDENTITY {
            out.push_str(pad);
            matrix(out, &node.parent_from_local);
            out.push('\n');
        }
        let _ = writeln!(out, "{}}}", indent(depth));
    }

    /// `texture { .. }` for a material whose texture frame maps into the
    /// current one by `current_from_frame`, then `interior` if it transmits.
    fn texture(&self, out: &mut String, m: &Material, current_from_frame: &DAffine3) {
        let t = m.transmit;
        let pigment = match m.texture.and_then(|i| self.scene.textures.get(i as usize)) {
            None => format!("pigment {{ {} }}", color(m.color, t)),
            Some(tex) => {
                let mut note = String::new();
                if m.mapping != Mapping::Planar {
                    let _ = write!(
                        note,
                        " // raycsg maps this texture {:?}; POV-Ray's here is planar",
                        m.mapping
                    );
                }
                let zero_scale = m.uv_scale.x == 0.0 || m.uv_scale.y == 0.0;
                let pattern = match tex {
                    _ if zero_scale => None,
                    Texture::Checker { a, b } => Some(format!("checker {} {}", color(*a, t), color(*b, t))),
                    Texture::Stripes { a, b } => Some(format!(
                        "gradient x color_map {{ [0 {a}] [0.5 {a}] [0.5 {b}] [1 {b}] }}",
                        a = color(*a, t),
                        b = color(*b, t)
                    )),
                    Texture::Image(_) => None,
                };
                match pattern {
                    Some(p) => {
                        // POV-Ray evaluates the pattern at (u, v, z / squeeze + ½)
                        // with (u, v) = (x, y) × uv_scale + uv_offset.
                        let mut s = format!(
                            "pigment {{ {p} translate <{}, {}, -0.5> scale <{}, {}, {}>",
                            Num(-m.uv_offset.x),
                            Num(-m.uv_offset.y),
                            Num(1.0 / m.uv_scale.x),
                            Num(1.0 / m.uv_scale.y),
                            Num(PLANAR_SQUEEZE)
                        );
                        if *current_from_frame != DAffine3::IDENTITY {
                            s.push(' ');
                            matrix(&mut s, current_from_frame);
                        }
                        s + " }" + &note
                    }
                    None => {
                        let first = match tex {
                            Texture::Checker { a, .. } | Texture::Stripes { a, .. } => *a,
                            Texture::Image(_) => m.color,
                        };
                        format!(
                            "pigment {{ {} }} // raycsg's texture here is {}; its first colour stands in",
                            color(first, t),
                            match tex {
                                Texture::Image(_) => "an image",
                                _ => "scaled to nothing",
                            }
                        )
                    }
                }
            }
        };
        let (pigment, note) = match pigment.find(" //") {
            Some(i) => (pigment[..i].to_owned(), pigment[i..].to_owned()),
            None => (pigment, String::new()),
        };
        let _ = write!(
            out,
            "texture {{ {pigment} finish {{ ambient {} diffuse {} phong {} phong_size {} reflection {} }} }}",
            Num(m.ambient),
            Num(m.diffuse),
            Num(m.phong),
            Num(m.phong_size),
            Num(m.reflect)
        );
        if t > 0.0 {
            let _ = write!(out, " interior {{ ior {} }}", Num(m.ior));
            if m.fresnel {
                out.push_str(" // raycsg weights this by Schlick's Fresnel term");
            }
        }
        out.push_str(&note);
        out.push('\n');
    }
}

/// Placeholder for a node with no points: two disjoint balls' intersection.
const EMPTY: &str = "intersection { sphere { <0, 0, 0>, 1 } sphere { <3, 0, 0>, 1 } }";

/// The material raycsg gives an OpenSCAD colour (see `Scene::build`).
fn color_material(c: crate::model::Rgba) -> Material {
    Material {
        color: DVec3::new(srgb_to_linear(c[0]), srgb_to_linear(c[1]), srgb_to_linear(c[2])),
        transmit: 1.0 - c[3],
        phong: 0.3,
        ..Material::default()
    }
}
