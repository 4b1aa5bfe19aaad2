"""The three masters of examples/coupling.py over a range of jacket heat capacities C and
communication steps h: the README's table "Coupling that stays stable", and a plot of the
explicit master diverging beside the stable ones.

    python examples/coupling_stability.py SPH.fmu SPH_ROBIN.fmu MASS.fmu [--plot out.png]

SPH.fmu is examples/emotor_cooling.toml packed, SPH_ROBIN.fmu examples/emotor_robin.toml,
MASS.fmu examples/thermal_mass.py built with pythonfmu's --handle-state. Each (C, h) runs
1800 s; the reference of each master is the same master at h = 1 s.
"""
import argparse

from coupling import explicit, implicit, robin

CASES = [(400.0, 300.0), (40.0, 20.0), (40.0, 100.0), (40.0, 300.0), (4.0, 20.0)]


def direction_changes(run):
    t = [r[3] for r in run.rows]
    d = [b - a for a, b in zip(t, t[1:])]
    return sum(1 for a, b in zip(d, d[1:]) if a * b < 0)


def gap(run, ref):
    at = {round(r[0], 6): r[3] for r in ref.rows}
    return max(abs(r[3] - at[round(r[0], 6)]) for r in run.rows)


def describe(run, ref):
    if run.diverged:
        return f"diverges ({run.diverged})"
    its = run.iterations
    extra = f", {sum(its) / len(its):.1f} iterations a step" if max(its) > 1 else ""
    return (
        f"ends at {run.rows[-1][3]:.1f} K, {direction_changes(run)} direction changes, "
        f"within {gap(run, ref):.2f} K of h = 1 s{extra}; budget {run.budget['relative_error']:.0e}"
    )


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sph")
    p.add_argument("sph_robin")
    p.add_argument("mass")
    p.add_argument("--plot")
    p.add_argument("--t-end", type=float, default=1800.0)
    a = p.parse_args()
    masters = {
        "explicit": lambda C, h: explicit(a.sph, a.mass, C=C, h=h, t_end=a.t_end),
        "Robin": lambda C, h: robin(a.sph_robin, a.mass, C=C, h=h, t_end=a.t_end, G=C / h),
        "implicit": lambda C, h: implicit(a.sph, a.mass, C=C, h=h, t_end=a.t_end),
    }
    print("| C [J/K] | h [s] | explicit | Robin (G_ext = C/h) | implicit |")
    print("|---|---|---|---|---|")
    refs = {}
    kept = {}
    for C, h in CASES:
        cells = []
        for name, master in masters.items():
            # Robin's conductance follows h: its reference keeps the same G at 1 s.
            key = (name, C, C / h if name == "Robin" else None)
            if key not in refs:
                if name == "Robin":
                    refs[key] = robin(a.sph_robin, a.mass, C=C, h=1.0, t_end=a.t_end, G=C / h)
                else:
                    refs[key] = masters[name](C, 1.0)
            r = master(C, h)
            kept[(name, C, h)] = r
            cells.append(describe(r, refs[key]))
        print(f"| {C:g} | {h:g} | " + " | ".join(cells) + " |", flush=True)
    if a.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        C, h = 4.0, 20.0
        fig, ax = plt.subplots(figsize=(7, 4))
        ref = refs[("explicit", C, None)]
        ax.plot([r[0] for r in ref.rows], [r[3] for r in ref.rows], "k-", lw=1, label="explicit, h = 1 s (reference)")
        rref = refs[("Robin", C, C / h)]
        ax.plot([r[0] for r in rref.rows], [r[3] for r in rref.rows], "C2--", lw=1, label=f"Robin (G = {C / h:g} W/K), h = 1 s")
        for name, style in [("explicit", "C3o-"), ("implicit", "C0s-"), ("Robin", "C2^-")]:
            r = kept[(name, C, h)]
            ax.plot([x[0] for x in r.rows], [x[3] for x in r.rows], style, ms=4, label=f"{name}, h = {h:g} s")
        ax.set_ylim(300, 330)
        ax.set_xlim(0, 600)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("jacket T [K]")
        ax.set_title(f"A {C:g} J/K jacket coupled at h = {h:g} s")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(a.plot, dpi=120)
        print(f"wrote {a.plot}")


if __name__ == "__main__":
    main()
