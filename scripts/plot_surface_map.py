"""Heat-transfer maps of the STL examples, from the last maps a run wrote.

    sph-thermal run examples/gearbox_stl.toml
    .venv/bin/python scripts/plot_surface_map.py [OUTPUT_DIR]
writes docs/img/gearbox_htc.png: the time-averaged heat flux and heat-transfer coefficient of
the housing (its front wall left out, to see in) and of the gear, on their STL triangles.

    sph-thermal run examples/oil_jet_winding.toml
    .venv/bin/python scripts/plot_surface_map.py winding [OUTPUT_DIR]
writes docs/img/winding_htc.png: the same for the end winding under its three jets, seen from
the front (+z) and from above.
"""

import base64
import struct
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

ROOT = Path(__file__).resolve().parent.parent
TYPES = {"Float64": ("d", 8), "Int64": ("q", 8), "UInt8": ("B", 1), "Int32": ("i", 4)}


def array(node):
    """A binary-inline VTK DataArray (UInt64 length header, base64)."""
    raw = base64.b64decode(node.text.strip())
    (n,) = struct.unpack("<Q", raw[:8])
    code, size = TYPES[node.get("type")]
    values = struct.unpack(f"<{n // size}{code}", raw[8 : 8 + n])
    k = int(node.get("NumberOfComponents", "1"))
    return np.array(values).reshape(-1, k) if k > 1 else np.array(values)


def read_vtp(path):
    root = ET.parse(path).getroot()
    piece = root.find("PolyData/Piece")
    points = array(piece.find("Points/DataArray"))
    conn = array(piece.find("Polys/DataArray[@Name='connectivity']")).reshape(-1, 3)
    cells = {d.get("Name"): array(d) for d in piece.find("CellData")}
    return points, conn, cells


def last_map(out, name):
    series = ET.parse(out / f"surface_{name}.pvd").getroot()
    t, f = [(float(d.get("timestep")), d.get("file")) for d in series.iter("DataSet")][-1]
    return t, read_vtp(out / f)


def panel(ax, points, conn, values, title, keep=None, vmin=None, vmax=None):
    tris = points[conn] * 1e3  # mm
    if keep is not None:
        tris, values = tris[keep], values[keep]
    coll = Poly3DCollection(tris, cmap="inferno", edgecolor="none")
    coll.set_array(values)
    coll.set_clim(vmin if vmin is not None else values.min(), vmax if vmax is not None else values.max())
    ax.add_collection3d(coll)
    lo, hi = points.min(axis=0) * 1e3, points.max(axis=0) * 1e3
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    ax.set_xlabel("x [mm]")
    ax.set_zlabel("z [mm]")
    ax.set_yticks([])
    ax.view_init(elev=18, azim=-72)
    ax.set_title(title, fontsize=10)
    return coll


def winding(out):
    t, (p, c, cells) = last_map(out, "winding")
    fig = plt.figure(figsize=(12, 9))
    rows = (
        ("q_avg", 1e-3, "q_avg [kW/m²]", "heat flux out of the winding"),
        ("htc_avg", 1.0, "htc_avg [W/m²/K]", "htc = <q> / <T_surface - T_ref>"),
    )
    # Unrolled: the angle about the motor axis against the angle about the winding's own
    # circle (0 on its outer face, toward the housing and the jets).
    centre = p[c].mean(axis=1)
    theta = np.degrees(np.arctan2(centre[:, 1], centre[:, 0]))
    radial = np.hypot(centre[:, 0], centre[:, 1]) - 0.019
    phi = np.degrees(np.arctan2(centre[:, 2] - 0.012, radial))
    for r, (key, scale, label, what) in enumerate(rows):
        ax = fig.add_subplot(2, 2, 2 * r + 1, projection="3d")
        coll = panel(ax, p, c, cells[key] * scale, f"{what}, from the front (+z)", None, 0.0)
        ax.view_init(elev=90, azim=-90)
        ax.set_ylabel("y [mm]")
        fig.colorbar(coll, ax=ax, shrink=0.6, label=label)
        ax = fig.add_subplot(2, 2, 2 * r + 2)
        sc = ax.scatter(theta, phi, c=cells[key] * scale, s=16, marker="s", cmap="inferno", vmin=0.0)
        for jet in (30, 90, 150):
            ax.axvline(jet, color="w", lw=0.6, ls=":")
        ax.set_xlabel("angle about the motor axis [deg] (jets dotted)")
        ax.set_ylabel("angle about the winding's section [deg]\n(0: outer face)")
        ax.set_title(f"{what}, unrolled", fontsize=10)
        fig.colorbar(sc, ax=ax, label=label)
    fig.suptitle(f"examples/oil_jet_winding.toml: the winding's maps averaged over 0.02 to {t:.2f} s")
    fig.tight_layout()
    dest = ROOT / "docs/img/winding_htc.png"
    fig.savefig(dest, dpi=110)
    print(f"wrote {dest}")
    total = float(np.sum(cells["q_avg"] * cells["area"]))
    top = cells["q_avg"][np.argsort(cells["q_avg"])[-50:]].mean()
    print(f"winding: sum q_avg A = {total:.4f} W, mean q_avg {total / cells['area'].sum():.1f} W/m², "
          f"the 50 highest triangles {top:.1f} W/m²")


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "winding":
        out = Path(sys.argv[2]) if len(sys.argv) > 2 else ROOT / "examples/output/oil_jet_winding"
        return winding(out)
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "examples/output/gearbox_stl"
    fig = plt.figure(figsize=(11, 9))
    t, (p, c, cells) = last_map(out, "housing")
    # Leave out the front wall (outward normal -y) to see into the housing.
    tri = p[c]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    keep = normal[:, 1] > -0.5 * np.linalg.norm(normal, axis=1)
    tg, (pg, cg, gear) = last_map(out, "gear")
    rows = (
        ("q_avg", 1e-3, "q_avg [kW/m²]", "heat flux out of the wall"),
        ("htc_avg", 1.0, "htc_avg [W/m²/K]", "htc = <q> / <T_surface - T_ref>"),
    )
    for r, (key, scale, label, what) in enumerate(rows):
        ax = fig.add_subplot(2, 2, 2 * r + 1, projection="3d")
        coll = panel(ax, p, c, cells[key] * scale, f"housing (front wall removed): {what}", keep, 0.0)
        fig.colorbar(coll, ax=ax, shrink=0.6, label=label)
        ax = fig.add_subplot(2, 2, 2 * r + 2, projection="3d")
        coll = panel(ax, pg, cg, gear[key] * scale, f"gear: {what}", None, 0.0)
        fig.colorbar(coll, ax=ax, shrink=0.6, label=label)
    cells = gear
    fig.suptitle(f"examples/gearbox_stl.toml: surface maps averaged over 0.01 to {t:.2f} s (600 rpm)")
    fig.tight_layout()
    dest = ROOT / "docs/img/gearbox_htc.png"
    fig.savefig(dest, dpi=110)
    print(f"wrote {dest}")
    total = float(np.sum(cells["q_avg"] * cells["area"]))
    print(f"gear: sum q_avg A = {total:.4f} W")


if __name__ == "__main__":
    main()
