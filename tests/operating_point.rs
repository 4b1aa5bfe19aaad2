//! The operating point from a system model: a rotating wall's speed (`P.rpm`) and the body
//! force (`gravity_x/y/z`) as FMI inputs, checked against closed forms and refused when NaN,
//! out of range, or (speed) changed by more than the case allows in one step.

mod common;

use common::fmi::{fmu_of, instantiate, load, ready, serialized};
use sph_thermal::fmi2::exports::*;
use sph_thermal::fmi2::fmu_state;
use sph_thermal::fmi2::model_description::guid;
use sph_thermal::fmi2::types::fmi2Status::*;
use sph_thermal::fmi2::variables::variables;
use sph_thermal::Case;

fn vr_of(case: &Case, name: &str) -> u32 {
    variables(case)
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .vr
}

/// The solver state inside the FMU (its serialised state, decoded).
unsafe fn state_of(
    c: sph_thermal::fmi2::types::fmi2Component,
    text: &str,
) -> sph_thermal::solver::Snapshot {
    let bytes = unsafe { serialized(c) };
    fmu_state::deserialize(&guid(text), &bytes)
        .unwrap()
        .solver
        .expect("a solver state")
}

/// Circular Couette flow between a rotor of radius r1 (at `rpm`) and a fixed stator r2.
fn couette_case(rpm: f64, max_step: &str) -> String {
    format!(
        "[simulation]\ndimension = 2\ndx = 0.001\nend_time = 10.0\nenergy_transport = true\n\
         fluid_dynamics = true\nref_velocity = 0.04\n\
         [domain]\nlo = [-0.026, -0.026]\nhi = [0.026, 0.026]\n\
         [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 1000.0\ntemp_0 = 300.0\nheat_cap = 2000.0\nheat_cond = 0.13\ndyn_visc = 1.0\n\
         [[phase]]\nname = \"rotor\"\ntype = \"MOVINGWALL\"\nrho_0 = 7850.0\ntemp_0 = 300.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
         motion = {{ rotation = {{ center = [0.0, 0.0], rpm = {rpm}{max_step} }} }}\n\
         [[phase]]\nname = \"stator\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 300.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
         [[region]]\nphase = \"oil\"\nshape = \"cylinder\"\ncenter = [0.0, 0.0]\nradius = 0.02\n\
         [[region]]\nphase = \"stator\"\nshape = \"cylinder\"\ncenter = [0.0, 0.0]\nradius = 0.024\nshell = 4\n\
         [[region]]\nphase = \"rotor\"\nshape = \"cylinder\"\ncenter = [0.0, 0.0]\nradius = 0.01\n"
    )
}

/// Relative L2 error of the oil's u_theta(r) against the Couette profile at `omega`.
fn couette_error(s: &sph_thermal::solver::Snapshot, case: &Case, omega: f64) -> f64 {
    let (r1, r2) = (0.01f64, 0.02f64);
    let a = -omega * r1 * r1 / (r2 * r2 - r1 * r1);
    let b = omega * r1 * r1 * r2 * r2 / (r2 * r2 - r1 * r1);
    let k = s.kinematics.as_ref().unwrap();
    // Phases by id: the generated order (the oil region first).
    let parts = sph_thermal::geometry::generate(case).unwrap();
    let oil = case.phase_index("oil").unwrap() as u16;
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..k.id.len() {
        if parts.phase[k.id[i] as usize] != oil {
            continue;
        }
        let r = k.x[i].hypot(k.y[i]);
        let u = (-k.y[i] * k.vx[i] + k.x[i] * k.vy[i]) / r;
        let exact = a * r + b / r;
        num += (u - exact).powi(2);
        den += exact * exact;
    }
    (num / den).sqrt()
}

#[test]
fn doubling_the_rotor_speed_through_the_fmi_input_doubles_the_couette_flow() {
    let rpm = 60.0 / std::f64::consts::TAU; // 1 rad/s
    let text = couette_case(rpm, "");
    let case = Case::from_toml(&text, "<couette>", std::path::Path::new(".")).unwrap();
    let speed = vr_of(&case, "rotor.rpm");
    let fmu = fmu_of(&text);
    unsafe {
        let c = ready(&fmu, 0.0);
        let mut got = [0.0];
        assert_eq!(
            fmi2GetReal(c, [speed].as_ptr(), 1, got.as_mut_ptr()),
            fmi2OK
        );
        // The case's speed (to the 12 digits an rpm round-trips through rad/s with).
        assert!((got[0] / rpm - 1.0).abs() < 1e-11, "{}", got[0]);
        let start = got[0];
        // 0.25 s is 25 viscous times gap^2 / (pi^2 nu): steady.
        let mut t = 0.0;
        for _ in 0..5 {
            assert_eq!(fmi2DoStep(c, t, 0.05, 1), fmi2OK);
            t += 0.05;
        }
        let e1 = couette_error(&state_of(c, &text), &case, 1.0);
        // Refused, and nothing changes: NaN, past the range, past max_rpm_step (1e4 rpm).
        for bad in [f64::NAN, 2e7, rpm + 2e4] {
            assert_eq!(
                fmi2SetReal(c, [speed].as_ptr(), 1, [bad].as_ptr()),
                fmi2Error,
                "{bad}"
            );
        }
        assert_eq!(
            fmi2GetReal(c, [speed].as_ptr(), 1, got.as_mut_ptr()),
            fmi2OK
        );
        assert_eq!(got[0], start);
        // Doubled: reached over the next step, then steady again.
        assert_eq!(
            fmi2SetReal(c, [speed].as_ptr(), 1, [2.0 * rpm].as_ptr()),
            fmi2OK
        );
        for _ in 0..5 {
            assert_eq!(fmi2DoStep(c, t, 0.05, 1), fmi2OK);
            t += 0.05;
        }
        let s = state_of(c, &text);
        let e2 = couette_error(&s, &case, 2.0);
        let spin = s.spins[case.phase_index("rotor").unwrap()].unwrap();
        println!(
            "Couette through rotor.rpm: L2 error {:.2} % at 1 rad/s, {:.2} % after doubling to 2 \
             rad/s (bar 5 %); the spin holds {:.6} rad/s",
            100.0 * e1,
            100.0 * e2,
            spin.at(t).1
        );
        assert!(e1 < 0.05 && e2 < 0.05, "{e1} {e2}");
        assert!((spin.at(t).1 - 2.0).abs() < 1e-12);
        fmi2FreeInstance(c);
    }
}

#[test]
fn a_speed_change_is_taken_at_a_constant_acceleration_over_the_step() {
    // A case of its own speed limit: 50 rpm a step.
    let text = couette_case(60.0, ", max_rpm_step = 50.0");
    let case = Case::from_toml(&text, "<couette>", std::path::Path::new(".")).unwrap();
    let speed = vr_of(&case, "rotor.rpm");
    let fmu = fmu_of(&text);
    unsafe {
        let c = ready(&fmu, 0.0);
        assert_eq!(
            fmi2SetReal(c, [speed].as_ptr(), 1, [120.0].as_ptr()),
            fmi2Error
        );
        let before = serialized(c);
        let ramped = |c| {
            assert_eq!(
                fmi2SetReal(c, [speed].as_ptr(), 1, [100.0].as_ptr()),
                fmi2OK
            );
            assert_eq!(fmi2DoStep(c, 0.0, 0.01, 1), fmi2OK);
            serialized(c)
        };
        let first = ramped(c);
        // Rolled back (the speed input with it) and done again: the same state, bit for bit.
        assert_eq!(load(c, &before), (fmi2OK, fmi2OK));
        let mut got = [0.0];
        assert_eq!(
            fmi2GetReal(c, [speed].as_ptr(), 1, got.as_mut_ptr()),
            fmi2OK
        );
        assert_eq!(got[0], 60.0);
        assert_eq!(ramped(c), first);
        let s = state_of(c, &text);
        let spin = s.spins[case.phase_index("rotor").unwrap()].unwrap();
        let w = |rpm: f64| rpm * std::f64::consts::TAU / 60.0;
        // Half way: the mean speed; at the end: the new one; the angle is the integral.
        let (a_half, w_half, alpha) = spin.at(0.005);
        let (a_end, w_end, _) = spin.at(0.01);
        println!(
            "ramp 60 -> 100 rpm over 0.01 s: {w_half:.6} rad/s half way, alpha {alpha:.4} rad/s^2"
        );
        assert!((w_half - w(80.0)).abs() < 1e-12 && (w_end - w(100.0)).abs() < 1e-12);
        assert!((alpha - (w(100.0) - w(60.0)) / 0.01).abs() < 1e-9);
        assert!((a_end - 0.01 * w(80.0)).abs() < 1e-12 && a_half < a_end);
        // The next 50 rpm is within the bound again.
        assert_eq!(
            fmi2SetReal(c, [speed].as_ptr(), 1, [149.0].as_ptr()),
            fmi2OK
        );
        fmi2FreeInstance(c);
        // Before the first step a speed is a start value, not a change: 150 rpm is taken at
        // once (the tip bound still holds: 0.2 m/s, half the speed of sound, at 191 rpm).
        let c = instantiate(&fmu);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(
            fmi2SetReal(c, [speed].as_ptr(), 1, [150.0].as_ptr()),
            fmi2OK
        );
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(
            fmi2SetReal(c, [speed].as_ptr(), 1, [170.0].as_ptr()),
            fmi2OK
        );
        assert_eq!(
            fmi2SetReal(c, [speed].as_ptr(), 1, [200.0].as_ptr()),
            fmi2Error
        );
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        let spin = state_of(c, &text).spins[case.phase_index("rotor").unwrap()].unwrap();
        assert!((spin.at(0.0).1 - w(170.0)).abs() < 1e-12 && spin.alpha == 0.0);
        fmi2FreeInstance(c);
    }
}

const STEPS: usize = 12;
const RAMP: usize = 6;

/// Least-squares slope of the oil's level (its highest particle per column of the 40), over
/// the inner columns, away from the walls.
fn level_slope(s: &sph_thermal::solver::Snapshot, case: &Case) -> f64 {
    let k = s.kinematics.as_ref().unwrap();
    let parts = sph_thermal::geometry::generate(case).unwrap();
    let mut top = [f64::NEG_INFINITY; 40];
    for i in 0..k.id.len() {
        if parts.phase[k.id[i] as usize] != 0 {
            continue;
        }
        let col = ((k.x[i] / 0.0025).floor().max(0.0) as usize).min(39);
        top[col] = top[col].max(k.y[i]);
    }
    let pts: Vec<(f64, f64)> = (4..36)
        .map(|j| ((j as f64 + 0.5) * 0.0025, top[j]))
        .collect();
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>()
}

#[test]
fn a_tilted_body_force_tilts_the_free_surface_to_its_hydrostatic_level() {
    // A 2D tank, water 50 mm deep and 100 mm wide at rest under gravity; then the system model
    // adds a lateral acceleration: the body force (3, -9.81) m/s^2 tilts the level to a slope
    // of 3 / 9.81. A viscous liquid so the slosh settles in a few tenths of a second.
    let text = "[simulation]\ndimension = 2\ndx = 0.0025\nend_time = 10.0\nenergy_transport = true\n\
        fluid_dynamics = true\ngravity = [0.0, -9.81]\nref_velocity = 1.0\nnegative_pressure = false\n\
        [domain]\nlo = [-0.0075, -0.0075]\nhi = [0.1075, 0.1]\n\
        [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 1000.0\ntemp_0 = 300.0\nheat_cap = 2000.0\nheat_cond = 0.13\ndyn_visc = 3.0\n\
        [[phase]]\nname = \"tank\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 300.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
        [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.1, 0.05]\n\
        [[region]]\nphase = \"tank\"\nshape = \"box\"\nlo = [-0.0075, -0.0075]\nhi = [0.1075, 0.1]\nshell = 3\n";
    let case = Case::from_toml(text, "<tank>", std::path::Path::new(".")).unwrap();
    let (gx, gy) = (vr_of(&case, "gravity_x"), vr_of(&case, "gravity_y"));
    assert!(
        variables(&case).iter().all(|v| v.name != "gravity_z"),
        "2D has no z"
    );
    let fmu = fmu_of(text);
    unsafe {
        let c = ready(&fmu, 0.0);
        assert_eq!(
            fmi2SetReal(c, [gx].as_ptr(), 1, [f64::NAN].as_ptr()),
            fmi2Error
        );
        assert_eq!(
            fmi2SetReal(c, [gy].as_ptr(), 1, [f64::INFINITY].as_ptr()),
            fmi2Error
        );
        let mut t = 0.0;
        let exact = 3.0 / 9.81;
        let mut slopes = Vec::new();
        // The lateral acceleration ramps up over 0.3 s (as a vehicle's would), then holds.
        for k in 0..STEPS {
            let a = 3.0 * ((k + 1) as f64 / RAMP as f64).min(1.0);
            assert_eq!(fmi2SetReal(c, [gx].as_ptr(), 1, [a].as_ptr()), fmi2OK);
            assert_eq!(fmi2DoStep(c, t, 0.05, 1), fmi2OK);
            t += 0.05;
            slopes.push(level_slope(&state_of(c, text), &case));
        }
        let s = state_of(c, text);
        assert_eq!(s.gravity, Some([3.0, -9.81, 0.0]));
        let slope = *slopes.last().unwrap();
        println!(
            "tilted tank: free-surface slope every 0.05 s {:?}; at {t:.2} s {slope:.4} against \
             {exact:.4} ({:+.2} %, bar 5 %)",
            slopes
                .iter()
                .map(|x| (x * 1e4).round() / 1e4)
                .collect::<Vec<_>>(),
            100.0 * (slope / exact - 1.0),
        );
        assert!((slope / exact - 1.0).abs() < 0.05, "{slope}");
        fmi2FreeInstance(c);
    }
}

#[test]
fn a_bad_speed_bound_is_a_case_error_that_names_its_key() {
    for bad in ["-1.0", "0.0", "inf"] {
        let text = couette_case(60.0, &format!(", max_rpm_step = {bad}"));
        let err = Case::from_toml(&text, "case.toml", std::path::Path::new("."))
            .unwrap_err()
            .to_string();
        println!("max_rpm_step = {bad}: {err}");
        assert!(
            err.contains("phase[1].motion.rotation.max_rpm_step") && err.contains("positive"),
            "{err}"
        );
    }
}
