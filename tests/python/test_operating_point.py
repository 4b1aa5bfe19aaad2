"""Operating-point inputs and temperature regions as fmpy sees them: the FMUs validate, the new
variables have their units and causalities, and a run with a drive-cycle-like input closes
its energy budget from the outputs alone."""
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
import numpy as np

from conftest import OUT, ROOT, build_fmu


def test_the_heater_fmu_validates_and_its_budget_closes_from_the_outputs():
    fmu = build_fmu(ROOT / "tests" / "cases" / "heater_channel.toml", OUT / "heater_channel.fmu")
    assert validate_fmu(str(fmu)) == []
    by_name = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    assert (by_name["heater.T"].causality, by_name["heater.T"].unit) == ("input", "K")
    assert (by_name["heater.Q"].causality, by_name["heater.Q"].unit) == ("output", "W")
    assert (by_name["gravity_x"].causality, by_name["gravity_x"].start) == ("input", "0.2")
    # The heater's temperature and the driving force change between steps.
    inputs = np.array(
        [(0.0, 360.0, 0.2), (0.005, 360.0, 0.2), (0.005, 340.0, 0.4), (0.01, 340.0, 0.4)],
        dtype=[("time", float), ("heater.T", float), ("gravity_x", float)],
    )
    h = 0.0025
    r = simulate_fmu(
        str(fmu),
        stop_time=0.01,
        output_interval=h,
        input=inputs,
        output=["heater.Q", "plates.Q", "stored_energy"],
    )
    # Every step's stored-energy change is the heat the heater and the plates gave in it.
    gained = np.diff(r["stored_energy"])
    given = (r["heater.Q"][1:] + r["plates.Q"][1:]) * h
    scale = np.abs(given).max()
    print(f"heater FMU: largest step budget error {np.abs(gained - given).max() / scale:.1e} of {scale:.4g} J")
    assert np.abs(gained - given).max() <= 1e-9 * scale
