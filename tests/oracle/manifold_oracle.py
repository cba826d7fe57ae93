#!/usr/bin/env python3
"""An independent volume oracle for raycsg: builds a CSG tree in manifold3d.

Usage:
    python3 tests/oracle/manifold_oracle.py --segments 128 [--mesh out.json] < tree.json

Input: one JSON tree on stdin. A node is either a primitive or a boolean,
and every node may carry an optional "matrix": 12 numbers, the row-major
3x4 affine map parent_from_local (rows [a b c tx], [d e f ty], [g h i tz]),
applied to the node after its children are combined. Absent means identity.

    {"prim": "sphere",   "r": 1.0}                              ball about the origin
    {"prim": "cuboid",   "min": [x, y, z], "max": [x, y, z]}    axis-aligned box
    {"prim": "cylinder", "r": 1.0, "z0": 0.0, "z1": 2.0}        about +z
    {"prim": "cone",     "r0": 1.0, "r1": 0.0, "z0": 0.0, "z1": 2.0}
    {"op": "union" | "intersection" | "difference", "children": [node, ...]}

A difference subtracts every later child from the first. A union with no
children is empty; an intersection or a difference with none is empty too.
This mirrors raycsg::model::{Primitive, BoolOp} field for field.

Output (stdout): {"segments": N, "volume": V, "vertices": nv, "triangles": nt}.
With --mesh PATH the mesh is also written to PATH as
{"vertices": [[x, y, z], ...], "triangles": [[i, j, k], ...]}.

Every curved primitive is built with N circular segments (manifold3d's
`circular_segments`), so the tessellation error falls as 1/N^2.

The tree is built without recursion (an explicit post-order stack). Only
Python's json module recurses, two levels per tree level; JSON_DEPTH raises
the recursion limit so that trees thousands of levels deep load.
"""

import argparse
import json
import sys

import manifold3d
from manifold3d import Manifold, OpType

# Python recursion levels allowed while json reads and writes the tree:
# enough for trees about 5 000 levels deep, small enough for the C stack.
JSON_DEPTH = 12_000

OPS = {"union": OpType.Add, "intersection": OpType.Intersect, "difference": OpType.Subtract}


def primitive(node, segments):
    """The manifold of one primitive node, in its local frame."""
    kind = node["prim"]
    if kind == "sphere":
        return Manifold.sphere(float(node["r"]), segments)
    if kind == "cuboid":
        lo, hi = node["min"], node["max"]
        size = [float(h) - float(l) for l, h in zip(lo, hi)]
        return Manifold.cube(size, False).translate([float(v) for v in lo])
    if kind in ("cylinder", "cone"):
        if kind == "cylinder":
            r0 = r1 = float(node["r"])
        else:
            r0, r1 = float(node["r0"]), float(node["r1"])
        z0, z1 = float(node["z0"]), float(node["z1"])
        return Manifold.cylinder(z1 - z0, r0, r1, segments, False).translate([0.0, 0.0, z0])
    raise ValueError(f"unknown primitive {kind!r}")


def placed(manifold, node):
    """`manifold` mapped by the node's parent_from_local, if it has one."""
    m = node.get("matrix")
    if m is None:
        return manifold
    if len(m) != 12:
        raise ValueError(f"a matrix has 12 numbers (3x4, row-major), found {len(m)}")
    rows = [[float(v) for v in m[4 * i:4 * i + 4]] for i in range(3)]
    return manifold.transform(rows)


def build(tree, segments):
    """The manifold of a whole tree, built with an explicit stack."""
    # Each frame: (node, index of the next child to visit, built children).
    stack = [(tree, 0, [])]
    result = None
    while stack:
        node, next_child, built = stack.pop()
        if "prim" in node:
            result = placed(primitive(node, segments), node)
        else:
            children = node.get("children", [])
            if next_child < len(children):
                stack.append((node, next_child + 1, built))
                stack.append((children[next_child], 0, []))
                continue
            op = node["op"]
            if op not in OPS:
                raise ValueError(f"unknown operation {op!r}")
            if not built:
                combined = Manifold()
            elif len(built) == 1:
                combined = built[0]
            else:
                combined = Manifold.batch_boolean(built, OPS[op])
            result = placed(combined, node)
        if stack:
            stack[-1][2].append(result)
    return result


def mesh_of(manifold):
    """Vertices and triangles of the manifold, as plain lists."""
    mesh = manifold.to_mesh64()
    verts = [[float(c) for c in v[:3]] for v in mesh.vert_properties]
    tris = [[int(i) for i in t] for t in mesh.tri_verts]
    return verts, tris


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--segments", type=int, required=True, help="circular segments per curved primitive")
    parser.add_argument("--mesh", help="also write the mesh as JSON to this path")
    args = parser.parse_args()
    sys.setrecursionlimit(max(sys.getrecursionlimit(), JSON_DEPTH))
    tree = json.load(sys.stdin)
    solid = build(tree, args.segments)
    out = {
        "segments": args.segments,
        "volume": solid.volume(),
        "vertices": solid.num_vert(),
        "triangles": solid.num_tri(),
    }
    if args.mesh:
        verts, tris = mesh_of(solid)
        with open(args.mesh, "w", encoding="utf-8") as f:
            json.dump({"vertices": verts, "triangles": tris}, f)
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    sys.exit(main())
