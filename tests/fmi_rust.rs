//! The packaged FMU loaded and stepped from Rust through the `fmi` crate's importer, and the
//! exported functions driven directly for the state machine and error handling.

use std::path::{Path, PathBuf};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common};
use fmi::traits::FmiImport;

/// Packages the bundled case with the cdylib built for these tests.
fn package(dir: &Path) -> PathBuf {
    package_case(dir, "examples/emotor_cooling.toml")
}

/// Packages `case` (relative to the crate) with the cdylib built for these tests.
fn package_case(dir: &Path, case: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let exe = std::env::current_exe().unwrap();
    let lib = exe.parent().unwrap().join("libsph_thermal.so");
    let stem = Path::new(case).file_stem().unwrap().to_str().unwrap();
    let out = dir.join(format!("{stem}.fmu"));
    sph_thermal::fmi2::package::write_fmu(&root.join(case), Some(&lib), &out).unwrap();
    out
}

#[test]
fn fmi_crate_feeds_and_drains_the_pipe_fmu() {
    let dir = tempfile::tempdir().unwrap();
    let import: Fmi2Import =
        fmi::import::from_path(package_case(dir.path(), "tests/cases/pipe_2d.toml")).unwrap();
    let md = import.model_description();
    let vr = |name: &str| {
        md.model_variables
            .variables
            .iter()
            .find(|v| v.name == name)
            .unwrap_or_else(|| panic!("no variable {name}"))
            .value_reference
    };
    let mut inst = import.instantiate_cs("rust", false, true).unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst.set_real(&[vr("feed.mdot"), vr("feed.T")], &[1.7, 330.0])
        .unwrap();
    let mut out = [0.0; 3];
    for k in 0..4 {
        inst.do_step(k as f64 * 0.02, 0.02, true).unwrap();
    }
    inst.get_real(
        &[vr("feed.mdot_delivered"), vr("drain.mdot"), vr("oil.mass")],
        &mut out,
    )
    .unwrap();
    println!(
        "fmi crate, pipe FMU after 0.08 s: feed.mdot_delivered {:.4} kg/s/m, drain.mdot {:.4} \
         kg/s/m, oil.mass {:.6} kg/m",
        out[0], out[1], out[2]
    );
    // 0.02 s steps carry 4 rows of the inlet (whole particles).
    assert!(
        (out[0] - 1.7).abs() < 0.25 * 1.7 && out[1] > 1.0 && out[2] > 0.1,
        "{out:?}"
    );
    assert!(inst.set_real(&[vr("feed.mdot")], &[f64::NAN]).is_err());
}

#[test]
fn fmi_crate_loads_and_steps_the_fmu() {
    let dir = tempfile::tempdir().unwrap();
    let import: Fmi2Import = fmi::import::from_path(package(dir.path())).unwrap();
    let md = import.model_description();
    assert_eq!(md.fmi_version, "2.0");
    let vr = |name: &str| {
        md.model_variables
            .variables
            .iter()
            .find(|v| v.name == name)
            .unwrap_or_else(|| panic!("no variable {name}"))
            .value_reference
    };
    let (t_housing, q_housing, e_housing, q_in, t_winding, stored) = (
        vr("housing.T"),
        vr("housing.Q"),
        vr("housing.E"),
        vr("winding.Q_in"),
        vr("winding.T"),
        vr("stored_energy"),
    );

    let mut inst = import.instantiate_cs("rust", false, true).unwrap();
    assert_eq!(inst.get_version(), "2.0");
    inst.setup_experiment(None, 0.0, Some(100.0)).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let mut s0 = [0.0];
    inst.get_real(&[stored], &mut s0).unwrap();

    inst.set_real(&[t_housing, q_in], &[360.0, 4.0]).unwrap();
    let h = 2.5;
    let mut sum_q = 0.0;
    for k in 0..40 {
        inst.do_step(k as f64 * h, h, true).unwrap();
        let mut q = [0.0];
        inst.get_real(&[q_housing], &mut q).unwrap();
        sum_q += q[0] * h;
    }
    let mut v = [0.0; 3];
    inst.get_real(&[e_housing, t_winding, stored], &mut v)
        .unwrap();
    let [e, t_w, s1] = v;
    println!("after 100 s: housing.E = {e:.6} J, winding.T = {t_w:.4} K");
    // The housing (360 K) heats the oil (330 K); Q integrates to E.
    assert!(e > 0.0);
    assert!((sum_q - e).abs() < 1e-9 * e.abs());
    // Everything put in is stored: housing heat plus 4 W for 100 s.
    assert!(((s1 - s0[0]) - (e + 400.0)).abs() < 1e-9 * (e + 400.0));
    // 4 W warm the winding (about 220 J/K) by under 2 K while the cooler oil draws heat off.
    assert!(t_w > 335.0 && t_w < 342.0, "{t_w}");
    // Past the stop time is refused.
    assert!(inst.do_step(100.0, 1.0, true).is_err());
    inst.terminate().unwrap();
}
