"""Moving cases (fluid dynamics on) as FMUs from fmpy: a turning rotor with the same variables
as a static case, inputs that act, energy bookkeeping and rollback bit for bit; a case that goes
unstable fails its step with a message that says where, and rolls back."""
import math
import pathlib

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from conftest import OUT, ROOT, build_fmu, started

CASE = ROOT / "tests" / "cases" / "rotor_2d.toml"
OUTPUTS = ["stator.Q", "stator.E", "rotor.T", "rotor.Q", "oil.T_mean", "stored_energy"]


@pytest.fixture(scope="module")
def rotor_fmu() -> pathlib.Path:
    return build_fmu(CASE, OUT / "rotor_2d.fmu")


@pytest.fixture(scope="module")
def rotor_model(rotor_fmu):
    return read_model_description(str(rotor_fmu))


def test_moving_fmu_validates_with_its_operating_point_inputs(rotor_fmu, rotor_model):
    assert validate_fmu(str(rotor_fmu)) == []
    by_name = {v.name: v for v in rotor_model.modelVariables}
    # The fixed stator's temperature is an input, the evolving rotor's an output.
    assert by_name["stator.T"].causality == "input"
    assert by_name["rotor.T"].causality == "output"
    for name in OUTPUTS:
        assert by_name[name].causality == "output", name
    # Motion adds the operating point, as inputs after every other variable: the rotor's
    # speed and the body force (2D: x and y), starting from the case's values.
    rpm, gx, gy = by_name["rotor.rpm"], by_name["gravity_x"], by_name["gravity_y"]
    assert (rpm.causality, rpm.variability, rpm.unit) == ("input", "continuous", "rpm")
    assert (gx.causality, gy.unit) == ("input", "m/s2")
    assert "gravity_z" not in by_name
    # After them, last of all, the thermal acceleration: a fixed parameter, 1 by default.
    last = max(v.valueReference for v in rotor_model.modelVariables)
    s = by_name["thermal_acceleration"]
    assert (s.valueReference, s.causality, s.variability) == (last, "parameter", "fixed")
    assert float(s.start) == 1.0
    assert {rpm.valueReference, gx.valueReference, gy.valueReference} == {
        last - 3,
        last - 2,
        last - 1,
    }
    assert not [n for n in by_name if "velocity" in n]


def test_stator_temperature_input_drives_the_heat_flow(rotor_fmu):
    inputs = np.array(
        [(0.0, 350.0), (0.1, 350.0), (0.1, 380.0), (0.2, 380.0)],
        dtype=[("time", float), ("stator.T", float)],
    )
    res = simulate_fmu(
        str(rotor_fmu), stop_time=0.2, output_interval=0.01, input=inputs, output=OUTPUTS
    )
    t, q = res["time"], res["stator.Q"]
    assert t[-1] == pytest.approx(0.2)
    # The stator (350 K) heats the oil (320 K); lifting it to 380 K doubles the driving
    # difference while the oil by the wall has warmed by well under a kelvin, so the flow
    # doubles (measured: 449 W before, 897 W after).
    before = q[(t > 0.05) & (t <= 0.1)]
    after = q[t > 0.15]
    assert (q[1:] > 0).all()
    assert after.mean() / before.mean() == pytest.approx(2.0, rel=0.05)
    # The energy the stator put in is what the oil and the evolving rotor now hold.
    stored = res["stored_energy"][-1] - res["stored_energy"][0]
    assert stored == pytest.approx(res["stator.E"][-1], rel=1e-9)
    assert res["oil.T_mean"][-1] > res["oil.T_mean"][0]


def test_moving_case_rolls_back_bit_for_bit(rotor_fmu, rotor_model, tmp_path):
    unzipdir = tmp_path / "rotor"
    extract(str(rotor_fmu), unzipdir=str(unzipdir))
    vr = {v.name: v.valueReference for v in rotor_model.modelVariables}

    def run_on(fmu, t0):
        out = []
        for k in range(3):
            fmu.setReal([vr["stator.T"]], [350.0 + 10.0 * k])
            fmu.doStep(currentCommunicationPoint=t0 + 0.02 * k, communicationStepSize=0.02)
            out.append(fmu.getReal([vr[n] for n in OUTPUTS]))
        return out

    fmu = started(rotor_model, unzipdir, "rotor")
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.05)
    state = fmu.getFMUstate()
    blob = fmu.serializeFMUstate(state)
    straight = run_on(fmu, 0.05)
    fmu.setFMUstate(state)
    assert run_on(fmu, 0.05) == straight
    # The particles moved, and a fresh instance restored from the bytes carries on the same way.
    other = started(rotor_model, unzipdir, "other")
    restored = other.deSerializeFMUstate(blob)
    other.setFMUstate(restored)
    assert run_on(other, 0.05) == straight
    other.freeFMUstate(restored)
    other.freeInstance()
    fmu.freeFMUstate(state)
    fmu.freeInstance()


def test_an_unstable_step_fails_with_where_and_the_instance_rolls_back(tmp_path):
    fmu_path = build_fmu(ROOT / "tests" / "cases" / "collapse_2d.toml", OUT / "collapse_2d.fmu")
    model = read_model_description(str(fmu_path))
    unzipdir = tmp_path / "collapse"
    extract(str(fmu_path), unzipdir=str(unzipdir))
    vr = {v.name: v.valueReference for v in model.modelVariables}
    messages = []
    fmu = started(model, unzipdir, "collapse",
                  logger=lambda env, name, status, category, message: messages.append(message.decode()))
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.001)
    state = fmu.getFMUstate()
    with pytest.raises(FMICallException):
        fmu.doStep(currentCommunicationPoint=0.001, communicationStepSize=0.4)
    # The log names the time, the particle, its phase and where it is.
    failure = [m for m in messages if "unstable at t =" in m]
    assert failure and "particle" in failure[0] and '"water"' in failure[0] and "at (" in failure[0], messages
    assert failure[0].startswith("fmi2DoStep: unstable at t = 0.2"), failure[0]
    # The instance is in its error state: outputs can be read, no further step is taken.
    fmu.getReal([vr["tank.Q"]])
    with pytest.raises(FMICallException):
        fmu.doStep(currentCommunicationPoint=0.001, communicationStepSize=0.001)
    # Rolling back to the last good state makes it usable again, at that state's time.
    fmu.setFMUstate(state)
    fmu.doStep(currentCommunicationPoint=0.001, communicationStepSize=0.001)
    assert math.isfinite(fmu.getReal([vr["tank.Q"]])[0])
    fmu.freeFMUstate(state)
    fmu.freeInstance()
