"""Three fixed-step masters that couple the SPH FMU to a lumped thermal mass (the cooling
jacket, examples/thermal_mass.py), sharing one way to load, step and account for energy.

- ``explicit``: Dirichlet-Neumann, Gauss-Seidel (what examples/cosimulate.py does). The
  jacket's temperature goes to ``housing.T``, the step-averaged ``-housing.Q`` comes back.
  Unstable when the jacket is light and the step long (``h`` well above ``C`` over the
  housing's conductance).
- ``robin``: the housing evolves and exchanges ``G (T_jacket - T_surface)`` through its
  outer face (``housing.T_ext``, ``housing.G_ext``, case examples/emotor_robin.toml); the
  step-averaged ``housing.Q_ext`` goes back to the jacket. Stable while ``h G / C <= 1``.
- ``implicit``: Dirichlet-Neumann iterated to convergence within each step, with both FMUs
  rolled back between iterations (``fmi2GetFMUstate`` / ``fmi2SetFMUstate``) and Aitken
  relaxation of the interface temperature; stable at any step.

Each returns ``Run(rows, budget, iterations)``: rows ``(t, T_winding, T_oil, T_jacket,
Q_to_jacket, housing htc)``,
the coupled energy budget, and the coupling iterations of every step (1 for the explicit
masters). The budget closes to round-off for all three: the jacket receives, as ``Q h``,
exactly the energy the particles exchanged.
"""
import math
import shutil
import tempfile
from dataclasses import dataclass, field

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def load(path, name):
    md = read_model_description(path)
    d = tempfile.mkdtemp(prefix=f"{name}-")
    extract(path, unzipdir=d)
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=d,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    fmu.instantiate()
    fmu._unzipdir = d
    fmu.vr = {v.name: v.valueReference for v in md.modelVariables}
    return fmu


def get(fmu, name):
    return fmu.getReal([fmu.vr[name]])[0]


def put(fmu, name, value):
    fmu.setReal([fmu.vr[name]], [value])


@dataclass
class Run:
    rows: list = field(default_factory=list)
    budget: dict = field(default_factory=dict)
    iterations: list = field(default_factory=list)
    diverged: str = ""


class Pair:
    """The SPH FMU and the jacket, set up and torn down together, with the energy budget."""

    def __init__(self, sph_path, mass_path, C, q_in):
        self.sph = load(sph_path, "sph")
        self.mass = load(mass_path, "mass")
        put(self.mass, "C", C)
        for f in (self.sph, self.mass):
            f.setupExperiment(startTime=0.0)
            f.enterInitializationMode()
            f.exitInitializationMode()
        put(self.sph, "winding.Q_in", q_in)
        self.C, self.q_in = C, q_in
        self.t_mass0 = get(self.mass, "T")
        self.stored0 = get(self.sph, "stored_energy")

    def row(self, t, q_to_jacket):
        w, oil, htc = self.sph.getReal(
            [self.sph.vr[n] for n in ("winding.T", "oil.T_mean", "housing.htc")]
        )
        return (t, w, oil, get(self.mass, "T"), q_to_jacket, htc)

    def close(self, t):
        stored = get(self.sph, "stored_energy") - self.stored0
        in_mass = self.C * (get(self.mass, "T") - self.t_mass0)
        lost = get(self.mass, "E_loss")
        generated = self.q_in * t
        budget = dict(
            generated=generated,
            stored_sph=stored,
            stored_mass=in_mass,
            lost_ambient=lost,
            relative_error=abs(generated - stored - in_mass - lost) / generated,
        )
        for f in (self.sph, self.mass):
            f.terminate()
            f.freeInstance()
            shutil.rmtree(f._unzipdir, ignore_errors=True)
        return budget


def diverging(t_jacket):
    """A jacket temperature no cooling circuit reaches: the coupling has blown up."""
    return not math.isfinite(t_jacket) or not 200.0 < t_jacket < 600.0


def run(step, sph_path, mass_path, C, h, t_end, q_in):
    """Drives ``step(pair, t) -> (q_to_jacket, iterations)`` over ``t_end`` in steps ``h``."""
    p = Pair(sph_path, mass_path, C, q_in)
    out = Run()
    t = 0.0
    for k in range(round(t_end / h)):
        try:
            q, its = step(p, t, h)
        except Exception as e:  # an FMU refusing an absurd input (fmi2Error)
            out.diverged = f"t = {t:.0f} s: {e}"
            break
        t = (k + 1) * h
        out.rows.append(p.row(t, q))
        out.iterations.append(its)
        if diverging(out.rows[-1][3]):
            out.diverged = f"t = {t:.0f} s: jacket at {out.rows[-1][3]:.1f} K"
            break
    out.budget = p.close(t)
    return out


def exchange(p, t, h, heat):
    """Steps the SPH FMU, gives the jacket ``-heat`` (the step-averaged heat into the
    housing) and steps the jacket: Gauss-Seidel over one step. Returns the heat given."""
    p.sph.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    q = -get(p.sph, heat)
    put(p.mass, "Q", q)
    p.mass.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    return q


def explicit(sph_path, mass_path, C=400.0, h=2.0, t_end=1800.0, q_in=6.0):
    def step(p, t, h):
        put(p.sph, "housing.T", get(p.mass, "T"))
        return exchange(p, t, h, "housing.Q"), 1

    return run(step, sph_path, mass_path, C, h, t_end, q_in)


def robin(sph_robin_path, mass_path, C=400.0, h=2.0, t_end=1800.0, q_in=6.0, G=None):
    """Robin exchange with conductance ``G`` [W/K] (default ``C / h``: the jacket relaxes
    toward the housing within one step, the most a fixed-step explicit jacket takes)."""
    G = C / h if G is None else G

    def step(p, t, h):
        put(p.sph, "housing.T_ext", get(p.mass, "T"))
        put(p.sph, "housing.G_ext", G)
        return exchange(p, t, h, "housing.Q_ext"), 1

    return run(step, sph_robin_path, mass_path, C, h, t_end, q_in)


def implicit(sph_path, mass_path, C=400.0, h=2.0, t_end=1800.0, q_in=6.0, tol=1e-6, max_iter=50):
    """Per step: save both states, then iterate ``T -> SPH step -> Q -> jacket step -> T'``
    until the temperature held over the step equals the jacket's at its end, ``|T' - T| <
    tol`` [K] (an Aitken-relaxed fixed point), restoring both FMUs before each retry. Fails
    loudly past ``max_iter``."""

    def step(p, t, h):
        saved = (p.sph.getFMUstate(), p.mass.getFMUstate())
        x = get(p.mass, "T")
        r_prev, omega = None, 0.5
        try:
            for it in range(1, max_iter + 1):
                put(p.sph, "housing.T", x)
                q = exchange(p, t, h, "housing.Q")
                # The temperature held over the step is the jacket's at its end (backward
                # Euler: L-stable; the trapezoidal mean rings on a light jacket).
                r = get(p.mass, "T") - x
                if abs(r) < tol:
                    return q, it
                if r_prev is not None and r != r_prev:
                    omega = -omega * r_prev / (r - r_prev)
                r_prev = r
                x += omega * r
                p.sph.setFMUstate(saved[0])
                p.mass.setFMUstate(saved[1])
            raise RuntimeError(f"no convergence in {max_iter} iterations at t = {t} s")
        finally:
            p.sph.freeFMUstate(saved[0])
            p.mass.freeFMUstate(saved[1])

    return run(step, sph_path, mass_path, C, h, t_end, q_in)
