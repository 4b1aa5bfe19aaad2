"""Snapshot and wall heat flow of the gear-splash example (examples/gear_splash.toml).

Run the case first (`sph-thermal run examples/gear_splash.toml`), then
    .venv/bin/python scripts/plot_splash.py [OUTPUT_DIR]
writes docs/img/gear_splash.png: the particles at the last VTK time seen from the side
(oil coloured by temperature, the disk and the housing's back wall in grey), and the heat
flow from the housing and into the disk over time.
"""

import csv
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import meshio
import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "examples/output/gear_splash"
    series = ET.parse(out / "particles.pvd").getroot()
    entries = [(float(d.get("timestep")), d.get("file")) for d in series.iter("DataSet")]
    t_snap, last = entries[-1]
    mesh = meshio.read(out / last)
    pts = mesh.points
    phase = np.asarray(mesh.point_data["phase"]).ravel()
    temp = np.asarray(mesh.point_data["temperature"]).ravel()
    # Phases in case order: oil 0, housing 1, disk 2.
    oil, housing, disk = phase == 0, phase == 1, phase == 2

    with open(out / "monitors.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["time"]) for r in rows])
    q_housing = np.array([float(r["housing.Q"]) for r in rows])
    q_disk = np.array([float(r["disk.Q"]) for r in rows])

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.8), gridspec_kw={"width_ratios": [1.2, 1]})
    back = housing & (pts[:, 1] < pts[:, 1].min() + 0.5e-3)
    ax.scatter(pts[back, 0], pts[back, 2], s=2, c="0.85", marker="s")
    ax.scatter(pts[disk, 0], pts[disk, 2], s=4, c="0.45")
    # Heat has reached only the oil next to the walls in a fraction of a second: colour the
    # range that exists.
    hot = float(np.percentile(temp[oil], 99.5))
    sc = ax.scatter(pts[oil, 0], pts[oil, 2], s=6, c=temp[oil], cmap="inferno", vmin=temp[oil].min(), vmax=hot)
    fig.colorbar(sc, ax=ax, label="oil temperature [K]")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title(f"oil flung by the disk (600 rpm), side view, t = {t_snap:.3f} s")

    bx.plot(t, q_housing, label="housing (360 K, fixed): heat out of the wall")
    bx.plot(t, q_disk, label="disk (390 K at start, evolving): heat out of the disk")
    bx.set_xlabel("t [s]")
    bx.set_ylabel("Q [W]")
    bx.grid(alpha=0.3)
    bx.legend()
    bx.set_title("wall heat flow")
    fig.tight_layout()
    dest = ROOT / "docs/img/gear_splash.png"
    fig.savefig(dest, dpi=110)
    print(
        f"wrote {dest}; snapshot at t = {t_snap:.3f} s; at the end housing Q = {q_housing[-1]:.2f} W,"
        f" disk Q = {q_disk[-1]:.2f} W; oil {temp[oil].min():.2f} .. {temp[oil].max():.2f} K"
    )


if __name__ == "__main__":
    main()
