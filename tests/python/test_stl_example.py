"""The CAD example (examples/gearbox_stl.toml: STL housing and gear) as an FMU from fmpy: it
validates, carries its STL files in its resources, declares the surface-map folder parameter,
steps, and writes its heat maps into the folder that parameter names."""
import zipfile

from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from conftest import OUT, ROOT, build_fmu

CASE = ROOT / "examples" / "gearbox_stl.toml"


def test_the_stl_example_packs_steps_and_leaves_its_maps(tmp_path):
    fmu = build_fmu(CASE, OUT / "gearbox_stl.fmu")
    assert validate_fmu(str(fmu)) == []
    names = zipfile.ZipFile(fmu).namelist()
    stls = [n for n in names if n.startswith("resources/") and n.endswith(".stl")]
    assert len(stls) == 2, names
    model = read_model_description(str(fmu))
    by_name = {v.name: v for v in model.modelVariables}
    p = by_name["surface_output_dir"]
    assert (p.type, p.causality, p.variability, p.start) == ("String", "parameter", "fixed", "")
    maps = tmp_path / "maps"
    # Two communication steps of 0.2 ms (a few fluid steps each).
    result = simulate_fmu(
        str(fmu),
        stop_time=0.0004,
        output_interval=0.0002,
        start_values={"surface_output_dir": str(maps)},
        output=["housing.Q", "gear.T"],
    )
    assert len(result) == 3
    assert result["gear.T"][-1] > 380.0
    for name in ("housing", "gear"):
        assert (maps / f"surface_{name}.pvd").is_file()
        assert (maps / f"surface_{name}_00000.vtp").is_file()
        rows = (maps / f"surface_{name}_00000.csv").read_text().splitlines()
        assert rows[1].startswith("x,y,z,area,nx,ny,nz,q,")
        assert len(rows) > 5000
    print(f"gearbox FMU: housing.Q = {result['housing.Q'][-1]:.4g} W after 0.4 ms; maps in {maps}")
