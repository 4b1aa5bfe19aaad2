//! Inlets and outlets: particles enter through a buffer on the inlet's lattice and leave
//! through an outlet box; mass and enthalpy are counted exactly, and the energy budget closes
//! to round-off with them; states with a changed particle count restore bit for bit.

use sph_thermal::{Case, Solver};

/// Oil (rho 850, cp 2000, k 10) pushed along a straight 2D channel 10 mm high from an inlet
/// at x = 0 (a 10 mm segment, 320 K, `mdot` kg/s per metre) to an outlet box over the last
/// 10 mm of the channel (x >= `length`). Plates (`plate_t`, fixed) above and below from x = 0;
/// beside the inlet's buffer a nozzle wall at the inlet's temperature.
fn pipe(length: f64, mdot: f64, plate_t: f64, extra: &str) -> String {
    let end = length + 0.01;
    format!(
        "[simulation]\ndimension = 2\ndx = 0.001\nend_time = 100.0\nenergy_transport = true\n\
         fluid_dynamics = true\ngravity = [0.0, 0.0]\nsound_speed = 2.0\n\
         [domain]\nlo = [-0.004, -0.004]\nhi = [{end}, 0.014]\n\
         [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 320.0\nheat_cap = 2000.0\nheat_cond = 10.0\ndyn_visc = 0.05\n\
         [[phase]]\nname = \"plates\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = {plate_t}\nheat_cap = 470.0\nheat_cond = 45.0\n\
         [[phase]]\nname = \"nozzle\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 320.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
         [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [{length}, 0.01]\n\
         [[region]]\nphase = \"plates\"\nshape = \"box\"\nlo = [0.0, -0.004]\nhi = [{end}, 0.0]\n\
         [[region]]\nphase = \"plates\"\nshape = \"box\"\nlo = [0.0, 0.01]\nhi = [{end}, 0.014]\n\
         [[region]]\nphase = \"nozzle\"\nshape = \"box\"\nlo = [-0.004, -0.004]\nhi = [0.0, 0.0]\n\
         [[region]]\nphase = \"nozzle\"\nshape = \"box\"\nlo = [-0.004, 0.01]\nhi = [0.0, 0.014]\n\
         [[inlet]]\nname = \"feed\"\nphase = \"oil\"\ncenter = [0.0, 0.005]\nnormal = [1.0, 0.0]\nwidth = 0.01\nmass_flow = {mdot}\ntemperature = 320.0\n\
         [[outlet]]\nname = \"drain\"\nlo = [{length}, 0.0]\nhi = [{end}, 0.01]\n{extra}"
    )
}

fn solver(src: &str) -> Solver {
    let case = Case::from_toml(src, "<pipe>", std::path::Path::new(".")).unwrap();
    Solver::new(case).unwrap()
}

fn count(s: &Solver, phase: u16) -> usize {
    s.particles().phase.iter().filter(|&&p| p == phase).count()
}

/// A row of the inlet's lattice: 10 particles of 850 kg/m^3 x (1 mm)^2.
const ROW: f64 = 10.0 * 850.0 * 1e-6;

#[test]
fn mass_in_equals_mass_out_in_a_straight_pipe() {
    // 1.7 kg/s per metre: 0.2 m/s through the 10 mm inlet (Mach 0.1, Re 34).
    let mut s = solver(&pipe(0.02, 1.7, 320.0, ""));
    let (n0, m0) = (count(&s, 0), s.phase_mass(0));
    s.advance_by(0.2).unwrap(); // two flow-throughs
    let (i0, o0) = (s.inlet_flows()[0].mass, s.outlet_flows()[0].mass);
    let mut worst: f64 = 0.0;
    let mut windows = 0;
    let t0 = s.time();
    while s.time() < t0 + 0.5 {
        let (i1, o1) = (s.inlet_flows()[0].mass, s.outlet_flows()[0].mass);
        s.advance_steps(100).unwrap();
        let (i2, o2) = (s.inlet_flows()[0].mass, s.outlet_flows()[0].mass);
        worst = worst.max(((i2 - i1) - (o2 - o1)).abs());
        windows += 1;
    }
    let (di, dout) = (s.inlet_flows()[0].mass - i0, s.outlet_flows()[0].mass - o0);
    let rel = (di - dout).abs() / di;
    let span = s.time() - t0;
    println!(
        "straight pipe at steady state over {span:.3} s ({windows} windows of 100 steps): in \
         {di:.6e} kg, out {dout:.6e} kg per metre, |in - out| / in = {:.3} %; worst window \
         |in - out| = {:.2} rows of the inlet (a window moves {:.2} rows)",
        100.0 * rel,
        worst / ROW,
        di / ROW / windows as f64
    );
    assert!(rel < 0.01, "{rel}");
    // Whole particles move: a window of 100 steps may see a row leave before it enters.
    assert!(worst <= 1.0 * ROW + 1e-12, "{worst}");
    // The bookkeeping is exact: counts, and masses to round-off.
    let (fi, fo) = (&s.inlet_flows()[0], &s.outlet_flows()[0]);
    let dn = count(&s, 0) as i64 - n0 as i64;
    assert_eq!(dn, fi.particles as i64 - fo.particles as i64);
    let dm = s.phase_mass(0) - m0;
    let err = (dm - (fi.mass - fo.mass)).abs() / fi.mass;
    println!(
        "bookkeeping: {} particles in, {} out, count change {dn}; mass change {dm:+.6e} kg = in - \
         out {:+.6e} kg to {err:.1e} of the mass fed",
        fi.particles,
        fo.particles,
        fi.mass - fo.mass
    );
    assert!(err < 1e-12, "{err}");
    assert!(fi.particles > 300);
}
