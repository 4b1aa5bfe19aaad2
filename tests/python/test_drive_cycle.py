"""The drive-cycle example's first seconds: the WLTC trace and the loss model are what the
example says, and the oil-jet FMU at a thermal acceleration of 1000 in its circuit closes the
energy budget and keeps the circuit's oil (the housing's fill counts once, not S times)."""
import pathlib
import subprocess
import sys

from conftest import OUT, ROOT, build_fmu

sys.path.insert(0, str(ROOT / "examples"))
import drive_cycle  # noqa: E402


def test_the_wltc_trace_is_the_regulation_s():
    trace = drive_cycle.cycle()
    assert len(trace) == 1801 and trace[0] == (0.0, 0.0) and trace[-1][0] == 1800.0
    # GTR 15's check: the speeds of class 3b sum to 83,758.6 km/h; its top speed 131.3 km/h.
    assert abs(sum(3.6 * v for _, v in trace) - 83758.6) < 1e-6
    assert abs(max(3.6 * v for _, v in trace) - 131.3) < 1e-9
    # At rest: no torque, no losses; the rotor's speed follows the wheels'.
    assert drive_cycle.operating_point(trace, 0.0, 1.0) == (0.0, 0.0)
    rpm, q = drive_cycle.operating_point(trace, 1566.0, 1.0)
    wheel_rpm = trace[1567][1] / drive_cycle.R_WHEEL * 60.0 / (2.0 * 3.141592653589793)
    assert abs(rpm - drive_cycle.ROTOR_SCALE * drive_cycle.GEAR * wheel_rpm) < 1e-9 * rpm
    assert q > 0.0


def test_an_accelerated_drive_cycle_closes_its_budgets():
    sph = build_fmu(ROOT / "examples" / "oil_jet_winding.toml", OUT / "oil_jet_winding.fmu")
    subprocess.run(
        [str(pathlib.Path(sys.executable).parent / "pythonfmu"), "build", "-f",
         str(ROOT / "examples" / "oil_sump.py"), "-d", str(OUT)],
        check=True, capture_output=True,
    )
    # 8 s of the cycle at S = 1000: 8 ms of the flow, the housing still filling.
    rows, budget = drive_cycle.run(str(sph), str(OUT / "OilSump.fmu"), 1000.0, 1.0, 8.0, 0)
    print(f"drive cycle, 8 s at S = 1000: budget residual {budget['relative_error']:.1e}, "
          f"circuit oil {budget['mass_error']:.1e}; oil in the housing "
          f"{1e3 * rows[-1]['oil_mass']:.3f} g, sump {rows[-1]['sump_M']:.6f} kg")
    assert budget["relative_error"] < 1e-9
    assert budget["mass_error"] < 1e-12
    # The fill is the flow's own: 8 ms of three 23 g/s jets is at most 0.55 g, and that is
    # what the sump gave (counted S times it would have given 0.55 kg of its 0.05 kg).
    given = 0.05 - rows[-1]["sump_M"]
    assert 0.0 < given <= 0.069 * 0.008 * 1.2, given
