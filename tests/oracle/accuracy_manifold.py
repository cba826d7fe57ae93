#!/usr/bin/env python3
"""Volume by manifold3d meshes, timed, for `raycsg bench accuracy`.

Usage:
    python3 tests/oracle/accuracy_manifold.py < request.json

Request (one JSON object on stdin):
    {"models": [{"name": "napkin ring", "tree": <tree, see manifold_oracle.py>}, ...],
     "segments": [16, 32, ...],          circular segments per curved primitive
     "runs": 3}                          each measurement is the best of this many

Answer (one JSON object on stdout):
    {"manifold3d": "3.0.1",
     "results": [{"model": name, "segments": n, "triangles": t, "volume": v,
                  "seconds_primitives": s, "seconds_boolean": s, "seconds_volume": s}, ...]}
or {"error": "message"}, with exit status 1.

Timing (time.perf_counter, best of `runs`, each run from scratch):
    primitives  building every leaf's mesh (manifold3d builds them eagerly);
    boolean     the booleans, forced by asking for the triangle count
                (manifold3d evaluates booleans lazily);
    volume      the volume of the result.
"""

import importlib.metadata
import json
import os
import sys
import time
import traceback

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from manifold_oracle import OPS, placed, primitive  # noqa: E402
from manifold3d import Manifold  # noqa: E402


def leaves_of(tree):
    """The primitive nodes of a tree, in post order (an explicit stack)."""
    out, stack = [], [tree]
    while stack:
        node = stack.pop()
        if "prim" in node:
            out.append(node)
        else:
            stack.extend(reversed(node.get("children", [])))
    return out


def combine(tree, built):
    """The tree's manifold from its leaves' built meshes (in the order of leaves_of)."""
    leaves = iter(built)
    stack = [(tree, 0, [])]
    result = None
    while stack:
        node, next_child, parts = stack.pop()
        if "prim" in node:
            result = next(leaves)
        else:
            children = node.get("children", [])
            if next_child < len(children):
                stack.append((node, next_child + 1, parts))
                stack.append((children[next_child], 0, []))
                continue
            op = node["op"]
            if op not in OPS:
                raise ValueError(f"unknown operation {op!r}")
            if not parts:
                combined = Manifold()
            elif len(parts) == 1:
                combined = parts[0]
            else:
                combined = Manifold.batch_boolean(parts, OPS[op])
            result = placed(combined, node)
        if stack:
            stack[-1][2].append(result)
    return result


def measure(tree, segments):
    """One run: seconds of each stage, the volume and the triangle count."""
    t0 = time.perf_counter()
    built = []
    for leaf in leaves_of(tree):
        m = placed(primitive(leaf, segments), leaf)
        m.num_tri()
        built.append(m)
    t1 = time.perf_counter()
    solid = combine(tree, built)
    triangles = solid.num_tri()
    t2 = time.perf_counter()
    volume = solid.volume()
    t3 = time.perf_counter()
    return t1 - t0, t2 - t1, t3 - t2, volume, triangles


def main():
    try:
        request = json.load(sys.stdin)
        runs = max(1, int(request.get("runs", 1)))
        results = []
        for model in request["models"]:
            for n in request["segments"]:
                n = int(n)
                best = None
                for _ in range(runs):
                    r = measure(model["tree"], n)
                    best = r if best is None else tuple(min(a, b) for a, b in zip(best[:3], r[:3])) + r[3:]
                results.append({
                    "model": model["name"],
                    "segments": n,
                    "triangles": best[4],
                    "volume": best[3],
                    "seconds_primitives": best[0],
                    "seconds_boolean": best[1],
                    "seconds_volume": best[2],
                })
        out = {"manifold3d": importlib.metadata.version("manifold3d"), "results": results}
    except Exception:  # noqa: BLE001 - every failure is reported to the caller
        json.dump({"error": traceback.format_exc()}, sys.stdout)
        sys.stdout.write("\n")
        return 1
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
