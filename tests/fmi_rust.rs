//! The packaged FMU loaded and stepped from Rust through the `fmi` crate's importer, and the
//! exported functions driven directly for the state machine and error handling.

use std::path::{Path, PathBuf};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common};
use fmi::traits::FmiImport;

/// Packages the bundled case with the cdylib built for these tests.
fn package(dir: &Path) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let exe = std::env::current_exe().unwrap();
    let lib = exe.parent().unwrap().join("libsph_thermal.so");
    let out = dir.join("emotor_cooling.fmu");
    sph_thermal::fmi2::package::write_fmu(
        &root.join("examples/emotor_cooling.toml"),
        Some(&lib),
        &out,
    )
    .unwrap();
    out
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
