#!/usr/bin/env python3
"""Computes the manifold3d oracle corpus for tests/oracle.rs.

Not normally run by hand: the named trees live in tests/oracle.rs, which
pipes them here. To regenerate tests/fixtures/oracle_volumes.json:

    RAYCSG_REGENERATE_ORACLE=1 cargo test --release --test oracle -- --ignored

With --meshes DIR it writes reference meshes instead of the corpus (see
write_meshes); the committed ones come from the committed corpus:

    python3 tests/oracle/make_fixtures.py --meshes tests/fixtures/oracle_meshes \
        < tests/fixtures/oracle_volumes.json

Input (stdin):
    {"trees": [{"name": str, "tree": <tree, see manifold_oracle.py>,
                "points": [[x, y, z], ...]}, ...]}

Output (stdout), the corpus:
    {"segments": [32, 64, 128, 256, 512],
     "contains_segments": 256,
     "trees": [{"name", "tree",
                "volumes": [V(32), ..., V(512)],
                "extrapolated": V_inf, "estimate": e,
                "points": [[x, y, z], ...], "inside": [bool, ...]}, ...]}

Extrapolation: the tessellation error of every curved primitive falls as
1/n^2 (inscribed polygons; checked on a sphere and a cylinder to n = 1024),
so from two counts n and 2n, V_inf = (4 V(2n) - V(n)) / 3. "extrapolated"
uses the two finest counts (256, 512); "estimate" is its distance from the
extrapolation of the next pair (128, 256), which overstates the remaining
error when the 1/n^4 term is what is left.

"inside" says whether the generalized winding number of the manifold mesh
at `contains_segments` exceeds 1/2 at each point (the exact solid-angle
sum, Van Oosterom and Strackee; trimesh's `contains` would do as well but
needs rtree or embreex, and casts rays that can graze edges). The Rust
test trusts it only at points whose distance to every primitive's surface
exceeds that primitive's tessellation error, where the winding number is
0 or 1 to rounding.
"""

import argparse
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402

from manifold3d import Manifold  # noqa: E402
from manifold_oracle import JSON_DEPTH, build, mesh_of  # noqa: E402

SEGMENTS = [32, 64, 128, 256, 512]
CONTAINS_SEGMENTS = 256


def richardson(coarse, fine):
    """The 1/n^2 extrapolation from V(n) and V(2n)."""
    return (4.0 * fine - coarse) / 3.0


def winding_numbers(verts, tris, points):
    """The winding number of the closed triangle mesh about each point."""
    v = np.asarray(verts, dtype=float)
    f = np.asarray(tris, dtype=np.int64)
    out = []
    for p in np.asarray(points, dtype=float):
        a, b, c = v[f[:, 0]] - p, v[f[:, 1]] - p, v[f[:, 2]] - p
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        det = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
               + np.einsum("ij,ij->i", c, a) * lb)
        out.append(float(np.arctan2(det, den).sum() / (2.0 * np.pi)))
    return out


# Circular segments of the reference meshes.
MESH_SEGMENTS = 64


def sphere_sagitta(segments):
    """How far manifold3d's unit sphere at `segments` lies inside the true
    sphere, at most: one minus the least distance from the centre to a
    triangle's plane (its vertices lie on the sphere to rounding, so its
    triangles are the farthest from it at their planes' feet). This is
    about 2.7 times the sagitta 1 - cos(pi/n) of a circle, since the
    subdivided octahedron's triangles are wider than 2 pi/n in places, so
    it is measured rather than taken from the formula."""
    mesh = Manifold.sphere(1.0, segments).to_mesh64()
    v = np.asarray(mesh.vert_properties, dtype=float)[:, :3]
    f = np.asarray(mesh.tri_verts, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1)[:, None]
    inside = 1.0 - float(np.einsum("ij,ij->i", n, a).min())
    outside = float(np.linalg.norm(v, axis=1).max()) - 1.0
    return max(inside, outside)


def tessellation_error(tree, segments):
    """A bound on how far each curved leaf's mesh at `segments` lies from
    that leaf's true surface, in world units, the largest over the tree's
    leaves (0 for a tree of boxes, whose meshes are exact).

    A cylinder's or cone's rims are inscribed polygons, r (1 - cos(pi/n))
    inside their circles at most (the side faces are no farther); a
    sphere's error is measured (sphere_sagitta). Each is scaled by the
    largest stretch of the leaf's world_from_local (its largest singular
    value), composed down the tree without recursion."""
    sphere = sphere_sagitta(segments)
    circle = 1.0 - math.cos(math.pi / segments)
    worst = 0.0
    stack = [(tree, np.eye(3))]
    while stack:
        node, world_from_parent = stack.pop()
        m = node.get("matrix")
        local = np.eye(3) if m is None else np.array([m[0:3], m[4:7], m[8:11]], dtype=float)
        world_from_local = world_from_parent @ local
        kind = node.get("prim")
        if kind is None:
            stack.extend((c, world_from_local) for c in node.get("children", []))
            continue
        stretch = float(np.linalg.svd(world_from_local, compute_uv=False).max())
        if kind == "sphere":
            worst = max(worst, sphere * float(node["r"]) * stretch)
        elif kind == "cylinder":
            worst = max(worst, circle * float(node["r"]) * stretch)
        elif kind == "cone":
            worst = max(worst, circle * max(float(node["r0"]), float(node["r1"])) * stretch)
    return worst


def write_off(path, verts, tris):
    """An OFF file: every coordinate in full (repr), triangles as given."""
    with open(path, "w", encoding="utf-8") as f:
        f.write(f"OFF\n{len(verts)} {len(tris)} 0\n")
        for x, y, z in verts:
            f.write(f"{x!r} {y!r} {z!r}\n")
        for i, j, k in tris:
            f.write(f"3 {i} {j} {k}\n")


def write_meshes(request, directory, segments):
    """Each tree's manifold3d mesh at `segments` as DIR/<name>.off
    (triangles counter-clockwise seen from outside, manifold's convention),
    and DIR/index.json listing, per mesh, its segment count, vertex and
    triangle counts, its volume, and the tessellation error bound of
    tessellation_error: every leaf's mesh lies within it of that leaf's
    true surface, so a point farther than it from every leaf surface is
    classified by the mesh as by the exact solid. (Where two surfaces meet
    at a grazing angle the result's mesh can be farther than that from the
    exact result's surface: the bound is per leaf.)"""
    os.makedirs(directory, exist_ok=True)
    index = {
        "about": "manifold3d meshes of the trees of oracle_volumes.json, written by "
                 "tests/oracle/make_fixtures.py --meshes; triangles counter-clockwise seen from outside. "
                 "tessellation_error bounds how far each leaf's mesh lies from that leaf's true surface "
                 "(world units; 0 for boxes): a point farther than it from every leaf surface is classified "
                 "by the mesh as by the exact solid. Near edges where surfaces meet at grazing angles the "
                 "mesh of the result can be farther than that from the exact result's surface.",
        "segments": segments,
        "meshes": [],
    }
    for item in request["trees"]:
        name = item["name"]
        solid = build(item["tree"], segments)
        verts, tris = mesh_of(solid)
        write_off(os.path.join(directory, f"{name}.off"), verts, tris)
        index["meshes"].append({
            "name": name,
            "file": f"{name}.off",
            "segments": segments,
            "vertices": len(verts),
            "triangles": len(tris),
            "volume": solid.volume(),
            "tessellation_error": tessellation_error(item["tree"], segments),
        })
        print(f"{name}: {len(tris)} triangles", file=sys.stderr)
    with open(os.path.join(directory, "index.json"), "w", encoding="utf-8") as f:
        json.dump(index, f, indent=1)
        f.write("\n")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--meshes", metavar="DIR", help="write each tree's mesh as DIR/<name>.off instead")
    parser.add_argument("--mesh-segments", type=int, default=MESH_SEGMENTS, help="circular segments of the meshes")
    args = parser.parse_args()
    sys.setrecursionlimit(max(sys.getrecursionlimit(), JSON_DEPTH))
    request = json.load(sys.stdin)
    if args.meshes:
        write_meshes(request, args.meshes, args.mesh_segments)
        return
    out = {"segments": SEGMENTS, "contains_segments": CONTAINS_SEGMENTS, "trees": []}
    for item in request["trees"]:
        tree = item["tree"]
        volumes = []
        meshes = {}
        for n in SEGMENTS:
            solid = build(tree, n)
            volumes.append(solid.volume())
            if n == CONTAINS_SEGMENTS:
                meshes[n] = solid
        best = richardson(volumes[-2], volumes[-1])
        previous = richardson(volumes[-3], volumes[-2])
        points = item.get("points", [])
        inside = []
        if points:
            verts, tris = mesh_of(meshes[CONTAINS_SEGMENTS])
            inside = [w > 0.5 for w in winding_numbers(verts, tris, points)]
        out["trees"].append({
            "name": item["name"],
            "tree": tree,
            "volumes": volumes,
            "extrapolated": best,
            "estimate": abs(best - previous),
            "points": points,
            "inside": inside,
        })
        print(f"{item['name']}: {best!r} +- {abs(best - previous):.3e}", file=sys.stderr)
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    sys.exit(main())
