//! Thermal acceleration (physics.md §7): the flow runs `h / S` of its own time per physical
//! step, evolving walls carry `cp / S`, and the fluid's bulk energy is put back on its
//! physical path. Time, rates and energies stay physical; the budget closes to round-off in
//! physical time; states restore bit for bit; the run does not depend on the thread count.

mod common;

use sph_thermal::{Case, Solver};

/// Oil (k 10) fed along a 2D channel from an inlet at x = 0 to an outlet box over its last
/// 10 mm, over a copper winding plate (evolving, heated by `Q_in`, its outer face a Robin
/// interface) and under a steel housing held at 330 K, through a cooler band at 300 K.
fn channel(accel: f64) -> String {
    format!(
        "[simulation]\ndimension = 2\ndx = 0.001\nend_time = 100.0\nenergy_transport = true\n\
         fluid_dynamics = true\ngravity = [0.0, 0.0]\nsound_speed = 2.0\n\
         thermal_acceleration = {accel:?}\n\
         [domain]\nlo = [-0.004, -0.004]\nhi = [0.03, 0.014]\n\
         [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 320.0\nheat_cap = 2000.0\nheat_cond = 10.0\ndyn_visc = 0.05\n\
         [[phase]]\nname = \"winding\"\ntype = \"WALL\"\nevolve_temp = true\nrobin = true\nrho_0 = 8960.0\ntemp_0 = 370.0\nheat_cap = 385.0\nheat_cond = 400.0\n\
         [[phase]]\nname = \"housing\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 330.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
         [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.02, 0.01]\n\
         [[region]]\nphase = \"winding\"\nshape = \"box\"\nlo = [-0.004, -0.004]\nhi = [0.03, 0.0]\n\
         [[region]]\nphase = \"housing\"\nshape = \"box\"\nlo = [-0.004, 0.01]\nhi = [0.03, 0.014]\n\
         [[inlet]]\nname = \"feed\"\nphase = \"oil\"\ncenter = [0.0, 0.005]\nnormal = [1.0, 0.0]\nwidth = 0.01\nmass_flow = 1.7\ntemperature = 320.0\n\
         [[outlet]]\nname = \"drain\"\nlo = [0.02, 0.0]\nhi = [0.03, 0.01]\n\
         [[temperature_region]]\nname = \"cooler\"\nphase = \"oil\"\nshape = \"box\"\nlo = [0.008, 0.0]\nhi = [0.01, 0.01]\ntemperature = 300.0\n"
    )
}

fn solver(text: &str) -> Solver {
    let case = Case::from_toml(text, "<channel>", std::path::Path::new(".")).unwrap();
    let mut s = Solver::new(case).unwrap();
    s.set_heat_source("winding", 200.0).unwrap();
    s.set_external("winding", 300.0, 2.0).unwrap();
    s
}

/// `(stored change, inflows, largest term)` since `stored0`, in physical time `t` since the
/// start [J]: the copper losses `Q_in t`, the held housing's heat out, the Robin face, inlets
/// less outlets and the cooler.
fn budget(s: &Solver, stored0: f64, q_in: f64) -> (f64, f64, f64) {
    let m = s.monitors();
    let housing = m.walls.iter().find(|w| w.name == "housing").unwrap().energy;
    let robin: f64 = s.external_energies().iter().sum();
    let inlets: f64 = s.inlet_flows().iter().map(|f| f.energy).sum();
    let outlets: f64 = s.outlet_flows().iter().map(|f| f.energy).sum();
    let holds: f64 = s.hold_energies().iter().sum();
    let copper = q_in * s.elapsed();
    let terms = [copper, housing, robin, inlets, outlets, holds];
    let scale = terms.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    (
        m.stored_energy - stored0,
        copper + housing + robin + inlets - outlets + holds,
        scale,
    )
}

#[test]
fn the_budget_closes_to_round_off_in_physical_time() {
    for accel in [1.0, 20.0, 300.0] {
        let mut s = solver(&channel(accel));
        let stored0 = s.monitors().stored_energy;
        s.advance_by(0.2 * accel.sqrt()).unwrap();
        // The circuit changes the feed half way.
        s.set_inlet_temperature("feed", 340.0).unwrap();
        s.set_inlet_flow("feed", 1.2).unwrap();
        s.advance_by(0.2 * accel.sqrt()).unwrap();
        let (stored, flows, scale) = budget(&s, stored0, 200.0);
        let residual = (stored - flows).abs() / scale;
        println!(
            "S = {accel}: {:.3} s physical, {:.4} s of flow, {} steps, {} in, {} out: stored \
             {stored:+.6e} J (bulk debt {:+.3e} J) = inflows {flows:+.6e} J; residual {residual:.1e} \
             of the largest term",
            s.elapsed(),
            s.flow_elapsed(),
            s.steps(),
            s.inlet_flows()[0].particles,
            s.outlet_flows()[0].particles,
            s.bulk_debt(),
        );
        assert!(
            s.outlet_flows()[0].particles > 20,
            "the flow has to reach the outlet"
        );
        assert!((s.flow_elapsed() * accel - s.elapsed()).abs() < 1e-12 * s.elapsed());
        // Sums over ~1e3 particles and steps: 1e-10 is round-off, a missed S is order 1.
        assert!(residual < 1e-10, "S = {accel}: residual {residual:e}");
    }
}

#[test]
fn an_accelerated_winding_changes_at_its_physical_rate() {
    // The copper's change over a physical span is its losses less the heat it gave (E), in
    // physical time, while the flow covered only span / S of its own.
    for accel in [1.0, 100.0] {
        let mut s = solver(&channel(accel));
        s.set_external("winding", 300.0, 0.0).unwrap();
        let c: f64 = {
            let p = s.particles();
            let w = s.case().phase_index("winding").unwrap() as u16;
            (0..p.len())
                .filter(|&i| p.phase[i] == w)
                .map(|i| p.capacity(i))
                .sum()
        };
        let mean = |s: &Solver| {
            s.monitors()
                .walls
                .iter()
                .find(|w| w.name == "winding")
                .unwrap()
                .t_mean
        };
        let (t0, e0) = (mean(&s), wall_energy(&s, "winding"));
        let span = 0.002 * accel;
        s.advance_by(span).unwrap();
        // What the copper held: losses in less what it gave the oil (E), physically.
        // The flow covered span / S of its own time.
        assert!((s.flow_elapsed() - span / accel).abs() < 1e-12 * span);
        let gained = c * (mean(&s) - t0);
        let expected = 200.0 * span - (wall_energy(&s, "winding") - e0);
        println!(
            "S = {accel}: over {span} s the winding gained {gained:.6e} J = losses less heat out \
             {expected:.6e} J"
        );
        assert!(
            (gained - expected).abs() < 1e-9 * (200.0 * span),
            "S = {accel}"
        );
        // The oil (320 K) cools the copper (370 K) by more than its losses: both terms count.
        let out = wall_energy(&s, "winding") - e0;
        assert!(out > 200.0 * span && gained < 0.0, "{out} {gained}");
    }
}

#[test]
fn the_mass_that_fills_the_model_counts_once_and_what_flows_through_s_times() {
    // The channel starts empty: the feed fills it before anything drains. That filling is the
    // inventory's change and counts once in physical time; what then flows through (fed and
    // drained alike) counts S times. So the physical mass in less out is the inventory's
    // change at every S (a circuit's sump keeps its mass), the drain's physical rate at
    // steady state is the feed's, and the fill's enthalpy is not multiplied into the oil.
    let empty = |accel: f64| {
        channel(accel).replace(
            "[[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.02, 0.01]\n",
            "",
        )
    };
    for accel in [1.0, 50.0] {
        let mut s = solver(&empty(accel));
        s.set_external("winding", 300.0, 0.0).unwrap();
        let oil = s.case().phase_index("oil").unwrap();
        let stored0 = s.monitors().stored_energy;
        let m0 = s.phase_mass(oil);
        let (mut filled, mut fed_at_first_drain) = (false, 0.0);
        let mut history = Vec::new();
        // 0.3 s of flow in 30 calls: the fill takes the first ~0.12 s.
        for _ in 0..30 {
            s.advance_by(0.01 * accel).unwrap();
            let (fed, drained) = (s.inlet_flows()[0].mass, s.outlet_flows()[0].mass);
            if !filled && drained > 0.0 {
                filled = true;
                fed_at_first_drain = fed;
            }
            history.push((s.elapsed(), fed, drained));
            // Mass in less out is the inventory's change, in physical time, at every call.
            let dm = s.phase_mass(oil) - m0;
            assert!(
                (fed - drained - dm).abs() < 1e-12 * fed,
                "S = {accel}: in {fed} - out {drained} against the inventory's change {dm}"
            );
        }
        assert!(filled, "S = {accel}: the oil has to reach the drain");
        // Until the first drain, the feed filled the channel: the flow's own mass, once.
        let flow_fed = 1.7 * s.flow_elapsed();
        // The drain's physical rate over the last third (the channel full): the feed's.
        let (t1, _, d1) = history[19];
        let (t2, _, d2) = history[29];
        let drain_rate = (d2 - d1) / (t2 - t1);
        let temps = s.particles().temp.iter().zip(&s.particles().phase);
        let (lo, hi) = temps
            .filter(|(_, &ph)| ph as usize == oil)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (&t, _)| {
                (lo.min(t), hi.max(t))
            });
        let (stored, flows, scale) = budget(&s, stored0, 200.0);
        let residual = (stored - flows).abs() / scale;
        println!(
            "S = {accel}: fed {fed_at_first_drain:.4e} kg before the first drain (the flow fed \
             {flow_fed:.4e} kg in all), {:.4e} kg in and {:.4e} kg out in {:.2} s physical; drain \
             {drain_rate:.4} kg/s/m over the last third against 1.7 fed; oil between {lo:.3} and \
             {hi:.3} K; budget residual {residual:.1e}",
            s.inlet_flows()[0].mass,
            s.outlet_flows()[0].mass,
            s.elapsed()
        );
        assert!(
            fed_at_first_drain < flow_fed,
            "S = {accel}: the fill counted more than once"
        );
        assert!(
            (drain_rate - 1.7).abs() < 0.1 * 1.7,
            "S = {accel}: drain {drain_rate} kg/s/m at steady state against 1.7 fed"
        );
        // The oil stays between what cools it (the cooler band, 300 K) and what heats it
        // (the copper, from 370 K): the fill's enthalpy is not multiplied into it.
        assert!(
            lo > 299.0 && hi < 371.0,
            "S = {accel}: oil between {lo} and {hi} K"
        );
        assert!(residual < 1e-10, "S = {accel}: residual {residual:e}");
    }
}

fn wall_energy(s: &Solver, name: &str) -> f64 {
    s.monitors()
        .walls
        .iter()
        .find(|w| w.name == name)
        .unwrap()
        .energy
}

/// Every evolving field of the particles and the totals, bit for bit.
fn fingerprint(s: &Solver) -> Vec<u64> {
    let p = s.particles();
    let mut v: Vec<u64> = p.id.iter().map(|&i| i as u64).collect();
    for f in [&p.x, &p.y, &p.vx, &p.vy, &p.rho, &p.temp] {
        v.extend(f.iter().map(|x| x.to_bits()));
    }
    let m = s.monitors();
    v.extend(m.walls.iter().map(|w| w.energy.to_bits()));
    v.push(m.stored_energy.to_bits());
    v.push(s.bulk_debt().to_bits());
    v.push(s.flow_elapsed().to_bits());
    v
}

#[test]
fn accelerated_states_restore_bit_for_bit_and_threads_do_not_matter() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut s = solver(&channel(50.0));
            s.advance_by(0.1).unwrap();
            let state = s.snapshot();
            s.advance_by(0.1).unwrap();
            let first = fingerprint(&s);
            s.restore(&state).unwrap();
            s.advance_by(0.1).unwrap();
            assert_eq!(fingerprint(&s), first, "rollback with thermal acceleration");
            assert!(s.bulk_debt() != 0.0, "the bulk correction must be in play");
            first
        })
    };
    assert_eq!(run(1), run(2), "bit for bit across thread counts");
}

#[test]
fn a_film_at_a_large_acceleration_stays_stable_and_between_its_walls() {
    // A 3-spacing oil film between the copper and the housing relaxes to its walls within a
    // few ms: paid out at once, the bulk correction (S = 1000) would amplify it step by step.
    let text = "[simulation]\ndimension = 2\ndx = 0.001\nend_time = 100.0\nenergy_transport = true\n\
         fluid_dynamics = true\ngravity = [0.0, 0.0]\nsound_speed = 1.0\nthermal_acceleration = 1000.0\n\
         [domain]\nlo = [0.0, -0.004]\nhi = [0.02, 0.007]\nperiodic = [true, false]\n\
         [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 320.0\nheat_cap = 2000.0\nheat_cond = 0.5\ndyn_visc = 0.05\n\
         [[phase]]\nname = \"winding\"\ntype = \"WALL\"\nevolve_temp = true\nrho_0 = 8960.0\ntemp_0 = 370.0\nheat_cap = 385.0\nheat_cond = 400.0\n\
         [[phase]]\nname = \"housing\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 330.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
         [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.02, 0.003]\n\
         [[region]]\nphase = \"winding\"\nshape = \"box\"\nlo = [0.0, -0.004]\nhi = [0.02, 0.0]\n\
         [[region]]\nphase = \"housing\"\nshape = \"box\"\nlo = [0.0, 0.003]\nhi = [0.02, 0.007]\n";
    let mut s = common::solver(text);
    let stored0 = s.monitors().stored_energy;
    let mut last = f64::INFINITY;
    for _ in 0..20 {
        s.advance_by(1.0).unwrap();
        let m = s.monitors();
        let oil = &m.fluids[0];
        let winding = m.walls.iter().find(|w| w.name == "winding").unwrap();
        // No overshoot: the oil (from 320 K) stays within its start and the walls' range.
        assert!(
            oil.t_min > 320.0 - 1e-6 && oil.t_max < 370.0 + 1e-6,
            "the film left its range: {} .. {} K",
            oil.t_min,
            oil.t_max
        );
        // The copper cools toward the housing monotonically.
        assert!(
            winding.t_mean <= last + 1e-9,
            "{} after {last}",
            winding.t_mean
        );
        last = winding.t_mean;
    }
    let m = s.monitors();
    // After 20 s (tens of the film's accelerated relaxation times) it lies between its walls.
    assert!(
        m.fluids[0].t_min > 330.0 && m.fluids[0].t_max < last,
        "{:?}",
        m.fluids[0]
    );
    let housing = m.walls.iter().find(|w| w.name == "housing").unwrap().energy;
    let residual = (m.stored_energy - stored0 - housing).abs() / housing.abs();
    println!(
        "film at S = 1000 over 20 s: winding at {last:.4} K, oil {:.4} K, bulk debt {:+.3e} J, \
         budget residual {residual:.1e}",
        m.fluids[0].t_mean,
        s.bulk_debt()
    );
    assert!(last < 369.0, "the copper has to cool over 20 s: {last}");
    // Round-off of the running sums over 20 s of steps: 7.4e-11 with cells of a third of the
    // radius, 1.25e-10 with halves (the neighbours' order changes the rounding); a missed S
    // would be of order 1.
    assert!(residual < 1e-9, "{residual}");
}

#[test]
fn thermal_acceleration_is_refused_by_name_where_it_cannot_act() {
    let bad = |text: &str, says: &str| {
        let err = Case::from_toml(text, "<case>", std::path::Path::new("."))
            .err()
            .unwrap_or_else(|| panic!("accepted:\n{text}"))
            .to_string();
        assert!(
            err.contains("simulation.thermal_acceleration") && err.contains(says),
            "{err}"
        );
    };
    bad(&channel(0.5), "0.5");
    bad(&channel(1e5), "100000");
    bad(&channel(f64::NAN).replace("NaN", "nan"), "");
    // A case at rest has no acoustic step to bridge.
    bad(
        &common::Slab::default()
            .toml()
            .replace("[domain]", "thermal_acceleration = 10.0\n[domain]"),
        "fluid_dynamics",
    );
    bad(
        &channel(10.0).replace("energy_transport = true", "energy_transport = false"),
        "energy_transport",
    );
}

#[test]
fn as_an_fmu_the_parameter_sets_s_and_the_outputs_stay_physical() {
    use common::fmi::{fmu_of, instantiate, serialized};
    use sph_thermal::fmi2::exports::*;
    use sph_thermal::fmi2::types::fmi2Status::*;
    use sph_thermal::fmi2::variables::variables;
    let text = channel(1.0);
    let case = Case::from_toml(&text, "<channel>", std::path::Path::new(".")).unwrap();
    let refs: std::collections::HashMap<String, u32> = variables(&case)
        .into_iter()
        .map(|v| (v.name, v.vr))
        .collect();
    let vr = |name: &str| refs[name];
    // The parameter comes last: every other value reference is as it was.
    assert_eq!(vr("thermal_acceleration") as usize, refs.len() - 1);
    let fmu = fmu_of(&text);
    unsafe {
        let set = |c, name: &str, x: f64| fmi2SetReal(c, [vr(name)].as_ptr(), 1, [x].as_ptr());
        let get = |c, name: &str| {
            let mut v = [0.0];
            assert_eq!(
                fmi2GetReal(c, [vr(name)].as_ptr(), 1, v.as_mut_ptr()),
                fmi2OK
            );
            v[0]
        };
        // One run per S over the same physical time: the drain's mass flow is the flow's.
        let run = |accel: f64| {
            let c = instantiate(&fmu);
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
            for bad in [0.5, f64::NAN, 2e4] {
                assert_eq!(set(c, "thermal_acceleration", bad), fmi2Error, "{bad}");
            }
            assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
            assert_eq!(get(c, "thermal_acceleration"), 1.0, "the case's value");
            // Settable in initialisation mode (the solver is rebuilt with it).
            assert_eq!(set(c, "thermal_acceleration", accel), fmi2OK);
            assert_eq!(set(c, "winding.Q_in", 200.0), fmi2OK);
            assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
            assert_eq!(get(c, "thermal_acceleration"), accel);
            // Fixed once initialised.
            assert_eq!(set(c, "thermal_acceleration", 2.0), fmi2Error);
            let stored0 = get(c, "stored_energy");
            let (h, mut t, mut inflows, mut mdot) = (0.01 * accel, 0.0, 0.0, 0.0);
            for _ in 0..12 {
                assert_eq!(fmi2DoStep(c, t, h, 1), fmi2OK);
                t += h;
                inflows += (200.0 + get(c, "housing.Q") + get(c, "cooler.Q") + get(c, "feed.H")
                    - get(c, "drain.H"))
                    * h;
                mdot = get(c, "drain.mdot");
            }
            let stored = get(c, "stored_energy") - stored0;
            let residual = (stored - inflows).abs() / (200.0 * t);
            let state = serialized(c);
            fmi2FreeInstance(c);
            assert!(!state.is_empty());
            (residual, mdot, t)
        };
        let (r1, m1, _) = run(1.0);
        let (r20, m20, t20) = run(20.0);
        println!(
            "FMU: budget from the outputs to {r1:.1e} (S = 1) and {r20:.1e} (S = 20, {t20} s \
             physical); drain.mdot {m1:.4} and {m20:.4} kg/s/m"
        );
        assert!(r1 < 1e-9 && r20 < 1e-9, "{r1} {r20}");
        // The drain carries what the feed brings (1.7 kg/s/m) in both: a rate of the flow.
        assert!(
            (m20 - 1.7).abs() < 0.35 && (m1 - 1.7).abs() < 0.35,
            "{m1} {m20}"
        );
    }
}

#[test]
fn a_probe_run_measures_the_walls_conductance_within_the_bound() {
    // The bound takes the whole boundary wetted at k_h / dx (the first fluid layer at the bulk
    // temperature); the flow passes less: the probe's conductance is below it, its tau_s and
    // quasi-steady limit above, and the probe's G is what the wall gives over its excess.
    let mut s = solver(&channel(20.0));
    s.set_external("winding", 300.0, 0.0).unwrap();
    let bound = s.time_scales().unwrap();
    let ts = s.probe_time_scales(0.05).unwrap();
    let (b, p) = (&bound.solids[0], &ts.solids[0]);
    println!(
        "winding: bound G {:.4e} W/K (tau_s {:.4e} s, S <= {:.2}); probe over 0.05 s of flow: G \
         {:.4e} W/K (tau_s {:.4e} s, S <= {:.2})",
        b.conductance, b.tau, bound.max_acceleration, p.conductance, p.tau, ts.max_acceleration
    );
    assert!(p.probed && !b.probed);
    assert!(p.conductance > 0.0 && p.conductance < b.conductance);
    assert!(p.tau > b.tau && ts.max_acceleration >= bound.max_acceleration);
    // The probe advanced the case by 0.05 s of the flow's time.
    assert!((s.flow_elapsed() - 0.05).abs() < 1e-12);
    // A case at rest has no flow to probe.
    let mut rest = Solver::new(
        Case::from_toml(
            "[simulation]\ndimension = 2\ndx = 0.001\nend_time = 1.0\nenergy_transport = true\n\
             [domain]\nlo = [0.0, 0.0]\nhi = [0.01, 0.01]\n\
             [[phase]]\nname = \"a\"\ntype = \"WALL\"\nevolve_temp = true\nrho_0 = 1.0\ntemp_0 = 300.0\nheat_cap = 1.0\nheat_cond = 1.0\n\
             [[region]]\nphase = \"a\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.01, 0.01]\n",
            "<rest>",
            std::path::Path::new("."),
        )
        .unwrap(),
    )
    .unwrap();
    assert!(rest.probe_time_scales(0.05).is_err());
}
