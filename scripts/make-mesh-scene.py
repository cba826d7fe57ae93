#!/usr/bin/env python3
"""Writes the meshes of csg-scenes/meshes.ron into csg-scenes/meshes/.

Three closed, outward-oriented meshes, one per file format the kernel reads:

* star.obj: a twisted star prism. Its cross-section is a five-pointed star
  (a non-convex 10-gon); the prism is stacked in layers, each turned a
  little further, so the sides are quads. The top and bottom caps are each
  one 10-vertex polygon, which the kernel triangulates.
* gem.off: a faceted gem: an octagonal table (one polygon), a crown of
  triangles down to a 16-sided girdle band of quads, and a pavilion of
  triangles and kites down to a culet point.
* knot.stl: a (2, 3) torus knot swept by a round tube, as binary STL.

It also writes csg-scenes/meshes.scad, the same three solids in OpenSCAD:
the gem and the knot by `import`, the star prism inline as a `polyhedron`
whose faces run clockwise seen from outside, as OpenSCAD wants them (the
kernel turns a mesh that is inside out as a whole outward).

The script checks every mesh before it writes it: every directed edge a→b
of every face is used once, and b→a once too (closed and consistently
oriented), no face repeats a vertex, the signed volume is positive
(outward), and the knot's tube never meets itself. The output depends only
on the constants below, so the files are reproducible: run this from the
repository root and commit its output.

    python3 scripts/make-mesh-scene.py             # writes csg-scenes/meshes/ and meshes.scad
    python3 scripts/make-mesh-scene.py -o DIR      # or elsewhere (DIR/meshes/, DIR/meshes.scad)
"""

import argparse
import math
import os
import struct
import sys

# The star prism: tips, radii of the tips and of the notches, height,
# layers and the total twist.
STAR_TIPS = 5
STAR_OUTER = 1.0
STAR_INNER = 0.45
STAR_HEIGHT = 1.5
STAR_LAYERS = 12
STAR_TWIST_DEG = 48.0

# The gem: girdle radius, table radius and the heights of the table, the
# girdle band and the culet (z = 0 is the middle of the girdle).
GEM_GIRDLE = 1.0
GEM_TABLE = 0.55
GEM_TABLE_Z = 0.42
GEM_GIRDLE_HALF = 0.03
GEM_CULET_Z = -0.95

# The torus knot: it winds P times around the axis and Q times through the
# hole, on a torus of radii KNOT_R and KNOT_r, swept by a tube of radius
# KNOT_TUBE with KNOT_SEGMENTS rings of KNOT_SIDES vertices.
KNOT_P = 2
KNOT_Q = 3
KNOT_R = 1.0
KNOT_r = 0.42
KNOT_TUBE = 0.2
KNOT_SEGMENTS = 180
KNOT_SIDES = 12


def fmt(x):
    """A coordinate, short and exact enough: 6 decimals, no trailing zeros."""
    s = f"{x:.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def norm(a):
    n = math.sqrt(dot(a, a))
    return (a[0] / n, a[1] / n, a[2] / n)


def signed_volume(verts, faces):
    """The signed volume enclosed by the polygons, from a fan of each."""
    v6 = 0.0
    for f in faces:
        p0 = verts[f[0]]
        for i in range(1, len(f) - 1):
            v6 += dot(p0, cross(verts[f[i]], verts[f[i + 1]]))
    return v6 / 6.0


def check_solid(name, verts, faces):
    """Fails unless the polygons bound a solid, outward; returns its volume.

    Every directed edge a→b must occur exactly once, and so must b→a.
    """
    directed = {}
    for k, f in enumerate(faces):
        if len(set(f)) != len(f):
            sys.exit(f"{name}: face {k} repeats a vertex: {f}")
        for i in range(len(f)):
            e = (f[i], f[(i + 1) % len(f)])
            directed[e] = directed.get(e, 0) + 1
    for (a, b), n in directed.items():
        if n != 1 or directed.get((b, a), 0) != 1:
            sys.exit(f"{name}: edge {a}->{b} is used {n} times, {b}->{a} {directed.get((b, a), 0)} times")
    used = {i for f in faces for i in f}
    if len(used) != len(verts):
        sys.exit(f"{name}: {len(verts) - len(used)} vertices are used by no face")
    vol = signed_volume(verts, faces)
    if vol <= 0:
        sys.exit(f"{name}: the signed volume {vol} is not positive (faces point inward)")
    return vol


def triangle_count(faces):
    return sum(len(f) - 2 for f in faces)


def star_prism():
    """The twisted star prism: (vertices, faces), caps as single polygons."""
    n = 2 * STAR_TIPS
    verts = []
    for layer in range(STAR_LAYERS + 1):
        z = STAR_HEIGHT * layer / STAR_LAYERS
        turn = math.radians(STAR_TWIST_DEG) * layer / STAR_LAYERS
        for i in range(n):
            r = STAR_OUTER if i % 2 == 0 else STAR_INNER
            a = math.pi / 2 + 2 * math.pi * i / n + turn
            verts.append((r * math.cos(a), r * math.sin(a), z))

    def at(layer, i):
        return layer * n + i % n

    # Counterclockwise seen from above: the top faces up, the bottom
    # (reversed) faces down, and each side quad faces out.
    faces = [[at(0, i) for i in reversed(range(n))], [at(STAR_LAYERS, i) for i in range(n)]]
    for layer in range(STAR_LAYERS):
        for i in range(n):
            faces.append([at(layer, i), at(layer, i + 1), at(layer + 1, i + 1), at(layer + 1, i)])
    return verts, faces


def gem():
    """The faceted gem: (vertices, faces), the table as one octagon."""
    verts = []

    def ring(count, radius, z, phase):
        start = len(verts)
        for i in range(count):
            a = phase + 2 * math.pi * i / count
            verts.append((radius * math.cos(a), radius * math.sin(a), z))
        return start

    table = ring(8, GEM_TABLE, GEM_TABLE_Z, 0.0)
    upper = ring(16, GEM_GIRDLE, GEM_GIRDLE_HALF, 0.0)
    lower = ring(16, GEM_GIRDLE, -GEM_GIRDLE_HALF, 0.0)
    # The pavilion's kites meet halfway down, between the main facets.
    mid_z = 0.45 * GEM_CULET_Z
    mid_r = GEM_GIRDLE * (1 - 0.45) * 1.04
    mid = ring(8, mid_r, mid_z, math.pi / 8)
    verts.append((0.0, 0.0, GEM_CULET_Z))
    culet = len(verts) - 1

    def t(i):
        return table + i % 8

    def u(j):
        return upper + j % 16

    def d(j):
        return lower + j % 16

    def m(i):
        return mid + i % 8

    faces = [[t(i) for i in range(8)]]
    for i in range(8):
        # Crown: a bezel triangle under each table edge, and two star
        # triangles from each table corner down to the girdle.
        faces.append([t(i), u(2 * i + 1), t(i + 1)])
        faces.append([t(i), u(2 * i), u(2 * i + 1)])
        faces.append([t(i + 1), u(2 * i + 1), u(2 * i + 2)])
    for j in range(16):
        faces.append([u(j), d(j), d(j + 1), u(j + 1)])
    for i in range(8):
        # Pavilion: two girdle triangles per mid vertex, and a triangle to
        # the culet from each mid edge's girdle corner.
        faces.append([d(2 * i), m(i), d(2 * i + 1)])
        faces.append([d(2 * i + 1), m(i), d(2 * i + 2)])
        faces.append([d(2 * i + 2), m(i), m(i + 1)])
        faces.append([m(i), culet, m(i + 1)])
    return verts, faces


def knot_point(t):
    """The torus knot's centre line at parameter t in [0, 2π)."""
    rr = KNOT_R + KNOT_r * math.cos(KNOT_Q * t)
    return (rr * math.cos(KNOT_P * t), rr * math.sin(KNOT_P * t), KNOT_r * math.sin(KNOT_Q * t))


def knot():
    """The knot tube as triangles: (vertices, faces)."""
    step = 2 * math.pi / KNOT_SEGMENTS
    centres = [knot_point(k * step) for k in range(KNOT_SEGMENTS)]
    # The tube must not meet itself: centre-line points further apart along
    # the curve than a tube's width must stay more than a width apart.
    width = 2 * KNOT_TUBE
    for a in range(KNOT_SEGMENTS):
        for b in range(a + 1, KNOT_SEGMENTS):
            along = min(b - a, KNOT_SEGMENTS - (b - a)) * step * KNOT_R
            if along > 2 * width:
                gap = math.dist(centres[a], centres[b])
                if gap <= width * 1.05:
                    sys.exit(f"knot: the tube meets itself near t = {a * step:.3f} and {b * step:.3f}")
    verts = []
    for k in range(KNOT_SEGMENTS):
        t = k * step
        c = centres[k]
        # A frame from central differences: tangent, and a normal towards
        # the torus's core circle, made perpendicular to the tangent.
        tangent = norm(sub(knot_point(t + 1e-4), knot_point(t - 1e-4)))
        core = (KNOT_R * math.cos(KNOT_P * t), KNOT_R * math.sin(KNOT_P * t), 0.0)
        towards = sub(core, c)
        towards = sub(towards, tuple(dot(towards, tangent) * x for x in tangent))
        normal = norm(towards)
        binormal = cross(tangent, normal)
        for s in range(KNOT_SIDES):
            a = 2 * math.pi * s / KNOT_SIDES
            ca, sa = math.cos(a), math.sin(a)
            verts.append(tuple(c[i] + KNOT_TUBE * (ca * normal[i] + sa * binormal[i]) for i in range(3)))

    def at(k, s):
        return (k % KNOT_SEGMENTS) * KNOT_SIDES + s % KNOT_SIDES

    faces = []
    for k in range(KNOT_SEGMENTS):
        for s in range(KNOT_SIDES):
            a, b, c, d = at(k, s), at(k + 1, s), at(k + 1, s + 1), at(k, s + 1)
            faces.append([a, b, c])
            faces.append([a, c, d])
    if signed_volume(verts, faces) < 0:
        faces = [list(reversed(f)) for f in faces]
    return verts, faces


def write_obj(path, verts, faces, comment):
    with open(path, "w", newline="\n") as out:
        out.write(f"# {comment}\n# Written by scripts/make-mesh-scene.py.\n")
        for v in verts:
            out.write("v " + " ".join(fmt(x) for x in v) + "\n")
        for f in faces:
            out.write("f " + " ".join(str(i + 1) for i in f) + "\n")


def write_off(path, verts, faces, comment):
    with open(path, "w", newline="\n") as out:
        out.write(f"OFF\n# {comment}\n# Written by scripts/make-mesh-scene.py.\n")
        out.write(f"{len(verts)} {len(faces)} 0\n")
        for v in verts:
            out.write(" ".join(fmt(x) for x in v) + "\n")
        for f in faces:
            out.write(f"{len(f)} " + " ".join(str(i) for i in f) + "\n")


def write_binary_stl(path, verts, faces, comment):
    """Triangles only. Each corner is written as the same f32 triple
    wherever it occurs, so a reader that welds identical corners recovers
    the shared vertices."""
    header = comment.encode("ascii")[:80].ljust(80, b" ")
    with open(path, "wb") as out:
        out.write(header)
        out.write(struct.pack("<I", len(faces)))
        for f in faces:
            a, b, c = (verts[i] for i in f)
            n = cross(sub(b, a), sub(c, a))
            length = math.sqrt(dot(n, n))
            n = tuple(x / length for x in n) if length > 0 else (0.0, 0.0, 0.0)
            out.write(struct.pack("<12fH", *n, *a, *b, *c, 0))


SCAD_HEAD = """\
// meshes.scad: meshes.ron in OpenSCAD, written by scripts/make-mesh-scene.py
// (edit the script, not this file). The gem and the knot are imported from
// meshes/; the twisted star prism is a polyhedron, its 10-gon caps given
// as single faces and its faces clockwise seen from outside, as OpenSCAD
// wants them. The spheres, cubes and cylinders are exact: $fn is ignored.
// It has no scene, so it renders with the default camera, light and ground.
$fn = 64;

"""

SCAD_BODY = """\
color("Goldenrod") translate([-2.1, 0.9, 0]) rotate([0, 0, 8]) difference() {
  star();
  color("SteelBlue") translate([0, 0, 1.62]) sphere(r = 0.52);
}

color("CornflowerBlue") translate([0, -0.9, 0.77]) scale(1.1) difference() {
  intersection() {
    import("meshes/gem.off");
    color("Gold") translate([-1.5, -0.8, -0.7]) cube([3, 2.3, 2]);
  }
  color("Gold") cylinder(h = 2, r = 0.28, center = true);
}

color("LightSalmon") translate([2.2, 0.9, 0.53]) rotate([0, 0, 20]) scale(0.85) difference() {
  union() {
    import("meshes/knot.stl");
    color("Firebrick") rotate([0, 90, 0]) cylinder(h = 3.6, r = 0.12, center = true);
  }
  color("SeaGreen") translate([-1.06, -1.52, 0]) cylinder(h = 2, r = 0.5, center = true);
}
"""


def write_scad(path, verts, faces):
    """The OpenSCAD scene, with the star prism inline as a polyhedron."""
    points = ",\n    ".join("[" + ", ".join(fmt(x) for x in v) + "]" for v in verts)
    polys = ",\n    ".join("[" + ", ".join(str(i) for i in reversed(f)) + "]" for f in faces)
    star = (
        "// The star prism, inline: OpenSCAD 2021 reads no OBJ, and the subset has\n"
        "// no modules, so the polyhedron stands where it is used.\n"
    )
    body = SCAD_BODY.replace(
        "  star();\n",
        f"  polyhedron(\n    points = [\n    {points}],\n    faces = [\n    {polys}]);\n",
    )
    with open(path, "w", newline="\n") as out:
        out.write(SCAD_HEAD)
        out.write(star)
        out.write(body)


def f32(v):
    """A vertex rounded as binary STL stores it."""
    return tuple(struct.unpack("<3f", struct.pack("<3f", *v)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--out-dir", default="csg-scenes", help="the scene folder")
    args = parser.parse_args()
    mesh_dir = os.path.join(args.out_dir, "meshes")
    os.makedirs(mesh_dir, exist_ok=True)

    verts, faces = star_prism()
    write_scad(os.path.join(args.out_dir, "meshes.scad"), verts, faces)
    vol = check_solid("star", verts, faces)
    write_obj(os.path.join(mesh_dir, "star.obj"), verts, faces,
              f"A twisted {STAR_TIPS}-pointed star prism: {2 * STAR_TIPS}-gon caps, quad sides.")
    print(f"star.obj: {len(verts)} vertices, {len(faces)} faces, {triangle_count(faces)} triangles, volume {vol:.6f}")

    verts, faces = gem()
    vol = check_solid("gem", verts, faces)
    write_off(os.path.join(mesh_dir, "gem.off"), verts, faces,
              "A faceted gem: octagonal table, crown, girdle band of quads, pavilion.")
    print(f"gem.off: {len(verts)} vertices, {len(faces)} faces, {triangle_count(faces)} triangles, volume {vol:.6f}")

    verts, faces = knot()
    # Check what the file will hold: corners rounded to f32 must stay
    # distinct, or welding would merge vertices.
    if len({f32(v) for v in verts}) != len(verts):
        sys.exit("knot: two vertices round to the same f32 corner")
    vol = check_solid("knot", [f32(v) for v in verts], faces)
    write_binary_stl(os.path.join(mesh_dir, "knot.stl"), verts, faces,
                     f"A ({KNOT_P}, {KNOT_Q}) torus knot tube. scripts/make-mesh-scene.py")
    print(f"knot.stl: {len(verts)} vertices, {len(faces)} triangles, volume {vol:.6f}")


if __name__ == "__main__":
    main()
