"""Builds the FMU of the bundled case once per test session; helpers to start instances."""
import ctypes
import pathlib
import subprocess
import sys

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy.logging import addLoggerProxy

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
def robin_fmu_path() -> pathlib.Path:
    return build_fmu(ROOT / "examples" / "emotor_robin.toml", OUT / "emotor_robin.fmu")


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
        # --handle-state: the implicit master rolls the jacket back with the SPH FMU.
        [str(pathlib.Path(sys.executable).parent / "pythonfmu"), "build", "-f", str(ROOT / "examples" / "thermal_mass.py"), "-d", str(OUT), "--handle-state"],
        check=True,
        capture_output=True,
    )
    return OUT / "ThermalMass.fmu"


def slave(model, unzipdir, name="sph", logger=None):
    fmu = FMU2Slave(
        guid=model.guid,
        unzipDirectory=str(unzipdir),
        modelIdentifier=model.coSimulation.modelIdentifier,
        instanceName=name,
    )
    if logger is None:
        fmu.instantiate()
    else:
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(ctypes.CDLL(None).calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(ctypes.CDLL(None).free)
        addLoggerProxy(ctypes.byref(callbacks))
        fmu._callbacks_keepalive = callbacks
        fmu.instantiate(callbacks=callbacks)
    return fmu


def started(model, unzipdir, name="sph", start=0.0, logger=None):
    fmu = slave(model, unzipdir, name, logger)
    fmu.setupExperiment(startTime=start)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu
