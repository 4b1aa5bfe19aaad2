//! Surface heat maps: the map carries exactly the wall's heat (instantaneous and averaged, for
//! a fixed and a turning wall), is uniform where the flux is, and is written as VTK PolyData
//! and CSV by a run.

mod common;

use std::path::Path;

use common::meshes::{cuboid, write_binary};
use sph_thermal::{Case, Solver};

fn solver_in(dir: &Path, src: &str) -> Solver {
    let case = Case::from_toml(src, "case.toml", dir).unwrap_or_else(|e| panic!("{e}"));
    Solver::new(case).unwrap_or_else(|e| panic!("{e}"))
}

/// Sum of q A over the triangles of map `k`, instantaneous and averaged, and the window time.
fn totals(s: &Solver, k: usize) -> (f64, f64, f64) {
    let frames = s.surface_maps();
    let f = &frames[k];
    let area = &f.map.area;
    let now: f64 = f.now.q.iter().zip(area).map(|(q, a)| q * a).sum();
    let avg = f.averaged.as_ref().expect("the window is open");
    let avg: f64 = avg.q.iter().zip(area).map(|(q, a)| q * a).sum();
    (now, avg, f.map.integrals.time)
}

fn wall(s: &Solver, name: &str) -> sph_thermal::monitors::WallMonitor {
    s.monitors()
        .walls
        .into_iter()
        .find(|w| w.name == name)
        .expect("the wall")
}

/// A fixed hot block (an STL of 108 triangles) in oil at rest, mapped every second and
/// averaged over [2, 8] s.
const BLOCK: &str = "[simulation]\ndimension = 3\ndx = 0.01\nend_time = 10.0\nenergy_transport = true\n\
        [domain]\nlo = [0.0, 0.0, 0.0]\nhi = [0.2, 0.2, 0.2]\n\
        [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 300.0\nheat_cap = 2000.0\nheat_cond = 0.15\n\
        [[phase]]\nname = \"block\"\ntype = \"WALL\"\nrho_0 = 7800.0\ntemp_0 = 400.0\nheat_cap = 500.0\nheat_cond = 40.0\n\
        [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0, 0.0]\nhi = [0.2, 0.2, 0.2]\n\
        [[region]]\nphase = \"block\"\nshape = \"stl\"\nfile = \"block.stl\"\n\
        [[surface_output]]\nphase = \"block\"\ninterval = 1.0\naverage = [2.0, 8.0]\n";

#[test]
fn the_map_of_a_fixed_wall_carries_its_heat_flow_to_round_off() {
    let dir = tempfile::tempdir().unwrap();
    write_binary(
        &dir.path().join("block.stl"),
        &cuboid([0.05; 3], [0.13, 0.15, 0.11], 3),
    );
    let mut s = solver_in(dir.path(), BLOCK);
    s.advance_to(2.0).unwrap();
    let e0 = wall(&s, "block").energy;
    s.advance_to(6.0).unwrap();
    let (now, avg, window) = totals(&s, 0);
    let w = wall(&s, "block");
    let e_now = (now - w.heat_flow).abs() / w.heat_flow.abs();
    let e_avg = (avg * window - (w.energy - e0)).abs() / (w.energy - e0).abs();
    println!(
        "fixed wall: Q = {:.6e} W, map {now:.6e} W (rel. error {e_now:.1e}); energy over {window} s \
         {:.6e} J, averaged map {:.6e} J (rel. error {e_avg:.1e})",
        w.heat_flow,
        w.energy - e0,
        avg * window
    );
    assert!(w.heat_flow > 0.0 && (window - 4.0).abs() < 1e-9);
    assert!(e_now < 1e-9 && e_avg < 1e-9, "{e_now} {e_avg}");
}

#[test]
fn the_map_of_a_turning_wall_carries_its_heat_flow_to_round_off() {
    let dir = tempfile::tempdir().unwrap();
    // A hot square rotor turning in oil inside a stator, the axis periodic.
    write_binary(
        &dir.path().join("rotor.stl"),
        &cuboid([-0.008, -0.008, 0.006], [0.008, 0.008, 0.018], 4),
    );
    let src = "[simulation]\ndimension = 3\ndx = 0.003\nend_time = 1.0\nenergy_transport = true\n\
        fluid_dynamics = true\nref_velocity = 0.1\n\
        [domain]\nlo = [-0.03, -0.03, 0.0]\nhi = [0.03, 0.03, 0.024]\nperiodic = [false, false, true]\n\
        [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 1000.0\ntemp_0 = 300.0\nheat_cap = 2000.0\nheat_cond = 0.13\ndyn_visc = 0.5\n\
        [[phase]]\nname = \"rotor\"\ntype = \"MOVINGWALL\"\nrho_0 = 7850.0\ntemp_0 = 350.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
        motion = { rotation = { center = [0.0, 0.0, 0.0], rpm = 60.0 } }\n\
        [[phase]]\nname = \"stator\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 300.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
        [[region]]\nphase = \"oil\"\nshape = \"cylinder\"\ncenter = [0.0, 0.0, 0.012]\nradius = 0.021\naxis = \"z\"\nlength = 0.024\n\
        [[region]]\nphase = \"stator\"\nshape = \"cylinder\"\ncenter = [0.0, 0.0, 0.012]\nradius = 0.03\naxis = \"z\"\nlength = 0.024\nshell = 3\n\
        [[region]]\nphase = \"rotor\"\nshape = \"stl\"\nfile = \"rotor.stl\"\n\
        [[surface_output]]\nphase = \"rotor\"\ninterval = 0.01\n";
    let mut s = solver_in(dir.path(), src);
    let e0 = wall(&s, "rotor").energy;
    for _ in 0..60 {
        let dt = s.stable_step();
        s.step(dt);
    }
    let (now, avg, window) = totals(&s, 0);
    let w = wall(&s, "rotor");
    let e_now = (now - w.heat_flow).abs() / w.heat_flow.abs();
    let e_avg = (avg * window - (w.energy - e0)).abs() / (w.energy - e0).abs();
    println!(
        "turning wall after {window:.4e} s: Q = {:.6e} W, map {now:.6e} W (rel. error {e_now:.1e}); \
         energy {:.6e} J, averaged map {:.6e} J (rel. error {e_avg:.1e})",
        w.heat_flow,
        w.energy - e0,
        avg * window
    );
    // The rotor has turned (its map is posed where it is).
    let frames = s.surface_maps();
    let (v0, v1) = (frames[0].map.output.mesh.vertices[0], frames[0].vertices[0]);
    assert!(
        (v0[0] - v1[0]).abs() + (v0[1] - v1[1]).abs() > 1e-6,
        "{v0:?} {v1:?}"
    );
    assert!(w.heat_flow > 0.0);
    assert!(e_now < 1e-9 && e_avg < 1e-9, "{e_now} {e_avg}");
}

/// A plate `thickness` thick under oil (nothing below it), both periodic across: the flux
/// is uniform, so any spread in the map is the map's own. Returns the top triangles' largest
/// deviations from the mean of those away from the edges (two spreading radii), away from
/// and near the edges, and the share of the heat mapped to the other faces.
fn plate_map(thickness: f64) -> (f64, f64, f64) {
    let dir = tempfile::tempdir().unwrap();
    write_binary(
        &dir.path().join("plate.stl"),
        &cuboid([0.0; 3], [0.2, 0.2, thickness], 8),
    );
    let src = format!(
        "[simulation]\ndimension = 3\ndx = 0.01\nend_time = 100.0\nenergy_transport = true\n\
        [domain]\nlo = [0.0, 0.0, 0.0]\nhi = [0.2, 0.2, {top}]\nperiodic = [true, true, false]\n\
        [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 300.0\nheat_cap = 2000.0\nheat_cond = 0.15\n\
        [[phase]]\nname = \"plate\"\ntype = \"WALL\"\nrho_0 = 7800.0\ntemp_0 = 400.0\nheat_cap = 500.0\nheat_cond = 40.0\n\
        [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0, {thickness}]\nhi = [0.2, 0.2, {top}]\n\
        [[region]]\nphase = \"plate\"\nshape = \"stl\"\nfile = \"plate.stl\"\n\
        [[surface_output]]\nphase = \"plate\"\ninterval = 10.0\n",
        top = thickness + 0.08
    );
    let mut s = solver_in(dir.path(), &src);
    s.advance_to(20.0).unwrap();
    let frames = s.surface_maps();
    let f = &frames[0];
    let mesh = &f.map.output.mesh;
    let r = 2.0 * s.case().simulation.h() * 2.0;
    let (mut inner, mut edge, mut other, mut total) = (Vec::new(), Vec::new(), 0.0, 0.0);
    for t in 0..mesh.triangles.len() {
        let (a, c, n) = mesh.triangle(t);
        total += f.now.q[t] * a;
        if n[2] > 0.99 {
            if (0..2).all(|k| c[k] > r && c[k] < 0.2 - r) {
                inner.push(f.now.q[t]);
            } else {
                edge.push(f.now.q[t]);
            }
        } else {
            other += f.now.q[t] * a;
        }
    }
    assert!(inner.len() >= 16);
    let mean = inner.iter().sum::<f64>() / inner.len() as f64;
    assert!(mean > 0.0);
    let spread = |v: &[f64]| v.iter().fold(0.0f64, |m, q| m.max((q / mean - 1.0).abs()));
    let (si, se, so) = (spread(&inner), spread(&edge), other / total);
    println!(
        "plate {thickness} m thick: {} top triangles away from the edges, mean q = {mean:.5e} \
         W/m^2, largest deviation {:.3} %; {} near the edges: {:.3} %; other faces {so:.2e} of \
         the heat",
        inner.len(),
        100.0 * si,
        edge.len(),
        100.0 * se
    );
    (si, se, so)
}

#[test]
fn a_flat_heated_plate_maps_a_uniform_flux_up_to_its_edges() {
    // Each particle's heat goes to the face its partners lie beyond (the oil is above), and a
    // face's spread folds back at its edges and corners (mirror images). Before (session 13):
    // 11.8 % of the heat went to the side faces and the top triangles within two radii of the
    // edges read up to 53.7 % off.
    let (inner, edge, other) = plate_map(0.04);
    assert!(inner < 0.02, "{inner}");
    assert!(edge < 0.01, "{edge}");
    assert!(other.abs() < 1e-12, "{other}");
}

#[test]
fn a_thin_plate_wetted_on_one_side_maps_its_heat_to_that_side() {
    // Two spacings thick, less than the spreading radius: every particle is near both faces,
    // and all its heat goes to the wetted top (before: 29.2 % went to the dry bottom and sides,
    // and the top read 22 % low away from the edges).
    let (inner, edge, other) = plate_map(0.02);
    assert!(inner < 0.02 && edge < 0.01, "{inner} {edge}");
    assert!(other.abs() < 1e-12, "{other}");
}

#[test]
fn a_run_writes_the_maps_as_polydata_and_csv() {
    let dir = tempfile::tempdir().unwrap();
    write_binary(
        &dir.path().join("block.stl"),
        &cuboid([0.05; 3], [0.13, 0.15, 0.11], 3),
    );
    let src = BLOCK.replace("end_time = 10.0", "end_time = 3.0");
    let mut s = solver_in(dir.path(), &src);
    let out = dir.path().join("out");
    let summary = sph_thermal::run::run(&mut s, &out, |_| {}).unwrap();
    // t = 0, 1, 2, 3: four maps, each a .vtp and a .csv.
    assert_eq!(summary.surface_files, 8);
    let pvd = std::fs::read_to_string(out.join("surface_block.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), 4, "{pvd}");
    let vtp = std::fs::read_to_string(out.join("surface_block_00003.vtp")).unwrap();
    assert!(vtp.contains("type=\"PolyData\"") && vtp.contains("NumberOfPolys=\"108\""));
    for name in [
        "q",
        "T_surface",
        "T_ref",
        "htc",
        "q_avg",
        "T_surface_avg",
        "T_ref_avg",
        "htc_avg",
        "area",
    ] {
        assert!(vtp.contains(&format!("Name=\"{name}\"")), "{name}");
    }
    let csv = std::fs::read_to_string(out.join("surface_block_00003.csv")).unwrap();
    let mut lines = csv.lines().filter(|l| !l.starts_with('#'));
    let header = lines.next().unwrap();
    assert_eq!(
        header,
        "x,y,z,area,nx,ny,nz,q,T_surface,T_ref,htc,q_avg,T_surface_avg,T_ref_avg,htc_avg"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 108);
    // The CSV's q times area is the wall's heat flow at t = 3 s; the surface is hotter than
    // the oil next to it, and htc = q / (T_surface - T_ref).
    let total: f64 = rows.iter().map(|r| r[3] * r[7]).sum();
    let q = summary.final_monitors.walls[0].heat_flow;
    println!("run: CSV sum q A = {total:.6e} W, wall Q = {q:.6e} W");
    assert!((total - q).abs() < 1e-6 * q, "{total} {q}");
    for r in &rows {
        assert!(
            r[8] > r[9] && (r[10] - r[7] / (r[8] - r[9])).abs() < 1e-6 * r[10],
            "{r:?}"
        );
    }
    // The averaged columns are blank before the window opens (t = 1 s) and filled after.
    let early = std::fs::read_to_string(out.join("surface_block_00001.csv")).unwrap();
    assert!(early.lines().nth(2).unwrap().ends_with("NaN,NaN,NaN,NaN"));
    assert!(!csv.contains("NaN"));
}

#[test]
fn an_fmu_writes_its_maps_into_the_folder_its_string_parameter_names() {
    use common::fmi::{instantiate, Fmu};
    use sph_thermal::fmi2::exports::*;
    use sph_thermal::fmi2::types::fmi2Status::*;
    use std::ffi::{CStr, CString};

    let dir = tempfile::tempdir().unwrap();
    let res = dir.path().join("resources");
    std::fs::create_dir(&res).unwrap();
    write_binary(
        &res.join("block.stl"),
        &cuboid([0.05; 3], [0.13, 0.15, 0.11], 3),
    );
    std::fs::write(res.join("case.toml"), BLOCK).unwrap();
    let case = Case::from_toml(BLOCK, "case.toml", &res).unwrap();
    let vr = sph_thermal::fmi2::variables::variables(&case).len() as u32;
    let md = sph_thermal::fmi2::model_description::model_description(&case, BLOCK, "block");
    assert!(
        md.contains("name=\"surface_output_dir\"") && md.contains("<String start=\"\"/>"),
        "{md}"
    );
    let fmu = Fmu {
        resources: CString::new(format!("file://{}", res.display())).unwrap(),
        guid: CString::new(sph_thermal::fmi2::model_description::guid(BLOCK)).unwrap(),
        _dir: tempfile::tempdir().unwrap(),
    };
    let out = dir.path().join("maps out");
    let path = CString::new(out.to_str().unwrap()).unwrap();
    unsafe {
        let c = instantiate(&fmu);
        assert!(!c.is_null());
        // A wrong value reference is refused by name.
        assert_eq!(
            fmi2SetString(c, [vr + 1].as_ptr(), 1, [path.as_ptr()].as_ptr()),
            fmi2Error
        );
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        let mut got = [std::ptr::null::<std::ffi::c_char>()];
        assert_eq!(fmi2GetString(c, [vr].as_ptr(), 1, got.as_mut_ptr()), fmi2OK);
        assert_eq!(CStr::from_ptr(got[0]).to_str().unwrap(), "");
        assert_eq!(
            fmi2SetString(c, [vr].as_ptr(), 1, [path.as_ptr()].as_ptr()),
            fmi2OK
        );
        assert_eq!(fmi2GetString(c, [vr].as_ptr(), 1, got.as_mut_ptr()), fmi2OK);
        assert_eq!(CStr::from_ptr(got[0]), path.as_c_str());
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        // Fixed: refused once initialised, and the instance steps on.
        assert_eq!(
            fmi2SetString(c, [vr].as_ptr(), 1, [c"elsewhere".as_ptr()].as_ptr()),
            fmi2Error
        );
        // Steps of 0.5 s against the maps' interval of 1 s, then one of 2.5 s.
        let mut t = 0.0;
        for h in [0.5, 0.5, 0.5, 0.5, 2.5] {
            assert_eq!(fmi2DoStep(c, t, h, 1), fmi2OK);
            t += h;
        }
        fmi2FreeInstance(c);
    }
    let pvd = std::fs::read_to_string(out.join("surface_block.pvd")).unwrap();
    // At 0, 1, 2 and once for the step to 4.5 s.
    assert_eq!(pvd.matches("<DataSet").count(), 4, "{pvd}");
    for k in 0..4 {
        assert!(out.join(format!("surface_block_{k:05}.vtp")).is_file());
        assert!(out.join(format!("surface_block_{k:05}.csv")).is_file());
    }
    let last = std::fs::read_to_string(out.join("surface_block_00003.csv")).unwrap();
    assert!(
        last.starts_with("# surface map \"block\" at t = 4.5e0 s"),
        "{last}"
    );
}
