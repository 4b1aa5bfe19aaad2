"""Oil-jet cooling of an e-motor end winding in its cooling circuit: the SPH FMU of
examples/oil_jet_winding.toml coupled to a sump with a cooler (examples/oil_sump.py, pythonfmu)
by a fixed-step master, the rotor's speed and the winding's copper losses following a short
drive cycle.

    sph-thermal fmu examples/oil_jet_winding.toml -o output/oil_jet_winding.fmu
    pythonfmu build -f examples/oil_sump.py -d output
    python examples/oil_jet_circuit.py output/oil_jet_winding.fmu output/OilSump.fmu \\
        --plot output/oil_jet_circuit.png

Each step: the sump's temperature goes to the jets (`jet_*.T`) with the pump's mass flow
(`jet_*.mdot`), the drive cycle to `rotor.rpm` (reached at a constant acceleration over the
step) and `winding.Q_in`; after the SPH step the drain's `drain.mdot`, `drain.H` and the jets'
delivered `jet_*.mdot_delivered`, `jet_*.H` go to the sump, which then steps. The coupled
energy budget (SPH model, sump, cooler, housing, rotor, copper losses) closes to round-off,
since every flow is exchanged as the energy the particles actually moved in the step.
"""
import argparse
import math
import shutil
import tempfile

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

JETS = ("jet_a", "jet_b", "jet_c")
# Drive cycle: time [s], rotor speed [rpm], copper losses [W]; linear between the points.
CYCLE = [(0.0, 1000.0, 150.0), (0.03, 2400.0, 400.0), (0.07, 2400.0, 400.0), (0.1, 600.0, 100.0)]
PUMP = 0.023  # mass flow per jet [kg/s]
HOUSING_T = 330.0  # housing and rotor [K]


def cycle(t):
    for (t0, r0, q0), (t1, r1, q1) in zip(CYCLE, CYCLE[1:]):
        if t <= t1:
            f = (t - t0) / (t1 - t0)
            return r0 + f * (r1 - r0), q0 + f * (q1 - q0)
    return CYCLE[-1][1], CYCLE[-1][2]


def load(path, name, **parameters):
    """Instantiates the FMU at `path` and initialises it, with `parameters` (by variable
    name) set before initialisation."""
    md = read_model_description(path)
    d = tempfile.mkdtemp(prefix=f"{name}-")
    extract(path, unzipdir=d)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=d,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu._unzipdir = d
    fmu.vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.setupExperiment(startTime=0.0)
    if parameters:
        fmu.setReal([fmu.vr[n] for n in parameters], list(parameters.values()))
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu


def get(fmu, *names):
    values = fmu.getReal([fmu.vr[n] for n in names])
    return values[0] if len(names) == 1 else values


def put(fmu, **values):
    fmu.setReal([fmu.vr[n.replace("__", ".")] for n in values], list(values.values()))


def circuit(sph_path, sump_path, t_end=0.1, h=0.005):
    """Runs the coupled circuit; returns (rows, budget)."""
    sph, sump = load(sph_path, "sph"), load(sump_path, "sump")
    stored0, sump0 = get(sph, "stored_energy"), get(sump, "E")
    mass0 = get(sph, "oil.mass") + get(sump, "M")
    rows, t = [], 0.0
    heat = dict(copper=0.0, housing=0.0, rotor=0.0)
    for k in range(round(t_end / h)):
        rpm, q_in = cycle(t + h)
        drain_mdot, drain_t, fed_mdot = couple(sph, sump, t, h, rpm, q_in)
        t = (k + 1) * h
        heat["copper"] += q_in * h
        heat["housing"] += get(sph, "housing.Q") * h
        heat["rotor"] += get(sph, "rotor.Q") * h
        w_t, w_q, oil_t, oil_m = get(sph, "winding.T", "winding.Q", "oil.T_mean", "oil.mass")
        rows.append(dict(t=t, rpm=rpm, q_in=q_in, winding_T=w_t, winding_Q=w_q, oil_T=oil_t,
                         oil_mass=oil_m, sump_T=get(sump, "T"), drain_T=drain_t,
                         drain_mdot=drain_mdot, fed_mdot=fed_mdot))
    budget = close(sph, sump, heat, stored0, sump0, mass0)
    return rows, budget


def couple(sph, sump, t, h, rpm, q_in):
    """One communication step [t, t + h] of the circuit: the sump's temperature and the
    pump's flow to the jets, the rotor's speed and the copper losses to the SPH model, which
    steps; then what drained and what the jets delivered to the sump, which steps. Returns
    the drain's mass flow and temperature and the jets' delivered mass flow."""
    t_sump = get(sump, "T")
    for j in JETS:
        put(sph, **{f"{j}__T": t_sump, f"{j}__mdot": PUMP})
    put(sph, rotor__rpm=rpm, winding__Q_in=q_in, housing__T=HOUSING_T, rotor__T=HOUSING_T)
    sph.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    drain_mdot, drain_h, drain_t = get(sph, "drain.mdot", "drain.H", "drain.T")
    fed_mdot = sum(get(sph, f"{j}.mdot_delivered") for j in JETS)
    fed_h = sum(get(sph, f"{j}.H") for j in JETS)
    put(sump, mdot_in=drain_mdot, H_in=drain_h, mdot_out=fed_mdot, H_out=fed_h)
    sump.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    return drain_mdot, drain_t, fed_mdot


def close(sph, sump, heat, stored0, sump0, mass0):
    """The coupled energy budget (heat given = stored in the SPH model + in the sump + the
    cooler) and the circuit's oil mass since the start, then both FMUs freed."""
    stored = get(sph, "stored_energy") - stored0
    in_sump = get(sump, "E") - sump0
    cooler = get(sump, "E_cooler")
    given = heat["copper"] + heat["housing"] + heat["rotor"]
    scale = max(abs(given), abs(stored), abs(in_sump), abs(cooler))
    mass = get(sph, "oil.mass") + get(sump, "M")
    budget = dict(heat, stored_sph=stored, stored_sump=in_sump, cooler=cooler,
                  relative_error=abs(given - stored - in_sump - cooler) / scale,
                  mass_error=abs(mass - mass0) / mass0)
    for f in (sph, sump):
        f.terminate()
        f.freeInstance()
        shutil.rmtree(f._unzipdir, ignore_errors=True)
    return budget


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = [1e3 * r["t"] for r in rows]
    fig, ax = plt.subplots(4, 1, figsize=(7, 10), sharex=True)
    ax[0].plot(t, [r["rpm"] for r in rows], label="rotor speed [rpm]")
    ax[0].plot(t, [10 * r["q_in"] for r in rows], label="copper losses [W] x 10")
    ax[0].set_title("drive cycle")
    ax[1].plot(t, [r["winding_T"] for r in rows], color="C3", label="winding (mean) [K]")
    ax[1].set_ylabel("T [K]")
    heat = ax[1].twinx()
    heat.plot(t, [r["winding_Q"] for r in rows], color="C2", label="winding to oil [W]")
    heat.set_ylabel("Q [W]")
    ax[1].legend(loc="upper left", fontsize=8)
    heat.legend(loc="lower right", fontsize=8)
    ax[2].plot(t, [r["sump_T"] for r in rows], label="sump = jets")
    ax[2].plot(t, [r["drain_T"] for r in rows], label="drain (leaving the SPH model)")
    ax[2].plot(t, [r["oil_T"] for r in rows], label="oil in the housing (mean)")
    ax[2].set_ylabel("T [K]")
    ax[3].plot(t, [1e3 * r["fed_mdot"] for r in rows], label="jets (delivered, whole particles)")
    ax[3].plot(t, [1e3 * r["drain_mdot"] for r in rows], label="drain")
    ax[3].set_ylabel("mass flow [g/s]")
    ax[3].set_xlabel("t [ms]")
    for a in (ax[0], ax[2], ax[3]):
        a.legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sph_fmu")
    p.add_argument("sump_fmu")
    p.add_argument("--t-end", type=float, default=0.1)
    p.add_argument("--step", type=float, default=0.005)
    p.add_argument("--plot")
    a = p.parse_args()
    rows, budget = circuit(a.sph_fmu, a.sump_fmu, a.t_end, a.step)
    print(f"{'t [ms]':>7} {'rpm':>6} {'Q_in W':>7} {'winding K':>10} {'sump K':>8} {'drain K':>8} "
          f"{'jets g/s':>9} {'drain g/s':>9} {'oil g':>7}")
    for r in rows:
        print(f"{1e3 * r['t']:7.1f} {r['rpm']:6.0f} {r['q_in']:7.1f} {r['winding_T']:10.4f} "
              f"{r['sump_T']:8.4f} {r['drain_T']:8.4f} {1e3 * r['fed_mdot']:9.3f} "
              f"{1e3 * r['drain_mdot']:9.3f} {1e3 * r['oil_mass']:7.3f}")
    b = budget
    print(f"energy [J]: copper {b['copper']:+.6e} + housing {b['housing']:+.6e} + rotor "
          f"{b['rotor']:+.6e} = stored in the SPH model {b['stored_sph']:+.6e} + in the sump "
          f"{b['stored_sump']:+.6e} + cooler {b['cooler']:+.6e}; residual {b['relative_error']:.1e} "
          f"of the largest term; circuit oil mass kept to {b['mass_error']:.1e}")
    if a.plot:
        plot(rows, a.plot)
        print(f"wrote {a.plot}")
    assert math.isfinite(b["relative_error"])


if __name__ == "__main__":
    main()
