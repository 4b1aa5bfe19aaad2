"""A whole WLTC class 3b drive cycle (1800 s) through the oil-jet e-motor FMU in its circuit,
with thermal acceleration (physics.md 7): the SPH model of examples/oil_jet_winding.toml, the
sump and cooler of examples/oil_sump.py (pythonfmu), the master of examples/oil_jet_circuit.py.

    sph-thermal fmu examples/oil_jet_winding.toml -o output/oil_jet_winding.fmu
    sph-thermal check examples/oil_jet_winding.toml      (tau_f, tau_s and the largest S)
    pythonfmu build -f examples/oil_sump.py -d output
    python examples/drive_cycle.py output/oil_jet_winding.fmu output/OilSump.fmu \\
        --accel 1000 --plot docs/img/drive_cycle.png

The cycle: the vehicle speed of UN GTR 15's WLTC class 3b at 1 Hz
(examples/data/wltc_class3b.csv), linear in between.

The drivetrain: a vehicle of MASS kg with rolling resistance C_RR and drag CDA, on wheels of
radius R_WHEEL, needs the tractive force F = m dv/dt + m g c_rr + rho_air CdA v^2 / 2 (v > 0);
the motor gives the wheel torque F r over a reduction GEAR, so the motor's torque is
T = F r / GEAR (negative when it recuperates). Copper losses are K_CU T^2 (I^2 R with the
current proportional to the torque), of which the share in the modelled end-winding section
(a 19 mm torus section of copper, 2.4 cm^3) is SHARE; the rest of the motor is not modelled.
The model's rotor turns at the motor's speed scaled by ROTOR_SCALE: its rim (radius 8 mm) then
stays within the case's Mach limit (c0 = 15 m/s; 2 m/s at 2400 rpm).

The sizes: once the housing has filled (15 g of oil after about 350 s) the jets take about
G = 0.23 W/K from the winding at this resolution (dx = 1.5 mm), and the losses average 5.0 W
over the cycle, so the winding settles about 20 K above the oil (328 K with the jets at 307 K;
the whole cycle at S = 1000: 48 min on 2 cores, budget 7e-12): neither running away nor at
ambient.

Each communication step (STEP s of physical time, S times less of the flow's) the master sets
the jets to the sump's temperature and the pump's flow, the rotor's speed and the copper losses,
steps the SPH FMU, passes the drain's and jets' mass and enthalpy flows to the sump, and steps
it. The coupled energy budget (copper, housing and rotor in = stored in the SPH model + in the
sump + the cooler) and the circuit's oil mass close to round-off.
"""
import argparse
import csv
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from oil_jet_circuit import HOUSING_T, close, couple, get, load  # noqa: E402

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "wltc_class3b.csv")
MASS = 1600.0  # vehicle [kg]
C_RR = 0.010  # rolling resistance coefficient
CDA = 0.65  # drag coefficient x frontal area [m^2]
RHO_AIR = 1.2  # [kg/m^3]
R_WHEEL = 0.32  # [m]
GEAR = 9.0  # reduction, motor to wheel
K_CU = 0.05  # copper losses per torque squared [W/(N m)^2]: 2 kW at 200 N m
SHARE = 0.1  # of the losses, in the modelled end-winding section (sized to its jets)
ROTOR_SCALE = 0.25  # the model's rotor speed over the motor's
G = 9.81


def cycle():
    """(time [s], speed [m/s]) of the WLTC class 3b at 1 Hz."""
    with open(DATA) as f:
        rows = [r for r in csv.reader(line for line in f if not line.startswith("#"))]
    return [(float(t), float(v) / 3.6) for t, v in rows[1:]]


def drive(trace, t):
    """Speed [m/s] and acceleration [m/s^2] at time t (linear between the samples)."""
    k = min(int(t), len(trace) - 2)
    (t0, v0), (t1, v1) = trace[k], trace[k + 1]
    a = (v1 - v0) / (t1 - t0)
    return v0 + a * (t - t0), a


def motor(v, a):
    """Motor speed [rpm] and torque [N m] at vehicle speed v and acceleration a."""
    force = MASS * a + (MASS * G * C_RR + 0.5 * RHO_AIR * CDA * v * v if v > 0.0 else 0.0)
    rpm = v / R_WHEEL * GEAR * 60.0 / (2.0 * math.pi)
    return rpm, force * R_WHEEL / GEAR


def operating_point(trace, t0, h):
    """Over the step [t0, t0 + h]: the model's rotor speed at its end [rpm] and the copper
    losses in the modelled section averaged over it [W] (the mean of T^2 by Simpson's rule)."""
    points = []
    for f in (0.0, 0.5, 1.0):
        v, a = drive(trace, t0 + f * h)
        points.append(motor(v, a))
    rpm = ROTOR_SCALE * points[-1][0]
    t2 = (points[0][1] ** 2 + 4.0 * points[1][1] ** 2 + points[2][1] ** 2) / 6.0
    return rpm, SHARE * K_CU * t2


def run(sph_path, sump_path, accel, h, t_end, progress):
    trace = cycle()
    sph = load(sph_path, "sph", thermal_acceleration=accel)
    sump = load(sump_path, "sump")
    stored0, sump0 = get(sph, "stored_energy"), get(sump, "E")
    mass0 = get(sph, "oil.mass") + get(sump, "M")
    heat = dict(copper=0.0, housing=0.0, rotor=0.0)
    rows, t, start = [], 0.0, time.time()
    steps = round(t_end / h)
    for k in range(steps):
        rpm, q_in = operating_point(trace, t, h)
        drain_mdot, drain_t, fed_mdot = couple(sph, sump, t, h, rpm, q_in)
        t = (k + 1) * h
        q_housing, q_rotor = get(sph, "housing.Q", "rotor.Q")
        heat["copper"] += q_in * h
        heat["housing"] += q_housing * h
        heat["rotor"] += q_rotor * h
        w_t, w_q, oil_t, oil_m = get(sph, "winding.T", "winding.Q", "oil.T_mean", "oil.mass")
        v, _ = drive(trace, t)
        rows.append(dict(t=t, speed=3.6 * v, rpm=rpm, q_in=q_in, winding_T=w_t, winding_Q=w_q,
                         housing_Q=q_housing, rotor_Q=q_rotor, oil_T=oil_t, oil_mass=oil_m,
                         sump_T=get(sump, "T"), sump_M=get(sump, "M"), drain_T=drain_t,
                         drain_mdot=drain_mdot, fed_mdot=fed_mdot))
        if progress and (k + 1) % progress == 0:
            r = rows[-1]
            print(f"t {t:7.1f} s  {r['speed']:6.1f} km/h  {rpm:6.0f} rpm  losses {q_in:6.3f} W  "
                  f"winding {w_t:8.3f} K  to oil {w_q:7.3f} W  sump {r['sump_T']:8.3f} K  "
                  f"oil {1e3 * oil_m:6.2f} g  wall {time.time() - start:7.0f} s", flush=True)
    wall = time.time() - start
    budget = close(sph, sump, heat, stored0, sump0, mass0)
    budget["wall"] = wall
    return rows, budget


def summary(rows, budget, accel):
    """The figures the README quotes: budget, wall time, where the winding settles."""
    b = budget
    print(f"S = {accel}: {rows[-1]['t']:.0f} s of WLTC class 3b in {b['wall']:.0f} s of wall time "
          f"({b['wall'] / 60:.1f} min)")
    print(f"energy [J]: copper {b['copper']:+.6e} + housing {b['housing']:+.6e} + rotor "
          f"{b['rotor']:+.6e} = stored in the SPH model {b['stored_sph']:+.6e} + in the sump "
          f"{b['stored_sump']:+.6e} + cooler {b['cooler']:+.6e}; residual "
          f"{b['relative_error']:.1e} of the largest term; circuit oil mass kept to "
          f"{b['mass_error']:.1e}")
    # Where the cycle takes the winding: over the last third, its losses against what the
    # oil takes per kelvin above the jets (the sump's temperature).
    tail = rows[2 * len(rows) // 3:]
    q_in = sum(r["q_in"] for r in tail) / len(tail)
    q_out = sum(r["winding_Q"] for r in tail) / len(tail)
    dt = sum(r["winding_T"] - r["sump_T"] for r in tail) / len(tail)
    g = q_out / dt if dt != 0.0 else float("nan")
    t_sump = sum(r["sump_T"] for r in tail) / len(tail)
    mean_losses = sum(r["q_in"] for r in rows) / len(rows)
    print(f"losses {mean_losses:.3f} W on average over the cycle ({q_in:.3f} W over the last "
          f"third); the oil takes {q_out:.3f} W there at {dt:.2f} K above the jets: G = "
          f"{g:.4f} W/K; at the cycle's mean losses the winding settles at "
          f"{t_sump + mean_losses / g:.2f} K (jets at {t_sump:.2f} K); it ends at "
          f"{rows[-1]['winding_T']:.2f} K")


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = [r["t"] for r in rows]
    fig, ax = plt.subplots(4, 1, figsize=(8, 11), sharex=True)
    ax[0].plot(t, [r["speed"] for r in rows], color="k", lw=0.8, label="vehicle [km/h]")
    ax[0].set_ylabel("km/h")
    rpm = ax[0].twinx()
    rpm.plot(t, [r["rpm"] for r in rows], color="C0", lw=0.6, label="model rotor [rpm]")
    rpm.set_ylabel("rpm")
    ax[0].set_title("WLTC class 3b")
    ax[0].legend(loc="upper left", fontsize=8)
    rpm.legend(loc="upper right", fontsize=8)
    ax[1].plot(t, [r["q_in"] for r in rows], color="C3", lw=0.6, label="copper losses (section)")
    ax[1].plot(t, [r["winding_Q"] for r in rows], color="C2", lw=0.8, label="winding to oil")
    ax[1].plot(t, [r["housing_Q"] for r in rows], color="C1", lw=0.8, label="housing to oil")
    ax[1].set_ylabel("W")
    ax[2].plot(t, [r["winding_T"] for r in rows], color="C3", label="winding (mean)")
    ax[2].axhline(HOUSING_T, color="C1", ls="--", lw=0.8, label="housing (held)")
    ax[2].plot(t, [r["oil_T"] for r in rows], color="C0", label="oil in the housing (mean)")
    ax[2].plot(t, [r["drain_T"] for r in rows], color="C9", lw=0.6, label="drain")
    ax[2].plot(t, [r["sump_T"] for r in rows], color="C4", label="sump = jets")
    ax[2].set_ylabel("T [K]")
    ax[3].plot(t, [1e3 * r["fed_mdot"] for r in rows], lw=0.6, label="jets [g/s]")
    ax[3].plot(t, [1e3 * r["drain_mdot"] for r in rows], lw=0.6, label="drain [g/s]")
    ax[3].plot(t, [1e3 * r["oil_mass"] for r in rows], label="oil in the housing [g]")
    ax[3].set_xlabel("t [s]")
    for a in ax[1:]:
        a.legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sph_fmu")
    p.add_argument("sump_fmu")
    p.add_argument("--accel", type=float, default=1000.0, help="thermal acceleration S")
    p.add_argument("--step", type=float, default=1.0, help="communication step [s]")
    p.add_argument("--t-end", type=float, default=1800.0)
    p.add_argument("--plot")
    p.add_argument("--csv")
    p.add_argument("--progress", type=int, default=60, help="print every N steps (0: never)")
    a = p.parse_args()
    rows, budget = run(a.sph_fmu, a.sump_fmu, a.accel, a.step, a.t_end, a.progress)
    summary(rows, budget, a.accel)
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        print(f"wrote {a.csv}")
    if a.plot:
        plot(rows, a.plot)
        print(f"wrote {a.plot}")
    assert budget["relative_error"] < 1e-9 and budget["mass_error"] < 1e-9, budget


if __name__ == "__main__":
    main()
