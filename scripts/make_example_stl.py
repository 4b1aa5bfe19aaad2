"""Writes the STL parts of examples/gearbox_stl.toml and examples/oil_jet_winding.toml
(binary STL, millimetres).

    python3 scripts/make_example_stl.py        # writes examples/stl/*.stl

- examples/stl/housing_cavity.stl: the oil space of a small gearbox housing, 120 x 30 x 100 mm
  (x, y, z), its upper corners chamfered 25 mm like a cast cover; the side faces are cut into
  squares of about 5 mm and the end faces into concentric rings 5 mm apart, so the heat map
  on it has about the resolution of the particles.
- examples/stl/spur_gear.stl: a spur gear, 24 trapezoidal teeth, tip radius 35 mm, root
  radius 30 mm, 12 mm thick, its axis along y through (60, 15, 45) mm.
- examples/stl/end_winding.stl: the end winding of an e-motor stator as a torus about the z
  axis through the origin, major radius 19 mm, minor radius 4.5 mm, centred at z = 12 mm.

Every surface is closed and its triangles face outward (checked here by the signed volume).
Plain Python, no packages: the files are committed, so nobody needs to run this to use them.
"""

import math
import struct
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def write_stl(path, triangles, name):
    """Binary STL of `triangles` (three corner tuples each, outward by corner order)."""
    volume = 0.0
    with open(path, "wb") as f:
        f.write(name.encode().ljust(80, b" ")[:80])
        f.write(struct.pack("<I", len(triangles)))
        for a, b, c in triangles:
            u = [b[k] - a[k] for k in range(3)]
            w = [c[k] - a[k] for k in range(3)]
            n = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]]
            length = math.sqrt(sum(x * x for x in n))
            assert length > 0, "degenerate triangle"
            volume += sum(a[k] * n[k] for k in range(3)) / 6.0
            f.write(struct.pack("<3f", *(x / length for x in n)))
            for p in (a, b, c):
                f.write(struct.pack("<3f", *p))
            f.write(b"\0\0")
    assert volume > 0, f"{path}: triangles face inward"
    return volume


def grid_quad(p0, p1, p3, n_u, n_v):
    """Triangles of the parallelogram p0, p1 (along u), p3 (along v), cut n_u x n_v;
    outward when (p1 - p0) x (p3 - p0) points out."""
    def at(i, j):
        return tuple(p0[k] + (p1[k] - p0[k]) * i / n_u + (p3[k] - p0[k]) * j / n_v for k in range(3))
    out = []
    for i in range(n_u):
        for j in range(n_v):
            a, b, c, d = at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)
            out += [(a, b, c), (a, c, d)]
    return out


def cap(ring, centre, rings, y, up):
    """The flat face of a star-shaped `ring` (x, z points) at height y, as `rings` concentric
    rings about `centre` (the outermost is `ring` itself, so its points match the sides'),
    facing +y when `up`."""
    cx, cz = centre
    m = len(ring)
    def at(i, k):
        if k == rings:
            x, z = ring[i % m]
        else:
            x = cx + (ring[i % m][0] - cx) * k / rings
            z = cz + (ring[i % m][1] - cz) * k / rings
        return (x, y, z)
    tris = []
    for i in range(m):
        t = [((cx, y, cz), at(i, 1), at(i + 1, 1))]
        for k in range(1, rings):
            ai, bi, ao, bo = at(i, k), at(i + 1, k), at(i, k + 1), at(i + 1, k + 1)
            t += [(ai, ao, bo), (ai, bo, bi)]
        tris += t if up else [(a, c, b) for a, b, c in t]
    return tris


def prism(profile, y0, y1, step, radial_step):
    """A prism along y of a star-shaped profile (x, z points in order): side faces cut about
    `step` apart, the two end faces as concentric rings `radial_step` apart."""
    # Points along the profile, every edge cut into pieces about `step` long.
    ring = []
    for k in range(len(profile)):
        (xa, za), (xb, zb) = profile[k], profile[(k + 1) % len(profile)]
        n = max(1, round(math.hypot(xb - xa, zb - za) / step))
        ring += [(xa + (xb - xa) * i / n, za + (zb - za) * i / n) for i in range(n)]
    ny = max(1, round((y1 - y0) / step))
    centre = (sum(p[0] for p in ring) / len(ring), sum(p[1] for p in ring) / len(ring))
    reach = max(math.hypot(x - centre[0], z - centre[1]) for x, z in ring)
    rings = max(1, round(reach / radial_step))
    tris = []
    m = len(ring)
    for k in range(m):
        (xa, za), (xb, zb) = ring[k], ring[(k + 1) % m]
        # Side strip: along the profile edge and along y.
        tris += grid_quad((xa, y0, za), (xb, y0, zb), (xa, y1, za), 1, ny)
    return tris + cap(ring, centre, rings, y0, False) + cap(ring, centre, rings, y1, True)


def orient(tris):
    """The same triangles, turned if they face inward."""
    v = 0.0
    for a, b, c in tris:
        u = [b[k] - a[k] for k in range(3)]
        w = [c[k] - a[k] for k in range(3)]
        n = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]]
        v += sum(a[k] * n[k] for k in range(3))
    return tris if v > 0 else [(a, c, b) for a, b, c in tris]


def housing():
    # x-z profile of the cavity, chamfered at the top corners.
    w, h, ch = 120.0, 100.0, 25.0
    profile = [(0.0, 0.0), (w, 0.0), (w, h - ch), (w - ch, h), (ch, h), (0.0, h - ch)]
    return orient(prism(profile, 0.0, 30.0, 5.0, 5.0))


def gear():
    teeth, r_tip, r_root = 24, 35.0, 30.0
    cx, cz = 60.0, 45.0
    profile = []
    pitch = 2 * math.pi / teeth
    for t in range(teeth):
        a = t * pitch
        # Root, flank up, tip, flank down: a trapezoid tooth.
        for frac, r in ((0.0, r_root), (0.25, r_root), (0.40, r_tip), (0.60, r_tip), (0.75, r_root)):
            profile.append((cx + r * math.cos(a + frac * pitch), cz + r * math.sin(a + frac * pitch)))
    return orient(prism(profile, 9.0, 21.0, 3.0, 5.0))


def torus(major=19.0, minor=4.5, z0=12.0, n_major=96, n_minor=24):
    def at(i, j):
        # Indices wrap, so the seam shares its vertices exactly.
        u, v = 2 * math.pi * (i % n_major) / n_major, 2 * math.pi * (j % n_minor) / n_minor
        r = major + minor * math.cos(v)
        return (r * math.cos(u), r * math.sin(u), z0 + minor * math.sin(v))
    out = []
    for i in range(n_major):
        for j in range(n_minor):
            a, b, c, d = at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)
            out += [(a, b, c), (a, c, d)]
    return orient(out)


def main():
    out = ROOT / "examples" / "stl"
    out.mkdir(parents=True, exist_ok=True)
    for name, tris in (("housing_cavity", housing()), ("spur_gear", gear()), ("end_winding", torus())):
        v = write_stl(out / f"{name}.stl", tris, name)
        print(f"{out / (name + '.stl')}: {len(tris)} triangles, {v / 1e3:.1f} cm^3")


if __name__ == "__main__":
    main()
