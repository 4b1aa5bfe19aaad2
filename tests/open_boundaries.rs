//! Inlets and outlets: particles enter through a buffer on the inlet's lattice and leave
//! through an outlet box; mass and enthalpy are counted exactly, and the energy budget closes
//! to round-off with them; states with a changed particle count restore bit for bit.

mod common;

use common::fmi::{fmu_of, load, ready, reals, serialized};
use sph_thermal::fmi2::exports::*;
use sph_thermal::fmi2::types::fmi2Status::*;
use sph_thermal::fmi2::variables::variables;
use sph_thermal::{Case, Solver};

/// Oil (rho 850, cp 2000, k 10) pushed along a straight 2D channel 10 mm high from an inlet
/// at x = 0 (a 10 mm segment, 320 K, `mdot` kg/s per metre) to an outlet box over the last
/// 10 mm of the channel (x >= `length`). Plates (`plate_t`, fixed) above and below along the
/// whole channel, the inlet's buffer (its last 4 mm of feed) included.
fn pipe(length: f64, mdot: f64, plate_t: f64, extra: &str) -> String {
    let end = length + 0.01;
    format!(
        "[simulation]\ndimension = 2\ndx = 0.001\nend_time = 100.0\nenergy_transport = true\n\
         fluid_dynamics = true\ngravity = [0.0, 0.0]\nsound_speed = 2.0\n\
         [domain]\nlo = [-0.004, -0.004]\nhi = [{end}, 0.014]\n\
         [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 320.0\nheat_cap = 2000.0\nheat_cond = 10.0\ndyn_visc = 0.05\n\
         [[phase]]\nname = \"plates\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = {plate_t}\nheat_cap = 470.0\nheat_cond = 45.0\n\
         [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [{length}, 0.01]\n\
         [[region]]\nphase = \"plates\"\nshape = \"box\"\nlo = [-0.004, -0.004]\nhi = [{end}, 0.0]\n\
         [[region]]\nphase = \"plates\"\nshape = \"box\"\nlo = [-0.004, 0.01]\nhi = [{end}, 0.014]\n\
         [[inlet]]\nname = \"feed\"\nphase = \"oil\"\ncenter = [0.0, 0.005]\nnormal = [1.0, 0.0]\nwidth = 0.01\nmass_flow = {mdot}\ntemperature = 320.0\n\
         [[outlet]]\nname = \"drain\"\nlo = [{length}, 0.0]\nhi = [{end}, 0.01]\n{extra}"
    )
}

fn solver(src: &str) -> Solver {
    let case = Case::from_toml(src, "<pipe>", std::path::Path::new(".")).unwrap();
    Solver::new(case).unwrap()
}

/// The FMU of a case and its value references by variable name.
fn fmu_and_refs(text: &str) -> (common::fmi::Fmu, std::collections::HashMap<String, u32>) {
    let case = Case::from_toml(text, "<pipe>", std::path::Path::new(".")).unwrap();
    let refs = variables(&case)
        .into_iter()
        .map(|v| (v.name, v.vr))
        .collect();
    (fmu_of(text), refs)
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

#[test]
fn mass_in_equals_mass_out_over_twenty_flow_throughs() {
    // After two flow-through times of settling, twenty more (2 s at 0.2 m/s along 20 mm):
    // the feed and the drain agree within 0.2 % and the inventory does not drift (whole
    // particles leave, so it moves by a few of its 200 around its mean, and comes back).
    let mut s = solver(&pipe(0.02, 1.7, 320.0, ""));
    s.advance_by(0.2).unwrap();
    let (i0, o0, n0) = (
        s.inlet_flows()[0].mass,
        s.outlet_flows()[0].mass,
        count(&s, 0) as i64,
    );
    let mut swing: i64 = 0;
    for _ in 0..20 {
        s.advance_by(0.1).unwrap();
        swing = swing.max((count(&s, 0) as i64 - n0).abs());
    }
    let (di, dout) = (s.inlet_flows()[0].mass - i0, s.outlet_flows()[0].mass - o0);
    let rel = (di - dout) / di;
    println!(
        "20 flow-throughs at 10 across: in {di:.6e} kg, out {dout:.6e} kg per metre, (in - \
         out) / in = {:+.4} %; the inventory ({n0} particles with the buffer) within {swing} \
         particles of where it began",
        100.0 * rel
    );
    assert!(rel.abs() < 0.002, "{rel}");
    assert!(swing <= 10, "the inventory drifted by {swing} particles");
}

/// The terms of the energy budget since the start [J]: stored change, walls' heat into the
/// fluid, inlets in, outlets out, temperature regions.
fn budget(s: &Solver, stored0: f64) -> (f64, f64, f64, f64, f64) {
    let m = s.monitors();
    let walls: f64 = m.walls.iter().map(|w| w.energy).sum();
    let inlets: f64 = s.inlet_flows().iter().map(|f| f.energy).sum();
    let outlets: f64 = s.outlet_flows().iter().map(|f| f.energy).sum();
    let holds: f64 = s.hold_energies().iter().sum();
    (m.stored_energy - stored0, walls, inlets, outlets, holds)
}

#[test]
fn a_heated_pipe_carries_the_wall_heat_out_of_its_outlet() {
    // Plates at 360 K, oil in at 320 K: at steady state Q_wall = mdot cp (T_out - T_in).
    let mut s = solver(&pipe(0.02, 1.7, 360.0, ""));
    s.advance_by(0.3).unwrap(); // three flow-throughs
    let e0 = s
        .monitors()
        .walls
        .iter()
        .map(|w| (w.name.clone(), w.energy))
        .collect::<Vec<_>>();
    let (o0, i0) = (s.outlet_flows()[0].clone(), s.inlet_flows()[0].clone());
    let stored0 = s.monitors().stored_energy;
    let t0 = s.time();
    s.advance_by(0.5).unwrap();
    let span = s.time() - t0;
    let m = s.monitors();
    let q = |name: &str| {
        let w = m.walls.iter().position(|w| w.name == name).unwrap();
        (m.walls[w].energy - e0[w].1) / span
    };
    let (o, i) = (&s.outlet_flows()[0], &s.inlet_flows()[0]);
    let mdot = (o.mass - o0.mass) / span;
    let t_out = (o.mass_temp - o0.mass_temp) / (o.mass - o0.mass);
    let carried = mdot * 2000.0 * (t_out - 320.0);
    let plates = q("plates");
    let err = (plates - carried) / plates;
    // Stored energy counted from 320 K (the whole-particle count changes by a row now and
    // then, and a row holds m cp T of absolute energy).
    let dmass = (i.mass - i0.mass) - (o.mass - o0.mass);
    let stored = (m.stored_energy - stored0 - dmass * 2000.0 * 320.0) / span;
    println!(
        "heated pipe, {span:.2} s at steady state: plates give {plates:.4} W/m, mdot cp (T_out - \
         T_in) = {mdot:.4} kg/s/m x 2000 x ({t_out:.4} - 320) K = {carried:.4} W/m: {:+.2} %; \
         mdot in {:.4} kg/s/m, storage {stored:+.4} W/m",
        100.0 * err,
        (i.mass - i0.mass) / span,
    );
    assert!(t_out > 321.0, "{t_out}");
    assert!(err.abs() < 0.02, "{err}");
}

#[test]
fn the_budget_closes_with_inlets_outlets_walls_and_a_temperature_region() {
    let extra = "[[temperature_region]]\nname = \"cooler\"\nphase = \"oil\"\nshape = \"box\"\n\
                 lo = [0.008, 0.0]\nhi = [0.01, 0.01]\ntemperature = 300.0\n";
    let mut s = solver(&pipe(0.02, 1.7, 360.0, extra));
    let stored0 = s.monitors().stored_energy;
    s.advance_steps(500).unwrap();
    // The circuit changes the feed half way.
    s.set_inlet_temperature("feed", 340.0).unwrap();
    s.set_inlet_flow("feed", 1.2).unwrap();
    s.advance_steps(500).unwrap();
    let (stored, walls, inlets, outlets, holds) = budget(&s, stored0);
    let residual = stored - (walls + inlets - outlets + holds);
    let scale = [walls, inlets, outlets, holds]
        .iter()
        .fold(0.0f64, |a, b| a.max(b.abs()));
    println!(
        "budget over 1000 steps ({:.4} s, {} in, {} out): stored {stored:+.6e} J = walls \
         {walls:+.6e} + inlets {inlets:+.6e} - outlets {outlets:+.6e} + cooler {holds:+.6e}; \
         residual {:.1e} of the largest term",
        s.elapsed(),
        s.inlet_flows()[0].particles,
        s.outlet_flows()[0].particles,
        residual.abs() / scale
    );
    assert!(s.outlet_flows()[0].particles > 100 && holds < 0.0 && walls > 0.0);
    assert!(residual.abs() < 1e-9 * scale, "{residual}");
}

/// Every evolving field of the particles, bit for bit.
fn fingerprint(s: &Solver) -> Vec<u64> {
    let p = s.particles();
    let mut v: Vec<u64> = p.id.iter().map(|&i| i as u64).collect();
    for f in [
        &p.x, &p.y, &p.z, &p.vx, &p.vy, &p.vz, &p.rho, &p.temp, &p.mass,
    ] {
        v.extend(f.iter().map(|x| x.to_bits()));
    }
    v.extend(p.buffer.iter().map(|&b| b as u64));
    v.extend(
        s.inlet_flows()
            .iter()
            .flat_map(|f| [f.mass.to_bits(), f.energy.to_bits()]),
    );
    v.extend(
        s.outlet_flows()
            .iter()
            .flat_map(|f| [f.mass.to_bits(), f.energy.to_bits()]),
    );
    v
}

#[test]
fn states_with_inflow_and_outflow_restore_bit_for_bit() {
    // The inlet starts closed: a state from before it opened has fewer particles than later.
    let mut s = solver(&pipe(0.02, 0.0, 360.0, ""));
    s.advance_by(0.01).unwrap();
    let closed = s.snapshot();
    let n_closed = s.particles().len();
    s.set_inlet_flow("feed", 1.7).unwrap();
    s.advance_by(0.05).unwrap();
    let open = s.snapshot();
    s.advance_by(0.05).unwrap();
    let reference = fingerprint(&s);
    let n_open = s.particles().len();
    // Back to the open state: the same run again.
    s.restore(&open).unwrap();
    s.advance_by(0.05).unwrap();
    assert_eq!(
        fingerprint(&s),
        reference,
        "rollback with inflow and outflow"
    );
    // Back to before the inlet opened (the setting is part of the state), then open again.
    s.restore(&closed).unwrap();
    assert_eq!(s.particles().len(), n_closed);
    assert_eq!(s.inlet_flows()[0].mass_flow, 0.0);
    s.set_inlet_flow("feed", 1.7).unwrap();
    s.advance_by(0.05).unwrap();
    assert_eq!(s.snapshot(), open, "a state from before the inlet opened");
    s.advance_by(0.05).unwrap();
    assert_eq!(fingerprint(&s), reference);
    println!(
        "rollback bit for bit: {n_closed} particles before the inlet opened, {n_open} after {} \
         entered and {} left",
        s.inlet_flows()[0].particles,
        s.outlet_flows()[0].particles
    );
    assert!(s.outlet_flows()[0].particles > 0 && n_open != n_closed);
}

#[test]
fn as_an_fmu_the_circuit_sets_the_feed_and_receives_what_drains() {
    let text = pipe(0.02, 1.7, 360.0, "");
    let (fmu, refs) = fmu_and_refs(&text);
    let vr = |name: &str| refs[name];
    unsafe {
        let c = ready(&fmu, 0.0);
        let set = |c, name: &str, x: f64| fmi2SetReal(c, [vr(name)].as_ptr(), 1, [x].as_ptr());
        for (name, x) in [
            ("feed.mdot", f64::NAN),
            ("feed.mdot", -1.0),
            ("feed.mdot", 1e4), // 1,176 m/s through the inlet: past c0 / 2
            ("feed.T", f64::NAN),
            ("feed.T", 0.0),
        ] {
            assert_eq!(set(c, name, x), fmi2Error, "{name} = {x}");
        }
        let get = |c, name: &str| {
            let mut v = [0.0];
            assert_eq!(
                fmi2GetReal(c, [vr(name)].as_ptr(), 1, v.as_mut_ptr()),
                fmi2OK
            );
            v[0]
        };
        let stored0 = get(c, "stored_energy");
        let before = serialized(c);
        let h = 0.02;
        let run = |c| {
            let mut t = 0.0;
            let (mut walls, mut net, mut worst): (f64, f64, f64) = (0.0, 0.0, 0.0);
            for k in 0..10 {
                // The circuit's feed: warmer and slower half way.
                if k == 5 {
                    assert_eq!(set(c, "feed.T", 330.0), fmi2OK);
                    assert_eq!(set(c, "feed.mdot", 1.36), fmi2OK);
                }
                assert_eq!(fmi2DoStep(c, t, h, 1), fmi2OK);
                t += h;
                walls += get(c, "plates.Q") * h;
                net += (get(c, "feed.H") - get(c, "drain.H")) * h;
                let want = if k < 5 { 1.7 } else { 1.36 };
                worst = worst.max((get(c, "feed.mdot_delivered") - want).abs() / want);
            }
            (walls, net, worst, serialized(c))
        };
        let (walls, net, worst, first) = run(c);
        let stored = get(c, "stored_energy") - stored0;
        let residual = (stored - walls - net).abs() / net.abs().max(walls.abs());
        println!(
            "FMU, 10 steps of {h} s: stored {stored:+.6e} J = sum plates.Q h {walls:+.6e} J + sum \
             (feed.H - drain.H) h {net:+.6e} J to {residual:.1e}; drain.T {:.3} K, oil.mass {:.6} \
             kg/m; feed.mdot_delivered within {:.2} % of feed.mdot in every step ({} rows of the \
             inlet a step)",
            get(c, "drain.T"),
            get(c, "oil.mass"),
            100.0 * worst,
            (1.36 * h / ROW * 10.0).round() / 10.0
        );
        assert!(residual < 1e-9, "{residual}");
        assert!(get(c, "drain.T") > 320.0 && get(c, "drain.mdot") > 1.0);
        // Whole particles: a step of 3.2 to 4 rows delivers its rows to one row.
        assert!(worst < 0.34, "{worst}");
        // Rolled back through a serialised state and run again: bit for bit, outputs too.
        let outputs = reals(c);
        assert_eq!(load(c, &before), (fmi2OK, fmi2OK));
        assert_eq!(set(c, "feed.T", 320.0), fmi2OK);
        assert_eq!(set(c, "feed.mdot", 1.7), fmi2OK);
        let again = run(c);
        assert_eq!(again.3, first);
        assert_eq!(reals(c), outputs);
        // fmi2Reset rewinds the changed particle set to the case's own: the run repeats.
        assert_eq!(fmi2Reset(c), fmi2OK);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        assert_eq!(run(c).3, first, "after fmi2Reset");
        fmi2FreeInstance(c);
    }
}

#[test]
fn the_inlet_delivers_its_mass_flow_over_a_step() {
    // A step long enough for 100 rows of the inlet: delivered within 1 % of the input.
    let text = pipe(0.02, 1.7, 320.0, "");
    let (fmu, refs) = fmu_and_refs(&text);
    let vr = |name: &str| refs[name];
    unsafe {
        let c = ready(&fmu, 0.0);
        let h = 0.5; // 100 rows at 0.2 m/s
        assert_eq!(fmi2DoStep(c, 0.0, h, 1), fmi2OK);
        let mut v = [0.0];
        assert_eq!(
            fmi2GetReal(c, [vr("feed.mdot_delivered")].as_ptr(), 1, v.as_mut_ptr()),
            fmi2OK
        );
        let err = (v[0] - 1.7) / 1.7;
        println!(
            "one step of {h} s: feed.mdot_delivered {:.5} kg/s/m for feed.mdot 1.7: {:+.3} %",
            v[0],
            100.0 * err
        );
        assert!(err.abs() < 0.01, "{err}");
        fmi2FreeInstance(c);
    }
}

#[test]
fn bad_inlets_and_outlets_are_case_errors_that_name_the_key() {
    let base = pipe(0.02, 1.7, 320.0, "");
    let cases = [
        (
            "phase = \"oil\"\ncenter",
            "phase = \"water\"\ncenter",
            "inlet[0].phase",
            "unknown phase",
        ),
        (
            "phase = \"oil\"\ncenter",
            "phase = \"plates\"\ncenter",
            "inlet[0].phase",
            "FLUID",
        ),
        (
            "name = \"feed\"",
            "name = \"oil\"",
            "inlet[0].name",
            "phase",
        ),
        (
            "name = \"drain\"",
            "name = \"feed\"",
            "outlet[0].name",
            "already used",
        ),
        (
            "normal = [1.0, 0.0]",
            "normal = [0.0, 0.0]",
            "inlet[0].normal",
            "direction",
        ),
        (
            "width = 0.01",
            "radius = 0.01",
            "inlet[0].radius",
            "segment",
        ),
        ("width = 0.01", "width = 0.0004", "inlet[0]", "narrower"),
        (
            "mass_flow = 1.7",
            "mass_flow = -1.0",
            "inlet[0].mass_flow",
            "kg/s",
        ),
        (
            "mass_flow = 1.7",
            "mass_flow = 50.0",
            "inlet[0].mass_flow",
            "speed of sound",
        ),
        (
            "temperature = 320.0",
            "temperature = -3.0",
            "inlet[0].temperature",
            "K",
        ),
        (
            "center = [0.0, 0.005]",
            "center = [-0.002, 0.005]",
            "inlet[0]",
            "outside the domain",
        ),
        // Into the plates: the buffer overlaps the wall.
        (
            "center = [0.0, 0.005]",
            "center = [0.0, 0.008]",
            "inlet[0]",
            "overlaps a particle of phase \"plates\"",
        ),
        // Over the oil already there.
        (
            "center = [0.0, 0.005]",
            "center = [0.003, 0.005]",
            "inlet[0]",
            "overlaps a particle of phase \"oil\"",
        ),
        // At the domain's edge, feeding outward.
        (
            "center = [0.0, 0.005]",
            "center = [0.0295, 0.005]",
            "inlet[0].normal",
            "feeds out of the domain",
        ),
        (
            "layers = 0",
            "layers = 1",
            "inlet[0].layers",
            "kernel support",
        ),
        (
            "lo = [0.02, 0.0]",
            "lo = [0.02, -0.002]",
            "outlet[0]",
            "overlaps wall \"plates\"",
        ),
        (
            "lo = [0.02, 0.0]\nhi = [0.03, 0.01]",
            "lo = [0.5, 0.0]\nhi = [0.6, 0.01]",
            "outlet[0]",
            "outside the domain",
        ),
        (
            "lo = [0.02, 0.0]",
            "lo = [-0.003, 0.0]",
            "inlet[0]",
            "outlet",
        ),
        (
            "fluid_dynamics = true",
            "fluid_dynamics = false",
            "inlet[0]",
            "fluid_dynamics",
        ),
    ];
    for (from, to, key, says) in cases {
        let text = if from == "layers = 0" {
            base.replace(
                "temperature = 320.0\n[[outlet]]",
                "temperature = 320.0\nlayers = 1\n[[outlet]]",
            )
        } else if from == "fluid_dynamics = true" {
            // Without a moving fluid the fluid keys go too.
            base.replace(from, to)
                .replace("gravity = [0.0, 0.0]\nsound_speed = 2.0\n", "")
        } else {
            let (head, tail) = base.split_once("[[inlet]]").unwrap();
            assert!(tail.contains(from), "{from}");
            format!("{head}[[inlet]]{}", tail.replacen(from, to, 1))
        };
        let err = match Case::from_toml(&text, "case.toml", std::path::Path::new(".")) {
            Err(e) => e.to_string(),
            Ok(case) => Solver::new(case).err().expect(to).to_string(),
        };
        println!("{to}: {err}");
        assert!(
            err.contains(&format!("`{key}`")) && err.contains(says),
            "{to}: {err}"
        );
    }
}

#[test]
fn disk_and_rectangle_inlets_lay_their_patches_on_the_lattice() {
    use sph_thermal::case::{Inlet, Patch};
    let dx = 0.001;
    let normal = [0.0, 0.6, 0.8];
    let mut inlet = Inlet {
        name: "jet".into(),
        phase: 0,
        center: [0.01, 0.02, 0.03],
        normal,
        patch: Patch::Disk { radius: 0.002 },
        mass_flow: 0.0,
        temperature: 300.0,
        layers: 3,
    };
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    // A disk of radius 2 dx on a square lattice with a point at its centre: the 13 points
    // within 2 dx.
    let disk = inlet.slots(dx, 3);
    assert_eq!(disk.len(), 13);
    for s in &disk {
        let d = [0, 1, 2].map(|a| s[a] - inlet.center[a]);
        assert!(dot(d, normal).abs() < 1e-15, "on the plane");
        assert!(dot(d, d).sqrt() <= 0.002 + 1e-15, "inside the disk");
    }
    // Neighbours on the patch are dx apart.
    let nearest = |i: usize| {
        (0..disk.len())
            .filter(|&j| j != i)
            .map(|j| {
                let d = [0, 1, 2].map(|a| disk[i][a] - disk[j][a]);
                dot(d, d).sqrt()
            })
            .fold(f64::INFINITY, f64::min)
    };
    assert!((0..disk.len()).all(|i| (nearest(i) - dx).abs() < 1e-15));
    // A 4 x 2 mm rectangle, its width along x: 4 x 2 slots, lattice area 8 mm^2.
    inlet.patch = Patch::Rectangle {
        width: 0.004,
        height: 0.002,
        width_axis: [1.0, 0.0, 0.0],
    };
    let rect = inlet.slots(dx, 3);
    assert_eq!(rect.len(), 8);
    let xs: Vec<f64> = rect.iter().map(|s| s[0] - 0.01).collect();
    assert!(xs
        .iter()
        .all(|x| (x.abs() - 0.0005).abs() < 1e-15 || (x.abs() - 0.0015).abs() < 1e-15));
    let area = inlet.lattice_area(dx, 3);
    assert!((area - 8e-6).abs() < 1e-18);
}

#[test]
fn the_three_jets_of_the_example_feed_what_they_are_set_to() {
    let case = Case::load(std::path::Path::new("examples/oil_jet_winding.toml")).unwrap();
    let mut s = Solver::new(case).unwrap();
    s.advance_by(0.004).unwrap();
    for f in s.inlet_flows() {
        // 13 slots of (1.5 mm)^2 at 0.023 kg/s: 0.925 m/s, 0.6 rows a millisecond.
        assert!(f.particles > 0 && f.particles % 13 == 0, "{}", f.particles);
    }
    let fed: f64 = s.inlet_flows().iter().map(|f| f.mass).sum();
    println!(
        "oil-jet example, 4 ms: {} particles in through three jets, {:.4} g (set: {:.4} g)",
        s.inlet_flows().iter().map(|f| f.particles).sum::<u64>(),
        1e3 * fed,
        1e3 * 3.0 * 0.023 * 0.004
    );
    assert!((fed - 3.0 * 0.023 * 0.004).abs() < 3.0 * 13.0 * 850.0 * 0.0015f64.powi(3));
}

#[test]
fn inflow_past_the_particle_limit_stops_the_run_by_name() {
    // No outlet: the inflow accumulates until the limit is passed.
    let src = pipe(0.02, 1.7, 320.0, "[limits]\nmax_particles = 560\n").replace(
        "[[outlet]]\nname = \"drain\"\nlo = [0.02, 0.0]\nhi = [0.03, 0.01]\n",
        "",
    );
    let mut s = solver(&src);
    let err = s.advance_by(0.1).unwrap_err().to_string();
    println!("{err}");
    assert!(err.contains("past limits.max_particles = 560"), "{err}");
}

#[test]
fn a_fluid_an_outlet_drains_has_no_temperature_and_the_run_goes_on() {
    // A 4 mm column of water falls under gravity into a drain below it.
    let src = "[simulation]\ndimension = 2\ndx = 0.001\nend_time = 0.06\nenergy_transport = true\n\
               fluid_dynamics = true\ngravity = [0.0, -9.81]\nsound_speed = 5.0\nnegative_pressure = false\n\
               [output]\nmonitor_interval = 0.01\n\
               [domain]\nlo = [-0.003, -0.003]\nhi = [0.013, 0.02]\n\
               [[phase]]\nname = \"water\"\ntype = \"FLUID\"\nrho_0 = 1000.0\ntemp_0 = 300.0\nheat_cap = 4180.0\nheat_cond = 0.6\ndyn_visc = 0.001\n\
               [[phase]]\nname = \"tank\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 300.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
               [[region]]\nphase = \"water\"\nshape = \"box\"\nlo = [0.0, 0.012]\nhi = [0.01, 0.016]\n\
               [[region]]\nphase = \"tank\"\nshape = \"box\"\nlo = [-0.003, -0.003]\nhi = [0.013, 0.02]\nshell = 3\n\
               [[outlet]]\nname = \"drain\"\nlo = [0.0, 0.0]\nhi = [0.01, 0.004]\n";
    let dir = tempfile::tempdir().unwrap();
    let case_path = dir.path().join("drain.toml");
    std::fs::write(&case_path, src).unwrap();
    let case = Case::load(&case_path).unwrap();
    let mut s = Solver::new(case).unwrap();
    let m0 = s.phase_mass(0);
    let summary = sph_thermal::run::run(&mut s, &dir.path().join("out"), |_| {}).unwrap();
    let water = &summary.final_monitors.fluids[0];
    println!(
        "drained tank: {} water particles left after {} steps, {:.4} kg/m through the drain",
        water.particles,
        summary.steps,
        s.outlet_flows()[0].mass
    );
    assert_eq!(water.particles, 0);
    assert!(
        (s.outlet_flows()[0].mass - m0).abs() < 1e-15,
        "all of it left"
    );
    let csv = std::fs::read_to_string(dir.path().join("out/monitors.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let last: Vec<&str> = csv.lines().last().unwrap().split(',').collect();
    let col = header.iter().position(|c| *c == "water.T_mean").unwrap();
    assert_eq!(
        last[col], "",
        "a drained fluid's temperature is an empty cell"
    );
}

#[test]
fn edited_states_with_open_boundaries_are_refused_and_change_nothing() {
    let mut s = solver(&pipe(0.02, 1.7, 320.0, ""));
    s.advance_by(0.02).unwrap();
    let good = s.snapshot();
    let before = fingerprint(&s);
    let mut edits: Vec<(&str, sph_thermal::solver::Snapshot)> = Vec::new();
    let mut e = good.clone();
    e.inlets[0].mass_flow = 1e5;
    edits.push(("speed of sound", e));
    let mut e = good.clone();
    e.inlets[0].mass = f64::NAN;
    edits.push(("an inlet at", e));
    let mut e = good.clone();
    let k = e.kinematics.as_mut().unwrap();
    k.id[1] = k.id[0];
    edits.push(("repeated", e));
    let mut e = good.clone();
    let k = e.kinematics.as_mut().unwrap();
    let wall = k.phase.iter().position(|&p| p == 1).unwrap();
    k.phase[wall] = 0;
    edits.push(("wall particles of another case", e));
    let mut e = good.clone();
    let k = e.kinematics.as_mut().unwrap();
    let fluid = k.phase.iter().position(|&p| p == 0).unwrap();
    k.buffer[fluid] = 7;
    edits.push(("buffer 7", e));
    let mut e = good.clone();
    let k = e.kinematics.as_mut().unwrap();
    k.next_id = 3;
    edits.push(("next id", e));
    let mut e = good.clone();
    e.kinematics.as_mut().unwrap().mass.pop();
    edits.push(("per-particle arrays", e));
    for (says, edited) in edits {
        let err = s.restore(&edited).unwrap_err().to_string();
        println!("{says}: {err}");
        assert!(err.contains(says), "{err}");
        assert_eq!(fingerprint(&s), before, "a refused state changes nothing");
    }
    s.restore(&good).unwrap();
}

#[test]
fn a_run_with_inflow_is_the_same_on_one_thread_and_on_two() {
    // The 3D example (18,189 particles at the start: its passes run in parallel chunks).
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let case = Case::load(std::path::Path::new("examples/oil_jet_winding.toml")).unwrap();
            let mut s = Solver::new(case).unwrap();
            s.advance_by(0.004).unwrap();
            let fed: u64 = s.inlet_flows().iter().map(|f| f.particles).sum();
            (fingerprint(&s), fed, s.particles().len())
        })
    };
    let (one, fed, n) = run(1);
    assert!(fed > 0 && n > 4096);
    assert_eq!(run(2).0, one, "bit for bit across thread counts");
}

#[test]
fn a_feed_too_fast_set_before_initialisation_is_refused_and_a_good_one_then_runs() {
    let text = pipe(0.02, 1.7, 320.0, "");
    let (fmu, refs) = fmu_and_refs(&text);
    let vr = |name: &str| refs[name];
    unsafe {
        let c = common::fmi::instantiate(&fmu);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        let mdot = [vr("feed.mdot")];
        // Known from the case alone: refused at once, nothing changed.
        assert_eq!(fmi2SetReal(c, mdot.as_ptr(), 1, [1e4].as_ptr()), fmi2Error);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        let mut v = [0.0];
        assert_eq!(fmi2GetReal(c, mdot.as_ptr(), 1, v.as_mut_ptr()), fmi2OK);
        assert_eq!(v[0], 1.7, "the start value stands");
        assert_eq!(fmi2SetReal(c, mdot.as_ptr(), 1, [0.85].as_ptr()), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        assert_eq!(fmi2DoStep(c, 0.0, 0.01, 1), fmi2OK);
        fmi2FreeInstance(c);
    }
}
