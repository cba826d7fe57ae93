//! The scenes of `bench compare`, written to a temporary directory as a
//! raycsg scene (RON) and a POV-Ray scene, with the solid alone (no ground)
//! for the primary-ray and mesh measurements.

use std::fmt::{self, Write as _};
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::bench::{self, BenchCamera};
use crate::error::{Error, Result};
use crate::load::{Format, parse_scene};
use crate::model::{Model, NodeKind, Primitive};
use crate::render::scene::SceneDesc;

/// The reference POV-Ray file of bench1, written by hand.
const BENCH1_POV: &str = include_str!("../../../csg-scenes/bench1.pov");
/// The glass-and-mirror scene.
const GLASS_NAME: &str = "csg-scenes/glass-and-mirror.ron";
const GLASS: &str = include_str!("../../../csg-scenes/glass-and-mirror.ron");

/// The radius of the three cylinders cut through the sphere unions.
const CUT_RADIUS: f64 = 0.35;

/// A scene of the comparison.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SceneName {
    /// The CAD-like scene `csg-scenes/bench1.ron`.
    Bench1,
    /// `bench::sphere_union(n)` minus three cylinders, on a ground.
    Spheres(usize),
    /// `csg-scenes/glass-and-mirror.ron`.
    GlassAndMirror,
}

impl SceneName {
    /// Every scene of a full run.
    pub const ALL: [Self; 7] = [
        Self::Bench1,
        Self::Spheres(10),
        Self::Spheres(100),
        Self::Spheres(1000),
        Self::Spheres(10_000),
        Self::Spheres(100_000),
        Self::GlassAndMirror,
    ];
    /// The scenes of `--quick`.
    pub const QUICK: [Self; 5] =
        [Self::Bench1, Self::Spheres(10), Self::Spheres(100), Self::Spheres(1000), Self::GlassAndMirror];
    /// The most spheres a scene may ask for.
    pub const MAX_SPHERES: usize = 1_000_000;

    /// The number of spheres of a sphere union.
    #[must_use]
    pub fn spheres(&self) -> Option<usize> {
        match self {
            Self::Spheres(n) => Some(*n),
            _ => None,
        }
    }
}

impl fmt::Display for SceneName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Bench1 => f.write_str("bench1"),
            Self::Spheres(n) => write!(f, "spheres-{n}"),
            Self::GlassAndMirror => f.write_str("glass-and-mirror"),
        }
    }
}

impl FromStr for SceneName {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let expected = "expected bench1, glass-and-mirror or spheres-N (N from 1 to 1000000)";
        match s {
            "bench1" => Ok(Self::Bench1),
            "glass-and-mirror" => Ok(Self::GlassAndMirror),
            _ => match s.strip_prefix("spheres-").map(str::parse::<usize>) {
                Some(Ok(n)) if (1..=Self::MAX_SPHERES).contains(&n) => Ok(Self::Spheres(n)),
                _ => Err(format!("unknown scene '{s}': {expected}")),
            },
        }
    }
}

/// A scene written out, ready to render with both.
#[derive(Debug)]
pub struct Prepared {
    /// Which scene.
    pub name: SceneName,
    /// The raycsg scene file.
    pub ron: PathBuf,
    /// The POV-Ray scene file.
    pub pov: PathBuf,
    /// Where the POV-Ray scene came from, for the report.
    pub pov_origin: String,
    /// The solids without the ground, as one model.
    pub solid: Model,
    /// Primitives of the whole scene, ground included.
    pub primitives: usize,
    /// The camera of the primary rays (`None`: the scene's camera is not a
    /// pinhole with a horizontal field of view, so no mesh comparison).
    pub camera: Option<BenchCamera>,
}

/// Writes `name` at `w × h` into `dir`.
///
/// # Errors
/// If a file cannot be written or a scene does not build.
pub fn prepare(name: SceneName, dir: &Path, w: u32, h: u32) -> Result<Prepared> {
    let (ron_text, pov_text, pov_origin, camera) = match name {
        SceneName::Bench1 => (
            bench::BENCH1_SCENE.to_owned(),
            Some(BENCH1_POV.to_owned()),
            "csg-scenes/bench1.pov (the reference file; export-pov of bench1.ron has the same solids, \
             camera and light, with the ground as a 200×200 box, as in the .ron, instead of a plane)"
                .to_owned(),
            Some(BenchCamera::BENCH1),
        ),
        SceneName::Spheres(n) => (
            spheres_ron(n, w, h),
            None,
            "export-pov of the generated .ron".to_owned(),
            Some(bench::SPHERES_CAMERA),
        ),
        SceneName::GlassAndMirror => {
            // Its camera has a vertical field of view for its own 640×480:
            // the export must frame the size rendered.
            let size = "width: 640, height: 480";
            if !GLASS.contains(size) {
                return Err(Error::Usage(format!("{GLASS_NAME}: its camera no longer says `{size}`")));
            }
            let text = GLASS.replacen(size, &format!("width: {w}, height: {h}"), 1);
            (text, None, format!("export-pov of {GLASS_NAME}"), None)
        }
    };
    let source = format!("{name}.ron");
    let desc = parse_scene(&source, &ron_text, Format::Ron)?;
    let pov_text = match pov_text {
        Some(t) => t,
        None => crate::export::pov::to_pov(&desc)?,
    };
    let ron = dir.join(format!("{name}.ron"));
    let pov = dir.join(format!("{name}.pov"));
    for (path, text) in [(&ron, &ron_text), (&pov, &pov_text)] {
        std::fs::write(path, text).map_err(|e| Error::Write { path: path.clone(), source: e })?;
    }
    let primitives = desc.objects.iter().map(count_primitives).sum();
    let solid = without_ground(&desc);
    Ok(Prepared { name, ron, pov, pov_origin, solid, primitives, camera })
}

/// The scene's objects but the one named `ground` (if any), as one model.
fn without_ground(desc: &SceneDesc) -> Model {
    let is_ground = |m: &Model| m.root.and_then(|r| m.nodes[r].name.as_deref()) == Some("ground");
    let objects: Vec<Model> = desc.objects.iter().filter(|m| !is_ground(m)).cloned().collect();
    SceneDesc { objects, source: desc.source.clone(), ..SceneDesc::default() }.union_model()
}

fn count_primitives(m: &Model) -> usize {
    m.nodes.iter().filter(|n| matches!(n.kind, NodeKind::Primitive(_))).count()
}

/// The RON text of `bench::sphere_union(n)` minus three cylinders through
/// the cube along x, y and z, seen by `bench::SPHERES_CAMERA` at `w × h`,
/// lit by one point light with shadows, over a checkered ground. Numbers
/// are written in Rust's shortest round-trip form, so the file holds the
/// generated spheres exactly.
#[must_use]
pub fn spheres_ron(n: usize, w: u32, h: u32) -> String {
    let c = bench::SPHERES_CAMERA;
    let v = |p: glam::DVec3| format!("({}, {}, {})", p.x, p.y, p.z);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "// bench compare: bench::sphere_union({n}) minus three cylinders of radius {CUT_RADIUS}\n\
         Scene(\n    camera: Camera(eye: {}, look_at: {}, up: {}, hfov: {}, width: {w}, height: {h}),\n    \
         ambient: (1, 1, 1),\n    background: (0, 0, 0),\n    max_depth: 5,\n    \
         lights: [Point(position: (-4, -6, 8), color: (1, 1, 1), intensity: 1, shadows: true)],\n    \
         textures: {{ \"checker\": Checker(a: (0.8, 0.8, 0.8), b: (0.35, 0.35, 0.4)) }},\n    \
         materials: {{\n        \
         \"ground\": Material(texture: \"checker\", mapping: Planar, ambient: 0.1, diffuse: 0.7),\n        \
         \"solid\": Material(color: (0.85, 0.2, 0.2), ambient: 0.1, diffuse: 0.7, phong: 0.5, phong_size: 40),\n    \
         }},\n    objects: [\n        \
         Box(name: \"ground\", size: (200, 200, 1), translate: (-100, -100, -2.5), material: \"ground\"),\n        \
         Difference(name: \"spheres\", material: \"solid\", children: [\n            Union(children: [",
        v(c.eye),
        v(c.look_at),
        v(c.up),
        c.hfov_deg
    );
    let model = bench::sphere_union(n);
    for node in &model.nodes {
        if let NodeKind::Primitive(Primitive::Sphere { r }) = node.kind {
            let _ = writeln!(
                s,
                "                Sphere(r: {r}, translate: {}),",
                v(node.parent_from_local.translation)
            );
        }
    }
    let _ = write!(
        s,
        "            ]),\n            \
         Cylinder(h: 3, r: {CUT_RADIUS}, center: true, rotate: (0, 90, 0)),\n            \
         Cylinder(h: 3, r: {CUT_RADIUS}, center: true, rotate: (90, 0, 0)),\n            \
         Cylinder(h: 3, r: {CUT_RADIUS}, center: true),\n        \
         ]),\n    ],\n)\n"
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_names_round_trip() {
        for name in SceneName::ALL {
            assert_eq!(name.to_string().parse::<SceneName>(), Ok(name));
        }
        for bad in ["", "bench2", "spheres-", "spheres-0", "spheres-x", "spheres-1000001", "Spheres-10"] {
            assert!(bad.parse::<SceneName>().unwrap_err().contains("expected bench1"), "{bad}");
        }
    }

    #[test]
    fn the_sphere_scene_holds_the_generated_spheres_exactly() {
        let desc = parse_scene("s.ron", &spheres_ron(27, 64, 48), Format::Ron).expect("the scene parses");
        assert_eq!(desc.objects.len(), 2);
        let solid = without_ground(&desc);
        // Each sphere's radius and centre.
        let spheres = |m: &Model| -> Vec<_> {
            m.nodes
                .iter()
                .filter_map(|n| match n.kind {
                    NodeKind::Primitive(Primitive::Sphere { r }) => {
                        Some((r, n.parent_from_local.translation))
                    }
                    _ => None,
                })
                .collect()
        };
        assert_eq!(spheres(&solid), spheres(&bench::sphere_union(27)));
        assert_eq!(count_primitives(&solid), 30, "the ground is left out");
    }
}
