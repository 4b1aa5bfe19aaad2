//! Robin interface on a wall: `Q_ext = G_ext (T_ext - T_surface)` through its outer surface,
//! point-implicit inside every substep. Limits (adiabatic, isothermal), the energy budget,
//! rollback and the FMI variables.

use std::path::Path;

mod common;

use sph_thermal::fmi2::fmu_state;
use sph_thermal::fmi2::instance::{Instance, Logger};
use sph_thermal::fmi2::model_description::{guid, model_description};
use sph_thermal::fmi2::types::*;
use sph_thermal::{Case, Solver};

/// Water between a left wall (x < 0, 3 layers, its left face free) and a fixed cold wall on
/// the right, y periodic. `left` is the left wall's extra keys.
fn slab(left_kind: &str, left: &str) -> String {
    format!(
        "[simulation]\ndimension = 2\ndx = 0.001\nend_time = 400.0\nenergy_transport = true\n\
         [domain]\nlo = [-0.003, 0.0]\nhi = [0.013, 0.008]\nperiodic = [false, true]\n\
         [[phase]]\nname = \"water\"\ntype = \"FLUID\"\nrho_0 = 1000.0\ntemp_0 = 300.0\nheat_cap = 4180.0\nheat_cond = 6.0\n\
         [[phase]]\nname = \"hot\"\ntype = \"{left_kind}\"\nrho_0 = 7850.0\ntemp_0 = 350.0\nheat_cap = 4700.0\nheat_cond = 600.0\n{left}\n\
         [[phase]]\nname = \"cold\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 300.0\nheat_cap = 470.0\nheat_cond = 600.0\n\
         [[region]]\nphase = \"water\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.01, 0.008]\n\
         [[region]]\nphase = \"hot\"\nshape = \"box\"\nlo = [-0.003, 0.0]\nhi = [0.0, 0.008]\n\
         [[region]]\nphase = \"cold\"\nshape = \"box\"\nlo = [0.01, 0.0]\nhi = [0.013, 0.008]\n"
    )
}

fn robin_slab() -> String {
    slab("WALL", "evolve_temp = true\nrobin = true")
}

fn solver(text: &str) -> Solver {
    Solver::new(Case::from_toml(text, "<robin>", Path::new(".")).unwrap()).unwrap()
}

#[test]
fn the_outer_surface_is_the_free_face_only() {
    let s = solver(&robin_slab());
    // The free face x = -0.003 is 8 mm long (per metre of depth: 0.008 m^2); the face wetted
    // by the water is not part of it.
    let a = s.outer_area("hot").unwrap();
    println!("outer area {a:.6e} m^2 per m (exact 8e-3)");
    assert!((a / 0.008 - 1.0).abs() < 0.02, "{a}");
}

#[test]
fn with_no_conductance_the_wall_is_adiabatic() {
    // Only the water and the Robin wall: a closed system when G_ext = 0.
    let text = robin_slab()
        .replace("hi = [0.013, 0.008]\nperiodic", "hi = [0.01, 0.008]\nperiodic")
        .replace(
            "[[region]]\nphase = \"cold\"\nshape = \"box\"\nlo = [0.01, 0.0]\nhi = [0.013, 0.008]\n",
            "",
        );
    let text = text.replace(
        "[[phase]]\nname = \"cold\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 300.0\nheat_cap = 470.0\nheat_cond = 600.0\n",
        "",
    );
    let mut s = solver(&text);
    s.set_external("hot", 400.0, 0.0).unwrap();
    let e0 = s.particles().thermal_energy();
    s.advance_to(50.0).unwrap();
    let drift = (s.particles().thermal_energy() - e0).abs() / e0;
    println!(
        "adiabatic Robin wall: energy drift {drift:.2e} over {} steps",
        s.steps()
    );
    assert!(drift < 1e-12, "{drift}");
    assert_eq!(s.external_energies()[1], 0.0);
}

#[test]
fn a_large_conductance_holds_the_surface_like_a_fixed_wall() {
    let mut fixed = solver(&slab("WALL", ""));
    let mut robin = solver(&robin_slab());
    robin.set_external("hot", 350.0, 1e9).unwrap();
    let t = 400.0;
    fixed.advance_to(t).unwrap();
    let e_ext0 = robin.external_energies()[1];
    robin.advance_to(t).unwrap();
    // Heat into the water from the hot side, at the end (steady by now: L^2/alpha = 69 s).
    let q = |s: &Solver| s.monitors().wall("hot").unwrap().heat_flow;
    let (qf, qr) = (q(&fixed), q(&robin));
    println!(
        "hot side heat flow at t = {t} s: fixed wall {qf:.4} W/m, Robin wall (G = 1e9 W/K) {qr:.4} W/m ({:+.3} %)",
        100.0 * (qr / qf - 1.0)
    );
    assert!((qr / qf - 1.0).abs() < 0.01);
    // The energy budget of the Robin case: the evolving particles gained what came in from
    // outside and from the fixed cold wall.
    let m = robin.monitors();
    let cold = m.wall("cold").unwrap().energy;
    let hot = m.wall("hot").unwrap();
    let gained_ext = hot.external_energy.unwrap() - e_ext0;
    assert!(gained_ext > 0.0);
    let s0 = solver(&robin_slab()).particles().stored_energy(0.0);
    let stored = m.stored_energy - s0;
    let err = (stored - (gained_ext + cold)).abs() / gained_ext;
    println!("budget: stored {stored:.6e} J = outside {gained_ext:.6e} J + cold wall {cold:.6e} J, relative error {err:.1e}");
    assert!(err < 1e-9, "{err}");
}

#[test]
fn robin_inputs_are_fmi_variables_with_ranges_and_roll_back() {
    let text = robin_slab();
    let case = Case::from_toml(&text, "<robin>", Path::new(".")).unwrap();
    let xml = model_description(&case, &text, "robin");
    for name in ["hot.T_ext", "hot.G_ext", "hot.Q_ext"] {
        assert!(xml.contains(&format!("name=\"{name}\"")), "{name}");
    }
    assert!(!xml.contains("cold.T_ext"));
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("case.toml"), &text).unwrap();
    let cb = fmi2CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    let g = guid(&text);
    let mut inst = Instance::new("t", &g, dir.path(), Logger::new(&cb, "t", false))
        .map_err(|e| e.1)
        .unwrap();
    let vr = |name: &str| {
        sph_thermal::fmi2::variables::variables(&case)
            .iter()
            .find(|v| v.name == name)
            .unwrap()
            .vr
    };
    let (t_ext, g_ext, q_ext) = (vr("hot.T_ext"), vr("hot.G_ext"), vr("hot.Q_ext"));
    inst.setup_experiment(0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    for (v, bad) in [
        (g_ext, f64::NAN),
        (g_ext, -1.0),
        (g_ext, f64::INFINITY),
        (t_ext, f64::NAN),
        (t_ext, -5.0),
        (t_ext, f64::INFINITY),
    ] {
        let err = inst.set_real(&[v], &[bad]).unwrap_err();
        assert_eq!(err.status, fmi2Status::fmi2Error);
        assert!(!err.breaks_instance, "{}", err.message);
    }
    inst.set_real(&[t_ext, g_ext], &[320.0, 0.05]).unwrap();
    inst.do_step(0.0, 2.0).unwrap();
    let saved = fmu_state::serialize(&g, &inst.snapshot());
    inst.do_step(2.0, 2.0).unwrap();
    let mut out = [0.0; 2];
    inst.get_real(&[q_ext, vr("hot.T")], &mut out).unwrap();
    // The wall started at 350 K, the outside is at 320 K: heat leaves through the interface.
    assert!(out[0] < 0.0, "{out:?}");
    let state = fmu_state::deserialize(&g, &saved).unwrap();
    inst.restore(&state).unwrap();
    inst.do_step(2.0, 2.0).unwrap();
    let mut again = [0.0; 2];
    inst.get_real(&[q_ext, vr("hot.T")], &mut again).unwrap();
    assert_eq!(out, again, "rollback is bit for bit");
    println!("Q_ext over the step: {:.6} W/m", out[0]);
}

#[test]
fn robin_is_refused_where_it_cannot_apply() {
    for (kind, extra, says) in [
        ("FLUID", "robin = true", "FLUID"),
        ("WALL", "robin = true", "fixed-temperature"),
    ] {
        let text = slab(kind, extra);
        let err = Case::from_toml(&text, "<robin>", Path::new("."))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            err.contains("`phase[1].robin`") && err.contains(says),
            "{err}"
        );
    }
    // A Robin wall whose every face touches other particles has no outer surface.
    let text = robin_slab().replace("lo = [-0.003, 0.0]\nhi = [0.013", "lo = [-0.007, 0.0]\nhi = [0.013").replace(
        "[[region]]\nphase = \"cold\"",
        "[[region]]\nphase = \"water\"\nshape = \"box\"\nlo = [-0.007, 0.0]\nhi = [-0.003, 0.008]\n[[region]]\nphase = \"cold\"",
    );
    let err = Solver::new(Case::from_toml(&text, "<robin>", Path::new(".")).unwrap())
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(err.contains("no outer surface"), "{err}");
}

#[test]
fn a_robin_slab_converges_at_second_order_within_half_a_percent_of_its_swing() {
    // Both faces Robin, the mean over Fo = 0.1 ... 1 against the series. The face is placed
    // where the geometry is (the missing pairs' moment, the depth by the colour): before, the
    // face acted 1.4 dx inside the body (Bi = 10: 5.95 % / 2.80 % at 10 / 20 across, first
    // order); now 0.51 % / 0.13 %.
    for bi in [0.1, 1.0, 10.0, 100.0] {
        let (e10, e20) = (
            common::walls::robin_slab(bi, 10),
            common::walls::robin_slab(bi, 20),
        );
        println!(
            "Robin slab Bi = {bi}: {e10:.4} % at 10 across, {e20:.4} % at 20 (ratio {:.2})",
            e10 / e20
        );
        assert!(e20 < 0.5, "Bi = {bi}: {e20} %");
        assert!(e10 / e20 >= 3.0, "Bi = {bi}: {e10} -> {e20}");
    }
}

#[test]
fn a_robin_cylinder_at_bi_ten_is_within_one_percent_of_its_swing() {
    // A curved face: the staircase's particles between the lattice's depths read theirs from
    // the colour (before: 7.6 % / 3.6 % at 10 / 20 spacings in radius).
    let (e10, e20) = (
        common::walls::robin_cylinder(10),
        common::walls::robin_cylinder(20),
    );
    println!("Robin cylinder Bi = 10: {e10:.4} % at R = 10 dx, {e20:.4} % at 20 dx");
    assert!(e20 < 1.0 && e10 / e20 > 2.5, "{e10} {e20}");
}
