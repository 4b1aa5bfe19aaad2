#!/usr/bin/env python3
"""Cost per particle-step of the moving fluid from 1e5 to 1.5e6 particles: DualSPHysics' dam
break (benches/cases/dambreak_dualsphysics.toml) at smaller spacings, walls kept 3 layers
thick, each timed by `sph-thermal bench --steps N` (1 and all threads).

    python3 scripts/bench_scaling.py [--steps 3] [--tool target/release/sph-thermal]
"""
import argparse
import pathlib
import re
import subprocess
import tempfile

BASE = pathlib.Path(__file__).resolve().parent.parent / "benches/cases/dambreak_dualsphysics.toml"
# Spacings for about 1.2e5, 2.6e5 (the case itself), 8.7e5, 1.5e6 and 2.0e6 particles.
SPACINGS = [0.0116, 0.0085, 0.00536, 0.0043, 0.0039]


def variant(dp: float) -> str:
    """The case at spacing dp: geometry as drawn, walls and domain margins 3 dp thick."""
    text = BASE.read_text()
    w = 3 * dp
    text = re.sub(r"^dx = .*$", f"dx = {dp}", text, flags=re.M)
    text = re.sub(r'^directory = .*$', 'directory = "out"', text, flags=re.M)
    # The drawn wall thickness (0.0255 m = 3 x 0.0085) becomes 3 dp.
    text = text.replace("0.0255", repr(w)).replace("1.6255", repr(1.6 + w))
    text = text.replace("0.6955", repr(0.67 + w)).replace("0.4675", repr(0.4 + 2.5 * w))
    return text


def fluid_particles(tool: str, case: pathlib.Path) -> int:
    """The FLUID phases' particle count, as `sph-thermal check` prints it."""
    out = subprocess.run([tool, "check", "--stability-iterations", "0", str(case)],
                         check=True, capture_output=True, text=True).stdout
    return sum(int(line.split()[2]) for line in out.splitlines()
               if len(line.split()) >= 3 and line.split()[1] == "FLUID")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--tool", default="target/release/sph-thermal")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = []
        for dp in SPACINGS:
            case = pathlib.Path(tmp) / f"dambreak_dp{dp}.toml"
            case.write_text(variant(dp))
            fluid = fluid_particles(args.tool, case)
            out = subprocess.run([args.tool, "bench", "--steps", str(args.steps), str(case)],
                                 check=True, capture_output=True, text=True).stdout
            print(out, end="", flush=True)
            for line in out.splitlines()[1:]:
                f = line.split()
                if f and f[0].startswith("dambreak_dp"):
                    rows.append((dp, int(f[1]), int(f[2]), fluid, float(f[8])))
        # The walls keep 3 layers at every spacing, so the fluid's share of the particles
        # grows as dp shrinks; walls cost less than fluid (only those near the fluid take a
        # pass), so the cost per fluid particle-step is the figure that shows the code's own
        # scaling, beside the cost per particle-step.
        print("\ndp [m]   threads  particles      fluid  ns per particle-step  ns per fluid particle-step")
        for dp, threads, n, fluid, rate in rows:
            print(f"{dp:<8} {threads:>7} {n:>10} {fluid:>10} {1e9 / rate:>21.0f} "
                  f"{1e9 * n / (rate * fluid):>27.0f}")
        for threads in sorted({r[1] for r in rows}):
            per = [1e9 / r[4] for r in rows if r[1] == threads]
            per_fluid = [1e9 * r[2] / (r[4] * r[3]) for r in rows if r[1] == threads]
            print(f"{threads} thread(s): largest / smallest cost {max(per) / min(per):.2f}x per "
                  f"particle-step, {max(per_fluid) / min(per_fluid):.2f}x per fluid particle-step")


if __name__ == "__main__":
    main()
