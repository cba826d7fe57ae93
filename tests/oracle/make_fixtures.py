#!/usr/bin/env python3
"""Computes the manifold3d oracle corpus for tests/oracle.rs.

Not normally run by hand: the named trees live in tests/oracle.rs, which
pipes them here. To regenerate tests/fixtures/oracle_volumes.json:

    RAYCSG_REGENERATE_ORACLE=1 cargo test --release --test oracle -- --ignored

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

import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402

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


def main():
    sys.setrecursionlimit(max(sys.getrecursionlimit(), JSON_DEPTH))
    request = json.load(sys.stdin)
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
