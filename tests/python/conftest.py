"""Builds the FMU of the bundled case once per test session."""
import pathlib
import subprocess
import sys

import pytest
from fmpy import extract, read_model_description

ROOT = pathlib.Path(__file__).resolve().parents[2]
CASE = ROOT / "examples" / "emotor_cooling.toml"
OUT = ROOT / "target" / "fmu"


def build_fmu(case: pathlib.Path, out: pathlib.Path) -> pathlib.Path:
    # The dev profile (dependencies optimised, the crate at opt-level 1) shares its build
    # with the Rust tests, so CI does not compile everything a second time for release.
    subprocess.run(["cargo", "build", "--quiet"], cwd=ROOT, check=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        [str(ROOT / "target" / "debug" / "sph-thermal"), "fmu", str(case), "-o", str(out)],
        cwd=ROOT,
        check=True,
        capture_output=True,
    )
    return out


@pytest.fixture(scope="session")
def fmu_path() -> pathlib.Path:
    return build_fmu(CASE, OUT / "emotor_cooling.fmu")


@pytest.fixture(scope="session")
def model(fmu_path):
    return read_model_description(str(fmu_path))


@pytest.fixture(scope="session")
def unzipdir(fmu_path, tmp_path_factory):
    d = tmp_path_factory.mktemp("fmu")
    extract(str(fmu_path), unzipdir=str(d))
    return d


@pytest.fixture
def vrs(model):
    return {v.name: v.valueReference for v in model.modelVariables}


@pytest.fixture(scope="session")
def mass_fmu_path(fmu_path) -> pathlib.Path:
    OUT.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        [str(pathlib.Path(sys.executable).parent / "pythonfmu"), "build", "-f", str(ROOT / "examples" / "thermal_mass.py"), "-d", str(OUT)],
        check=True,
        capture_output=True,
    )
    return OUT / "ThermalMass.fmu"
