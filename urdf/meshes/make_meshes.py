#!/usr/bin/env python3
"""Write the TAGSAM head's surfaces as Wavefront OBJ files (stdlib only).

The study's head (Ballouz et al. 2021, section 2; physics.md 2) is six
primitives: three cylinders (an outer hollow cylinder about 30 cm in
diameter, an inner hollow cylinder about 20 cm, and a deflector cone that
tapers downwards, a cylinder with different end radii) and three disks.
URDF has no open tube, cone or annulus, so each is a mesh here: a surface of
zero thickness, touched by grains from either side, as the study's
primitives are. The reading of where the disks go is in urdf/README.md.

Frame: the head link's (origin at the top of the head, z up; the head spans
z from -0.34 m to 0). Segments: 256 around (a facet's sagitta is 1.1e-5 m
on the 0.15 m tube, 0.2% of the smallest grain radius of the study).

    python3 urdf/meshes/make_meshes.py [OUT_DIR]   # default: this folder

OBJ rather than STL: its text keeps every vertex at full f64 precision
(binary STL stores f32), and its vertices are shared between triangles. The
output is byte-for-byte reproducible; CI regenerates it and compares it with
the committed files.
"""
import math
import os
import sys

SEGMENTS = 256
TOP, BOTTOM = 0.0, -0.34


def ring(r, z, n=SEGMENTS):
    return [(r * math.cos(2 * math.pi * k / n), r * math.sin(2 * math.pi * k / n), z) for k in range(n)]


def band(r_top, z_top, r_bot, z_bot):
    """A surface of revolution between two circles (a tube or a cone frustum)."""
    verts = ring(r_bot, z_bot) + ring(r_top, z_top)
    tris = []
    for k in range(SEGMENTS):
        k1 = (k + 1) % SEGMENTS
        tris.append((k, k1, SEGMENTS + k))
        tris.append((k1, SEGMENTS + k1, SEGMENTS + k))
    return verts, tris


def annulus(r_in, r_out, z):
    """A flat ring (r_in = 0: a full disk, a fan about the centre)."""
    if r_in == 0.0:
        verts = [(0.0, 0.0, z)] + ring(r_out, z)
        return verts, [(0, 1 + k, 1 + (k + 1) % SEGMENTS) for k in range(SEGMENTS)]
    verts = ring(r_in, z) + ring(r_out, z)
    tris = []
    for k in range(SEGMENTS):
        k1 = (k + 1) % SEGMENTS
        tris.append((k, SEGMENTS + k, SEGMENTS + k1))
        tris.append((k, SEGMENTS + k1, k1))
    return verts, tris


SURFACES = {
    # the three cylinders
    "outer_wall.obj": band(0.15, TOP, 0.15, BOTTOM),
    "inner_wall.obj": band(0.10, TOP, 0.10, BOTTOM),
    "deflector_cone.obj": band(0.08, TOP, 0.02, -0.24),
    # the three disks
    "roof.obj": annulus(0.10, 0.15, TOP),
    "inner_roof.obj": annulus(0.0, 0.10, TOP),
    "cone_tip.obj": annulus(0.0, 0.02, -0.24),
}


def write_obj(path, name, verts, tris):
    with open(path, "w") as f:
        f.write(f"# twin TAGSAM head: {name} (urdf/meshes/make_meshes.py)\n")
        f.write(f"o {name}\n")
        for v in verts:
            f.write("v %r %r %r\n" % v)
        for t in tris:
            f.write("f %d %d %d\n" % (t[0] + 1, t[1] + 1, t[2] + 1))


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
    os.makedirs(out, exist_ok=True)
    for name, (verts, tris) in SURFACES.items():
        write_obj(os.path.join(out, name), name[:-4], verts, tris)
        print(f"{os.path.join(out, name)}: {len(verts)} vertices, {len(tris)} triangles")


if __name__ == "__main__":
    main()
