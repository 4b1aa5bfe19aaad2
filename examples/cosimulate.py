"""Co-simulates the SPH FMU with a lumped thermal mass (pythonfmu) under a fixed-step
Gauss-Seidel master, and checks the energy budget of the coupled system.

    python examples/cosimulate.py SPH.fmu MASS.fmu [--plot out.png]

Each communication step: the mass's temperature goes to the SPH wall (`housing.T`), the SPH
FMU steps, its step-averaged heat flow `housing.Q` goes to the mass (as `-housing.Q`: heat
the SPH side gives the housing), and the mass steps over the same interval. Because `Q` is
the energy moved in the step over its length, the mass receives exactly what the particles
gave, and the budget closes to round-off.
"""
import argparse

from coupling import explicit


def cosimulate(sph_path, mass_path, t_end=1800.0, h=2.0, q_in=6.0):
    """The explicit (Dirichlet-Neumann) master of examples/coupling.py: rows and budget."""
    r = explicit(sph_path, mass_path, h=h, t_end=t_end, q_in=q_in)
    return r.rows, r.budget


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sph")
    p.add_argument("mass")
    p.add_argument("--plot", help="write a PNG of the temperatures and the heat flow")
    p.add_argument("--t-end", type=float, default=1800.0)
    p.add_argument("--step", type=float, default=2.0)
    p.add_argument("--q-in", type=float, default=6.0, help="winding losses [W per m depth]")
    a = p.parse_args()
    rows, budget = cosimulate(a.sph, a.mass, a.t_end, a.step, a.q_in)
    print(f"{'t [s]':>8} {'winding T [K]':>14} {'oil T [K]':>10} {'jacket T [K]':>13} {'Q to jacket [W]':>16} {'htc [W/m2K]':>12}")
    every = max(1, len(rows) // 12)
    for r in rows[every - 1 :: every]:
        print(f"{r[0]:8.0f} {r[1]:14.3f} {r[2]:10.3f} {r[3]:13.3f} {r[4]:16.4f} {r[5]:12.2f}")
    print(
        "energy budget: generated {generated:.3f} J = stored in SPH {stored_sph:.3f} J"
        " + stored in jacket {stored_mass:.3f} J + lost to ambient {lost_ambient:.3f} J;"
        " relative error {relative_error:.3e}".format(**budget)
    )
    if a.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        t = [r[0] for r in rows]
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        ax1.plot(t, [r[1] for r in rows], label="winding (SPH, evolving wall)")
        ax1.plot(t, [r[2] for r in rows], label="oil mean (SPH)")
        ax1.plot(t, [r[3] for r in rows], label="cooling jacket (lumped FMU)")
        ax1.set_ylabel("T [K]")
        ax1.legend()
        ax2.plot(t, [r[4] for r in rows], color="C3")
        ax2.set_ylabel("heat to jacket [W/m]")
        ax2.set_xlabel("t [s]")
        fig.suptitle("SPH FMU coupled to a lumped thermal mass (fmpy master)")
        fig.tight_layout()
        fig.savefig(a.plot, dpi=120)
        print(f"wrote {a.plot}")


if __name__ == "__main__":
    main()
