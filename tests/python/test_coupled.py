"""The SPH FMU coupled to a lumped thermal mass built by pythonfmu, under a fixed-step
master: temperature goes one way, heat flow the other, and the energy budget closes."""
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "examples"))
from cosimulate import cosimulate  # noqa: E402


def test_coupled_energy_budget_closes(fmu_path, mass_fmu_path):
    rows, budget = cosimulate(str(fmu_path), str(mass_fmu_path), t_end=300.0, h=1.0, q_in=6.0)
    print(budget)
    # The bar is 0.1 %; step-averaged heat flows make it close to round-off.
    assert budget["relative_error"] < 1e-3
    assert budget["relative_error"] < 1e-9
    # Something actually flowed: the winding heats, the jacket takes heat and loses some.
    assert rows[-1][1] > rows[0][1]
    assert all(r[4] > 0 for r in rows[10:])
    assert budget["lost_ambient"] > 0 and budget["stored_sph"] > 0
