//! Temperature regions (a heater or cooler in the oil's path): the fluid passing through is
//! held at the region's temperature, the heat that takes is the region's own (`R.Q`), and the
//! budget closes to round-off with it; as an FMU its temperature is an input.

mod common;

use common::fmi::{fmu_of, load, ready, serialized};
use sph_thermal::fmi2::exports::*;
use sph_thermal::fmi2::types::fmi2Status::*;
use sph_thermal::fmi2::variables::variables;
use sph_thermal::{Case, Solver};

/// Oil driven along a periodic channel between cold plates (300 K) through a heater band
/// (`[[temperature_region]]`, 360 K) across the channel.
fn channel(extra: &str) -> String {
    format!(
        "[simulation]\ndimension = 2\ndx = 0.001\nend_time = 10.0\nenergy_transport = true\n\
         fluid_dynamics = true\ngravity = [0.2, 0.0]\nref_velocity = 0.02\n\
         [domain]\nlo = [0.0, -0.004]\nhi = [0.04, 0.014]\nperiodic = [true, false]\n\
         [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 320.0\nheat_cap = 2000.0\nheat_cond = 0.13\ndyn_visc = 0.2\n\
         [[phase]]\nname = \"plates\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 300.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
         [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.04, 0.01]\n\
         [[region]]\nphase = \"plates\"\nshape = \"box\"\nlo = [0.0, -0.004]\nhi = [0.04, 0.0]\n\
         [[region]]\nphase = \"plates\"\nshape = \"box\"\nlo = [0.0, 0.01]\nhi = [0.04, 0.014]\n\
         [[temperature_region]]\nname = \"heater\"\nphase = \"oil\"\nshape = \"box\"\nlo = [0.005, 0.0]\nhi = [0.01, 0.01]\ntemperature = 360.0\n{extra}"
    )
}

#[test]
fn the_budget_closes_with_a_heater_in_the_flow() {
    let case = Case::from_toml(&channel(""), "<channel>", std::path::Path::new(".")).unwrap();
    let mut s = Solver::new(case).unwrap();
    let m0 = s.monitors();
    for _ in 0..1000 {
        let dt = s.stable_step();
        s.step(dt);
    }
    let m = s.monitors();
    let stored = m.stored_energy - m0.stored_energy;
    let walls: f64 = m.walls.iter().map(|w| w.energy).sum();
    let held = m.holds[0].1;
    let err = (stored - walls - held).abs() / held.abs().max(walls.abs());
    let umax = (0..s.particles().len())
        .map(|i| s.particles().vx[i])
        .fold(0.0f64, f64::max);
    println!(
        "heater in a channel, 1000 steps to {:.4} s (u_max {umax:.4} m/s): stored {stored:+.6e} J = \
         heater {held:+.6e} J + plates {walls:+.6e} J, error {err:.1e} of the largest term",
        m.time
    );
    assert!(held > 0.0 && walls < 0.0 && umax > 1e-3);
    assert!(err < 1e-9, "{err}");
    // Every oil particle inside the band holds 360 K.
    let p = s.particles();
    for i in (0..p.len()).filter(|&i| p.phase[i] == 0 && p.x[i] > 0.005 && p.x[i] < 0.01) {
        assert_eq!(p.temp[i], 360.0, "particle at x = {}", p.x[i]);
    }
}

#[test]
fn as_an_fmu_the_region_takes_its_temperature_and_reports_its_heat() {
    let text = channel("");
    let case = Case::from_toml(&text, "<channel>", std::path::Path::new(".")).unwrap();
    let vr = |name: &str| variables(&case).iter().find(|v| v.name == name).unwrap().vr;
    let (t_in, q_out) = (vr("heater.T"), vr("heater.Q"));
    let fmu = fmu_of(&text);
    unsafe {
        let c = ready(&fmu, 0.0);
        assert_eq!(
            fmi2SetReal(c, [t_in].as_ptr(), 1, [f64::NAN].as_ptr()),
            fmi2Error
        );
        assert_eq!(
            fmi2SetReal(c, [t_in].as_ptr(), 1, [-5.0].as_ptr()),
            fmi2Error
        );
        let before = serialized(c);
        let run = |c| {
            // A cooler now: heat comes out of the oil.
            assert_eq!(fmi2SetReal(c, [t_in].as_ptr(), 1, [310.0].as_ptr()), fmi2OK);
            let mut t = 0.0;
            let mut energy = 0.0;
            for _ in 0..4 {
                assert_eq!(fmi2DoStep(c, t, 0.005, 1), fmi2OK);
                t += 0.005;
                let mut q = [0.0];
                assert_eq!(fmi2GetReal(c, [q_out].as_ptr(), 1, q.as_mut_ptr()), fmi2OK);
                energy += q[0] * 0.005;
            }
            (energy, serialized(c))
        };
        let (energy, first) = run(c);
        let state = sph_thermal::fmi2::fmu_state::deserialize(
            &sph_thermal::fmi2::model_description::guid(&text),
            &first,
        )
        .unwrap();
        let held = state.solver.unwrap().holds[0];
        println!(
            "cooler at 310 K over 0.02 s: sum of heater.Q h = {energy:+.6e} J, the region's energy {:+.6e} J",
            held[1]
        );
        assert!(energy < 0.0 && (energy - held[1]).abs() <= 1e-12 * held[1].abs());
        assert_eq!(held[0], 310.0);
        // Rolled back and run again: bit for bit.
        assert_eq!(load(c, &before), (fmi2OK, fmi2OK));
        assert_eq!(run(c).1, first);
        fmi2FreeInstance(c);
    }
}

#[test]
fn bad_temperature_regions_are_case_errors_that_name_the_key() {
    let cases = [
        (
            "phase = \"oil\"",
            "phase = \"plates\"",
            "temperature_region[0].phase",
            "FLUID",
        ),
        (
            "name = \"heater\"",
            "name = \"oil\"",
            "temperature_region[0].name",
            "phase",
        ),
        (
            "temperature = 360.0",
            "temperature = -1.0",
            "temperature_region[0].temperature",
            "K",
        ),
        (
            "shape = \"box\"",
            "shape = \"sphere\"",
            "temperature_region[0].shape",
            "cylinder",
        ),
        (
            "lo = [0.005, 0.0]\nhi = [0.01, 0.01]",
            "lo = [1.0, 0.0]\nhi = [2.0, 0.01]",
            "temperature_region[0]",
            "outside the domain",
        ),
    ];
    for (from, to, key, says) in cases {
        // Changed inside the [[temperature_region]] table only.
        let (head, table) = channel("")
            .split_once("[[temperature_region]]")
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .unwrap();
        assert!(table.contains(from), "{from}");
        let text = format!("{head}[[temperature_region]]{}", table.replace(from, to));
        let err = Case::from_toml(&text, "case.toml", std::path::Path::new("."))
            .unwrap_err()
            .to_string();
        println!("{to}: {err}");
        assert!(
            err.contains(&format!("`{key}`")) && err.contains(says),
            "{err}"
        );
    }
}
