"""Inlets and outlets as fmpy sees them: the pipe FMU validates, its boundary variables have
their units and causalities, a run whose feed changes between steps closes its energy budget
from the outputs alone, and rollback and serialised states reproduce a run with inflow and
outflow bit for bit (including a state from before the inlet opened)."""
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
import numpy as np

from conftest import OUT, ROOT, build_fmu, started

CASE = ROOT / "tests" / "cases" / "pipe_2d.toml"


def test_the_pipe_fmu_validates_and_its_budget_closes_from_the_outputs():
    fmu = build_fmu(CASE, OUT / "pipe_2d.fmu")
    assert validate_fmu(str(fmu)) == []
    by_name = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    for name, causality, unit in [
        ("feed.mdot", "input", "kg/s"),
        ("feed.T", "input", "K"),
        ("feed.mdot_delivered", "output", "kg/s"),
        ("feed.H", "output", "W"),
        ("drain.mdot", "output", "kg/s"),
        ("drain.T", "output", "K"),
        ("drain.H", "output", "W"),
        ("oil.mass", "output", "kg"),
    ]:
        assert (by_name[name].causality, by_name[name].unit) == (causality, unit), name
    assert by_name["feed.mdot"].start == "1.7"
    # The circuit's feed changes between steps: warmer, then slower.
    inputs = np.array(
        [(0.0, 1.7, 320.0), (0.02, 1.7, 320.0), (0.02, 1.7, 340.0), (0.04, 1.7, 340.0),
         (0.04, 1.2, 340.0), (0.06, 1.2, 340.0)],
        dtype=[("time", float), ("feed.mdot", float), ("feed.T", float)],
    )
    h = 0.01
    r = simulate_fmu(
        str(fmu), stop_time=0.06, output_interval=h, input=inputs,
        output=["plates.Q", "feed.H", "drain.H", "drain.mdot", "drain.T", "stored_energy", "oil.mass"],
    )
    # Every step's stored-energy change (counted from 273.15 K) is what the plates gave plus
    # the enthalpy that came in minus what drained.
    gained = np.diff(r["stored_energy"])
    given = (r["plates.Q"][1:] + r["feed.H"][1:] - r["drain.H"][1:]) * h
    scale = np.abs(r["feed.H"]).max() * h
    err = np.abs(gained - given).max() / scale
    print(f"pipe FMU: largest step budget error {err:.1e} of {scale:.4g} J; drain.T {r['drain.T'][-1]:.3f} K")
    assert err <= 1e-9
    assert r["drain.mdot"][-1] > 1.0 and r["drain.T"][-1] > 320.0


def test_rollback_and_serialised_states_reproduce_inflow_and_outflow(tmp_path):
    fmu_path = build_fmu(CASE, OUT / "pipe_2d.fmu")
    model = read_model_description(str(fmu_path))
    unzipdir = tmp_path / "pipe"
    extract(str(fmu_path), unzipdir=str(unzipdir))
    vr = {v.name: v.valueReference for v in model.modelVariables}
    outputs = [vr[n] for n in ["drain.mdot", "drain.T", "drain.H", "feed.H", "oil.mass", "plates.Q", "stored_energy"]]

    def run_on(fmu, t0):
        out = []
        for k in range(3):
            fmu.setReal([vr["feed.T"]], [320.0 + 5.0 * k])
            fmu.doStep(currentCommunicationPoint=t0 + 0.01 * k, communicationStepSize=0.01)
            out.append(fmu.getReal(outputs))
        return out

    fmu = started(model, unzipdir, "pipe")
    # Closed at first: the state before the inlet opens has fewer particles than later ones.
    fmu.setReal([vr["feed.mdot"]], [0.0])
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
    closed = fmu.getFMUstate()
    fmu.setReal([vr["feed.mdot"]], [1.7])
    fmu.doStep(currentCommunicationPoint=0.01, communicationStepSize=0.03)
    state = fmu.getFMUstate()
    blob = fmu.serializeFMUstate(state)
    straight = run_on(fmu, 0.04)
    fmu.setFMUstate(state)
    assert run_on(fmu, 0.04) == straight
    # From the closed state, opened again: the same run.
    fmu.setFMUstate(closed)
    fmu.setReal([vr["feed.mdot"]], [1.7])
    fmu.doStep(currentCommunicationPoint=0.01, communicationStepSize=0.03)
    assert run_on(fmu, 0.04) == straight
    # A fresh instance restored from the bytes carries on the same way.
    other = started(model, unzipdir, "other")
    restored = other.deSerializeFMUstate(blob)
    other.setFMUstate(restored)
    assert run_on(other, 0.04) == straight
    print(f"pipe rollback: drain.mdot {straight[-1][0]:.4f} kg/s/m, oil.mass {straight[-1][4]:.6f} kg/m, bit for bit")
    assert straight[-1][0] > 1.0
    other.freeFMUstate(restored)
    other.freeInstance()
    fmu.freeFMUstate(closed)
    fmu.freeFMUstate(state)
    fmu.freeInstance()
