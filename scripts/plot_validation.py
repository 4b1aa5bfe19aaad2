"""Plots SPH against the closed forms for the slab and the composite slab.

    python scripts/plot_validation.py   # runs the Rust example, writes docs/img/*.png
"""
import csv
import pathlib
import subprocess
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
DATA = ROOT / "docs" / "data"
IMG = ROOT / "docs" / "img"


def rows(name):
    with open(DATA / name, newline="") as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


def main():
    subprocess.run(
        ["cargo", "run", "--release", "--quiet", "--example", "validation_profiles", "--", str(DATA)],
        cwd=ROOT,
        check=True,
    )
    IMG.mkdir(parents=True, exist_ok=True)

    by_time = defaultdict(list)
    for r in rows("slab.csv"):
        by_time[r["t"]].append(r)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for i, (t, rs) in enumerate(sorted(by_time.items())):
        x = [1000 * r["x"] for r in rs]
        ax.plot(x, [r["T_exact"] for r in rs], "-", color=f"C{i}", label=f"exact, t = {t:.0f} s")
        ax.plot(x, [r["T_sph"] for r in rs], "o", ms=3, color=f"C{i}", label=f"SPH, t = {t:.0f} s")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("T [K]")
    ax.set_title("Water slab between walls at 350 K and 300 K (dx = 1 mm)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(IMG / "slab.png", dpi=120)

    rs = rows("composite_slab.csv")
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    x = [1000 * r["x"] for r in rs]
    ax.plot(x, [r["T_exact"] for r in rs], "-", label="exact (steady)")
    ax.plot(x, [r["T_sph"] for r in rs], "o", ms=3, label="SPH")
    ax.axvline(20, color="grey", lw=0.8, ls="--")
    ax.text(10, 395, "ceramic, k = 1", ha="center", va="top")
    ax.text(30, 395, "steel, k = 20", ha="center", va="top")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("T [K]")
    ax.set_title("Composite slab at steady state (harmonic-mean conductivity)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(IMG / "composite_slab.png", dpi=120)
    print(f"wrote {IMG / 'slab.png'} and {IMG / 'composite_slab.png'}")


if __name__ == "__main__":
    sys.exit(main())
