#!/usr/bin/env python3
"""The mesh approach to a CSG image, timed: manifold3d's boolean, then Embree.

Usage:
    python3 tests/oracle/mesh_raycast.py < request.json
    python3 tests/oracle/mesh_raycast.py --interleave   (request and commands on stdin, see below)

`raycsg bench compare` writes the request and reads the answer; the script
also runs by itself. The request:

    {"segments": 64, "runs": 5,
     "cases": [{"name": "bench1", "tree": TREE,
                "camera": {"eye": [x, y, z], "look_at": [x, y, z], "up": [x, y, z], "hfov": degrees},
                "width": 640, "height": 480}, ...]}

TREE is the JSON tree of tests/oracle/manifold_oracle.py (the format of
raycsg's `oracle_tree`). For each case, three stages are timed:

  - boolean: the primitives (each curved one with `segments` circular
    segments) and the booleans of the tree, in manifold3d, until the result's
    triangles exist;
  - build: the mesh copied out as arrays, handed to Embree, and the scene
    committed (its BVH built; the commit runs on the first query, so one ray
    is cast here);
  - cast: one primary ray through the centre of every pixel of a
    width x height image, closest hit (embreex's `run`, one `rtcIntersect1`
    per ray in a loop on the calling thread); the best of `runs` casts.

The primary rays are those of raycsg's `BenchCamera`: a pinhole with a
horizontal field of view, pixel (i, j) through
corner + dx (i + 1/2) + dy (j + 1/2). They are computed in float64 and
handed to Embree in float32, outside the timed stages.

Each stage reports wall seconds and the process's CPU seconds: CPU above
wall means the library used more than one thread (manifold3d and Embree's
BVH build run on a TBB pool that embreex gives no way to size; the cast
loop itself is single-threaded).

Answer (stdout), one JSON object:

    {"manifold3d": version, "embreex": version, "segments": 64,
     "results": [{"name", "triangles", "volume", "rays", "hits",
                  "boolean_s", "boolean_cpu_s", "build_s", "build_cpu_s",
                  "cast_s", "cast_cpu_s"} or {"name", "error"}, ...]}

A case that fails (for example, out of memory) reports its error and the
others still run.

With --interleave, the request is the first line of stdin, and each case's
casts wait for a command, so that a caller can time its own rays between
them, through the same spells of the machine's speed: once a case is
built the script prints the line {"ready": true}; then each line "cast"
on stdin casts once and prints {"cast_s", "cast_cpu_s"}, and the line
"done" (or the end of stdin) ends the case, whose result keeps the best
of its casts (one cast is made if none was asked for). `runs` is then
unused. The answer follows as above, on one line.
"""

import importlib.metadata
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from manifold_oracle import JSON_DEPTH, build  # noqa: E402

import embreex.mesh_construction as mesh_construction  # noqa: E402
import embreex.rtcore as rtcore  # noqa: E402
import embreex.rtcore_scene as rtcore_scene  # noqa: E402


def primary_rays(camera, width, height):
    """Origins and unit directions of the primary rays, row by row (float64)."""
    eye = np.array(camera["eye"], dtype=np.float64)
    look_at = np.array(camera["look_at"], dtype=np.float64)
    up = np.array(camera["up"], dtype=np.float64)
    fwd = look_at - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    half = np.tan(np.radians(float(camera["hfov"])) / 2.0)
    corner = fwd - right * half + up * (half * height / width)
    dx = right * (2.0 * half / width)
    dy = -up * (2.0 * half / width)
    i = np.arange(width, dtype=np.float64) + 0.5
    j = np.arange(height, dtype=np.float64) + 0.5
    dirs = corner[None, None, :] + dx[None, None, :] * i[None, :, None] + dy[None, None, :] * j[:, None, None]
    dirs = dirs.reshape(-1, 3)
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    origins = np.broadcast_to(eye, dirs.shape)
    return origins, dirs


class Clock:
    """Wall and CPU seconds of one stage."""

    def __enter__(self):
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.wall
        self.cpu = time.process_time() - self.cpu


def say(obj):
    """One JSON line on stdout, flushed: the caller is waiting for it."""
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def commanded_casts():
    """Yields once per "cast" line on stdin, until "done" or its end."""
    for line in sys.stdin:
        command = line.strip()
        if command == "done":
            return
        if command != "cast":
            raise ValueError(f"unknown command {command!r} (expected cast or done)")
        yield


def measure(case, segments, runs, interleave=False):
    """One case's stages, as a dict of results; with `interleave`, each
    cast waits for a command on stdin."""
    origins, dirs = primary_rays(case["camera"], int(case["width"]), int(case["height"]))
    origins = np.ascontiguousarray(origins, dtype=np.float32)
    dirs = np.ascontiguousarray(dirs, dtype=np.float32)

    with Clock() as boolean:
        solid = build(case["tree"], segments)
        triangles = solid.num_tri()
    volume = solid.volume()

    with Clock() as mesh_build:
        mesh = solid.to_mesh()
        vertices = np.ascontiguousarray(np.asarray(mesh.vert_properties, dtype=np.float32)[:, :3])
        indices = np.ascontiguousarray(np.asarray(mesh.tri_verts, dtype=np.int32))
        scene = rtcore_scene.EmbreeScene(rtcore.EmbreeDevice())
        mesh_construction.TriangleMesh(scene, vertices, indices)
        scene.run(origins[:1], dirs[:1])  # commits the scene: builds the BVH

    def one_cast():
        with Clock() as cast:
            prim = scene.run(origins, dirs)
        return cast, prim

    casts = []
    if interleave:
        say({"ready": True})
        for _ in commanded_casts():
            cast, prim = one_cast()
            casts.append(cast)
            say({"cast_s": cast.wall, "cast_cpu_s": cast.cpu})
    while not casts or (not interleave and len(casts) < runs):
        cast, prim = one_cast()
        casts.append(cast)
    cast = min(casts, key=lambda c: c.wall)

    return {
        "name": case["name"],
        "triangles": int(triangles),
        "volume": float(volume),
        "rays": int(len(dirs)),
        "hits": int(np.count_nonzero(np.asarray(prim) >= 0)),
        "boolean_s": boolean.wall,
        "boolean_cpu_s": boolean.cpu,
        "build_s": mesh_build.wall,
        "build_cpu_s": mesh_build.cpu,
        "cast_s": cast.wall,
        "cast_cpu_s": cast.cpu,
    }


def main():
    sys.setrecursionlimit(max(sys.getrecursionlimit(), JSON_DEPTH))
    interleave = "--interleave" in sys.argv[1:]
    request = json.loads(sys.stdin.readline()) if interleave else json.load(sys.stdin)
    segments = int(request.get("segments", 64))
    runs = int(request.get("runs", 1))
    results = []
    for case in request["cases"]:
        try:
            results.append(measure(case, segments, runs, interleave))
        except (MemoryError, ValueError, RuntimeError) as e:
            results.append({"name": case.get("name", "?"), "error": f"{type(e).__name__}: {e}"})
    out = {
        "manifold3d": importlib.metadata.version("manifold3d"),
        "embreex": importlib.metadata.version("embreex"),
        "segments": segments,
        "results": results,
    }
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    sys.exit(main())
