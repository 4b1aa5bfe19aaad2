"""Cost of one fmi2DoStep on the bundled (tiny) case, from fmpy: microseconds per call.

    python scripts/bench_fmu.py output/emotor_cooling.fmu
"""
import shutil
import sys
import tempfile
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def main(path):
    md = read_model_description(path)
    d = tempfile.mkdtemp()
    extract(path, unzipdir=d)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="sph_thermal", instanceName="b")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    t = 0.0
    print(f"{'step [s]':>10} {'calls':>7} {'us per doStep':>14} {'us per call incl. get/set':>26}")
    for h, n in [(1e-3, 20000), (1e-2, 5000), (1.0, 200)]:
        t0 = time.perf_counter()
        for _ in range(n):
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            t += h
        step = (time.perf_counter() - t0) / n
        t0 = time.perf_counter()
        for _ in range(n):
            fmu.setReal([vr["housing.T"]], [320.0])
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            fmu.getReal([vr["housing.Q"], vr["winding.T"]])
            t += h
        full = (time.perf_counter() - t0) / n
        print(f"{h:10.3g} {n:7d} {step * 1e6:14.1f} {full * 1e6:26.1f}")
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(d, ignore_errors=True)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "output/emotor_cooling.fmu")
