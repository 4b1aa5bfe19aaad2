"""Coupling that stays stable: the explicit master diverges on a light jacket with a long step
(asserted, so the demonstration stays honest); the Robin and implicit masters stay bounded,
within 0.5 K of the same model coupled at a 1 s step once past the start-up transient (five
steps) and within 1.5 K during it, and every coupled budget closes to 1e-9.

The start-up bar is looser than the issue's 0.5 K because the first step holds a transient
far shorter than itself: the 330 K oil meets the 320 K housing, and the 4 J/K jacket rises
5 K within 4 s and relaxes over the rest of the 20 s (the 1 s reference shows it; the test
asserts it). A master that represents the jacket over a step by one temperature (backward
Euler, the L-stable choice) lags it; one that ramps it linearly (second order, tried with
20 sub-steps per step) overshoots by 2.6 K in that step and is within 0.04 K after it."""
import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "examples"))
from coupling import explicit, implicit, robin  # noqa: E402

T_END = 600.0


def jacket_gap(run, reference, after=0.0):
    """Largest |T_jacket - T_jacket reference| at the run's times after ``after`` [K]."""
    ref = {round(r[0], 6): r[3] for r in reference.rows}
    return max(abs(r[3] - ref[round(r[0], 6)]) for r in run.rows if r[0] > after)


def gaps(run, reference, h):
    return jacket_gap(run, reference), jacket_gap(run, reference, after=5 * h)


# (40 J/K, 300 s) diverged under the explicit master while the jacket's own loss to ambient
# was explicit too (h G / C = 1.5); with that loss implicit it no longer does, so only the
# light jacket is the demonstration here.
@pytest.mark.parametrize("C,h", [(4.0, 20.0)])
def test_explicit_diverges_where_robin_and_implicit_hold(fmu_path, robin_fmu_path, mass_fmu_path, C, h):
    t_end = T_END
    sph, mass = str(fmu_path), str(mass_fmu_path)
    ex = explicit(sph, mass, C=C, h=h, t_end=t_end)
    print(f"C = {C} J/K, h = {h} s: explicit {ex.diverged or 'did not diverge'}")
    assert ex.diverged, "the explicit master was expected to blow up here"

    fine = explicit(sph, mass, C=C, h=1.0, t_end=t_end)
    assert not fine.diverged
    # Why start-up has its own bar: within the first step the reference jacket swings by
    # more than 0.5 K away from where it ends the step.
    first = [r[3] for r in fine.rows if r[0] <= h + 1e-9]
    swing = max(abs(x - first[-1]) for x in first)
    print(f"  reference jacket within the first step: {min(first):.2f} .. {max(first):.2f} K, "
          f"{swing:.2f} K from its value at {h:.0f} s")
    assert swing > 1.0
    imp = implicit(sph, mass, C=C, h=h, t_end=t_end)
    (gap, settled) = gaps(imp, fine, h)
    its = imp.iterations
    print(
        f"  implicit: within {gap:.3f} K of explicit at 1 s ({settled:.3f} K after five steps); "
        f"iterations per step mean {sum(its) / len(its):.1f}, max {max(its)}; "
        f"budget error {imp.budget['relative_error']:.1e}"
    )
    assert not imp.diverged and gap < 1.5 and settled < 0.5
    assert imp.budget["relative_error"] < 1e-9

    G = C / h
    rb = robin(str(robin_fmu_path), mass, C=C, h=h, t_end=t_end, G=G)
    rb_fine = robin(str(robin_fmu_path), mass, C=C, h=1.0, t_end=t_end, G=G)
    (gap, settled) = gaps(rb, rb_fine, h)
    print(
        f"  Robin (G = {G:.3g} W/K): within {gap:.3f} K of itself at 1 s ({settled:.3f} K "
        f"after five steps); budget error {rb.budget['relative_error']:.1e}"
    )
    assert not rb.diverged and gap < 1.5 and settled < 0.5
    assert rb.budget["relative_error"] < 1e-9


def test_the_robin_fmu_validates_and_declares_its_interface(robin_fmu_path):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(robin_fmu_path)) == []
    md = read_model_description(str(robin_fmu_path))
    v = {x.name: x for x in md.modelVariables}
    assert v["housing.T_ext"].causality == "input" and v["housing.T_ext"].unit == "K"
    assert v["housing.G_ext"].causality == "input" and v["housing.G_ext"].unit == "W/K"
    assert float(v["housing.G_ext"].min) == 0.0 and float(v["housing.G_ext"].max) == 1e9
    assert v["housing.Q_ext"].causality == "output"
    # The housing evolves, so its temperature is an output, not an input.
    assert v["housing.T"].causality == "output"
