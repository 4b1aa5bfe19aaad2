"""The oil-jet example in its circuit: the 3D FMU with three jets and a drain validates, and a
short window of the coupled run (sump FMU from pythonfmu, drive-cycle speed and losses) closes
the circuit's energy and mass budgets to round-off."""
import pathlib
import subprocess
import sys

from fmpy.validation import validate_fmu

from conftest import OUT, ROOT, build_fmu

sys.path.insert(0, str(ROOT / "examples"))
from oil_jet_circuit import circuit  # noqa: E402


def test_the_oil_jet_circuit_closes_its_budgets():
    sph = build_fmu(ROOT / "examples" / "oil_jet_winding.toml", OUT / "oil_jet_winding.fmu")
    assert validate_fmu(str(sph)) == []
    subprocess.run(
        [str(pathlib.Path(sys.executable).parent / "pythonfmu"), "build", "-f",
         str(ROOT / "examples" / "oil_sump.py"), "-d", str(OUT)],
        check=True, capture_output=True,
    )
    rows, budget = circuit(str(sph), str(OUT / "OilSump.fmu"), t_end=0.01, h=0.0025)
    print(f"oil-jet circuit over 10 ms: budget residual {budget['relative_error']:.1e}, "
          f"mass {budget['mass_error']:.1e}; jets {1e3 * sum(r['fed_mdot'] for r in rows) / len(rows):.2f} g/s on average, winding "
          f"{rows[-1]['winding_T']:.4f} K")
    assert budget["relative_error"] < 1e-9
    assert budget["mass_error"] < 1e-12
    # Three jets at 23 g/s each, delivered in whole rows (13 particles of 2.87 mg, one row
    # every 1.6 ms): over the 10 ms the mean is within a row of each jet (16 %).
    fed = sum(r["fed_mdot"] for r in rows) / len(rows)
    assert abs(fed - 0.069) < 0.069 * 0.2, fed
    # The copper losses heat the winding faster than the first jets cool it.
    assert rows[-1]["winding_T"] > 370.0
