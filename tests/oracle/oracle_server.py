#!/usr/bin/env python3
"""The manifold3d oracle as a long-running process, for tests that ask it
about many trees (tests/oracle_random.rs): one request per line on stdin,
one answer per line on stdout, until stdin closes.

Request (one line of JSON):
    {"tree": <tree, see manifold_oracle.py>,
     "segments": [n1, n2, n3],          three counts, each twice the last
     "contains_segments": n,            the mesh the points are classed on
     "points": [[x, y, z], ...]}

Answer (one line of JSON):
    {"volumes": [V(n1), V(n2), V(n3)],
     "extrapolated": (4 V(n3) - V(n2)) / 3,
     "estimate": |extrapolated - (4 V(n2) - V(n1)) / 3|,
     "triangles": [T(n1), T(n2), T(n3)],
     "winding": [w, ...],               about each point, on the mesh at n
     "seconds": s}
or {"error": "message"} when the tree cannot be built; the process then
goes on reading.

The extrapolation and the winding numbers are those of make_fixtures.py.
"""

import json
import os
import sys
import time
import traceback

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from make_fixtures import richardson, winding_numbers  # noqa: E402
from manifold_oracle import JSON_DEPTH, build, mesh_of  # noqa: E402


def answer(request):
    """The answer to one request, as a dict."""
    start = time.perf_counter()
    tree = request["tree"]
    segments = [int(n) for n in request["segments"]]
    if len(segments) != 3:
        raise ValueError(f"three segment counts are needed, found {len(segments)}")
    contains = int(request["contains_segments"])
    volumes, triangles = [], []
    winding = []
    for n in segments:
        solid = build(tree, n)
        volumes.append(solid.volume())
        triangles.append(solid.num_tri())
        if n == contains and request.get("points"):
            verts, tris = mesh_of(solid)
            winding = winding_numbers(verts, tris, request["points"]) if tris else [0.0] * len(request["points"])
    if request.get("points") and contains not in segments:
        solid = build(tree, contains)
        verts, tris = mesh_of(solid)
        winding = winding_numbers(verts, tris, request["points"]) if tris else [0.0] * len(request["points"])
    best = richardson(volumes[1], volumes[2])
    previous = richardson(volumes[0], volumes[1])
    return {
        "volumes": volumes,
        "extrapolated": best,
        "estimate": abs(best - previous),
        "triangles": triangles,
        "winding": winding,
        "seconds": time.perf_counter() - start,
    }


def main():
    sys.setrecursionlimit(max(sys.getrecursionlimit(), JSON_DEPTH))
    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            out = answer(json.loads(line))
        except Exception:  # noqa: BLE001 - every failure is reported to the caller
            out = {"error": traceback.format_exc()}
        sys.stdout.write(json.dumps(out) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    sys.exit(main())
