//! Writes a [`Model`] as OpenSCAD source in the CSG subset that
//! [`crate::scene::scad`] reads: `multmatrix` for each node's
//! `parent_from_local` (left out when it is the identity), `color` for its
//! colour, `sphere`, `cube`, `cylinder`, `polyhedron` and (for a torus)
//! `rotate_extrude() translate([R, 0]) circle(r)` for the primitives, and
//! `union`, `intersection` and `difference` blocks. Reading the text back
//! gives the same solid: every number is written exactly, and the only
//! changes are extra unions (the reader's root, and one per transform or
//! colour), which do not change the solid.
//!
//! Names become comments; materials (indices into a scene's table) are not
//! written, since OpenSCAD has no such thing.

use std::fmt::Write as _;

use glam::{DAffine3, DVec3};

use super::{Num, Xyz, comment_text, indent};
use crate::model::{BoolOp, Model, ModelNode, NodeKind, Primitive};

/// OpenSCAD's tessellation for the exported file (raycsg ignores it).
const FN: u32 = 128;

/// The model as OpenSCAD source.
#[must_use]
pub fn to_scad(model: &Model) -> String {
    let mut out = String::new();
    let _ =
        writeln!(out, "// {} as the CSG subset of OpenSCAD, written by raycsg", comment_text(&model.source));
    let _ = writeln!(out, "$fn = {FN};");
    let Some(root) = model.root else { return out };
    // Each entry: a node to write, or (`close`) the end of a block opened
    // at that depth.
    enum Step {
        Open(usize, usize),
        Close(usize),
    }
    let mut stack = vec![Step::Open(root, 0)];
    while let Some(step) = stack.pop() {
        match step {
            Step::Close(depth) => {
                let _ = writeln!(out, "{}}}", indent(depth));
            }
            Step::Open(id, depth) => {
                let node = &model.nodes[id];
                let pad = indent(depth);
                if let Some(name) = &node.name {
                    let _ = writeln!(out, "{pad}// {}", comment_text(name));
                }
                out.push_str(pad);
                prefix(&mut out, node);
                match &node.kind {
                    NodeKind::Primitive(p) => primitive(&mut out, p),
                    NodeKind::Bool(op) => {
                        let _ = writeln!(out, "{}() {{", op_name(*op));
                        stack.push(Step::Close(depth));
                        stack.extend(node.children.iter().rev().map(|&c| Step::Open(c, depth + 1)));
                    }
                }
            }
        }
    }
    out
}

fn op_name(op: BoolOp) -> &'static str {
    match op {
        BoolOp::Union => "union",
        BoolOp::Intersection => "intersection",
        BoolOp::Difference => "difference",
    }
}

/// The node's transform and colour, as single-child modules before it.
fn prefix(out: &mut String, node: &ModelNode) {
    if node.parent_from_local != DAffine3::IDENTITY {
        multmatrix(out, &node.parent_from_local);
    }
    if let Some([r, g, b, a]) = node.color {
        let _ = write!(out, "color([{}, {}, {}, {}]) ", Num(r), Num(g), Num(b), Num(a));
    }
}

/// `multmatrix` with the rows of the affine map.
fn multmatrix(out: &mut String, m: &DAffine3) {
    out.push_str("multmatrix([");
    for i in 0..3 {
        let row = [m.matrix3.x_axis[i], m.matrix3.y_axis[i], m.matrix3.z_axis[i], m.translation[i]];
        let _ = write!(out, "[{}, {}, {}, {}], ", Num(row[0]), Num(row[1]), Num(row[2]), Num(row[3]));
    }
    out.push_str("[0, 0, 0, 1]]) ");
}

/// A `translate` of `v`, left out when it is zero.
fn translate(out: &mut String, v: DVec3) {
    if v != DVec3::ZERO {
        let _ = write!(out, "translate([{}]) ", Xyz(v));
    }
}

fn primitive(out: &mut String, p: &Primitive) {
    match *p {
        Primitive::Sphere { r } => {
            let _ = writeln!(out, "sphere(r = {});", Num(r));
        }
        Primitive::Cuboid { min, max } => {
            translate(out, min);
            let _ = writeln!(out, "cube([{}]);", Xyz(max - min));
        }
        Primitive::Cylinder { r, z0, z1 } => {
            translate(out, DVec3::new(0.0, 0.0, z0));
            let _ = writeln!(out, "cylinder(h = {}, r = {});", Num(z1 - z0), Num(r));
        }
        Primitive::Cone { r0, r1, z0, z1 } => {
            translate(out, DVec3::new(0.0, 0.0, z0));
            let _ = writeln!(out, "cylinder(h = {}, r1 = {}, r2 = {});", Num(z1 - z0), Num(r0), Num(r1));
        }
        Primitive::Torus { major, minor } => {
            let _ = writeln!(
                out,
                "rotate_extrude($fn = {FN}) translate([{}, 0]) circle(r = {}, $fn = {FN});",
                Num(major),
                Num(minor)
            );
        }
        Primitive::Mesh(ref m) => {
            // OpenSCAD lists a polyhedron's faces clockwise seen from outside.
            out.push_str("polyhedron(points = [");
            for (k, v) in m.vertices().iter().enumerate() {
                let _ = write!(out, "{}[{}]", if k == 0 { "" } else { ", " }, Xyz(*v));
            }
            out.push_str("], faces = [");
            for (k, [a, b, c]) in m.triangles().iter().enumerate() {
                let _ = write!(out, "{}[{a}, {c}, {b}]", if k == 0 { "" } else { ", " });
            }
            out.push_str(
                "]);
",
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::scad::parse_scad;

    #[test]
    fn writes_the_subset() {
        let m = parse_scad(
            "t.scad",
            "color([1, 0, 0]) difference() { cube(2, center = true); rotate([0, 90, 0]) cylinder(h = 3, r1 = 1, r2 = 0); }",
        )
        .unwrap();
        let text = to_scad(&m);
        assert!(text.starts_with("// t.scad"), "{text}");
        assert!(text.contains("$fn = 128;"), "{text}");
        assert!(text.contains("color([1.0, 0.0, 0.0, 1.0]) union() {"), "{text}");
        assert!(text.contains("translate([-1.0, -1.0, -1.0]) cube([2.0, 2.0, 2.0]);"), "{text}");
        assert!(text.contains("cylinder(h = 3.0, r1 = 1.0, r2 = 0.0);"), "{text}");
        assert!(text.contains("multmatrix([["), "{text}");
        let back = parse_scad("back.scad", &text).unwrap();
        // Extra unions: the reader's root, under the colour, under the
        // rotation, and the translate of the cube.
        assert_eq!(back.nodes.len(), m.nodes.len() + 4, "{text}");
    }

    #[test]
    fn empty_model() {
        let text = to_scad(&Model::new("empty"));
        assert_eq!(parse_scad("e.scad", &text).unwrap().nodes.len(), 1);
    }
}
