//! Validation of thermal acceleration (physics.md §7) where S = 1 is affordable: a 2D oil
//! channel fed at 0.2 m/s over a plate 3 mm thick (copper's density and conductivity, a
//! heat capacity of 400 J/kg/K) heated by its losses (200 W per metre) and
//! under a steel housing held at 330 K. The plate's temperature rises toward its steady state
//! with a time constant of about 23 s; the flow settles in a tenth of one (its residence time
//! is 0.115 s). The same physical time is run at each S; the plate's trajectory and heat flows
//! are compared with S = 1. At S = 1000, tau_s / S is a fifth of tau_f: the case built to break.
//!
//!     cargo run --release --example thermal_acceleration -- [--end 80] [--s 1,10,100,1000]
//!         [--spinup 0.3]
//!         [--csv output/thermal_acceleration.csv]
//!
//! Prints, per S: the trajectory's largest deviation from S = 1 as a fraction of the plate's
//! temperature swing, the heat it gave the oil (largest deviation of its running total, and
//! the mean heat flow over the second half), the energy budget's residual, the
//! number of flow steps and the wall time, and `check`'s quasi-steady limit (with its
//! warning where S is past it).

use std::io::Write;
use std::time::Instant;

use sph_thermal::{Case, Solver};

const CASE: &str = "[simulation]\ndimension = 2\ndx = 0.001\nend_time = 1000.0\nenergy_transport = true\n\
fluid_dynamics = true\ngravity = [0.0, 0.0]\nsound_speed = 2.0\n\
thermal_acceleration = S\n\
[domain]\nlo = [-0.004, -0.003]\nhi = [0.03, 0.014]\n\
[[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 320.0\nheat_cap = 2000.0\nheat_cond = 0.5\ndyn_visc = 0.05\n\
[[phase]]\nname = \"plate\"\ntype = \"WALL\"\nevolve_temp = true\nrho_0 = 8960.0\ntemp_0 = 320.0\nheat_cap = 400.0\nheat_cond = 400.0\n\
[[phase]]\nname = \"housing\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 330.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
[[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.02, 0.01]\n\
[[region]]\nphase = \"plate\"\nshape = \"box\"\nlo = [-0.004, -0.003]\nhi = [0.03, 0.0]\n\
[[region]]\nphase = \"housing\"\nshape = \"box\"\nlo = [-0.004, 0.01]\nhi = [0.03, 0.014]\n\
[[inlet]]\nname = \"feed\"\nphase = \"oil\"\ncenter = [0.0, 0.005]\nnormal = [1.0, 0.0]\nwidth = 0.01\nmass_flow = 1.7\ntemperature = 320.0\n\
[[outlet]]\nname = \"drain\"\nlo = [0.02, 0.0]\nhi = [0.03, 0.01]\n";

const LOSSES: f64 = 200.0;

struct Run {
    accel: f64,
    /// (physical time, plate mean temperature, plate heat flow into the oil averaged over the
    /// sample) per sample.
    samples: Vec<(f64, f64, f64)>,
    residual: f64,
    steps: u64,
    wall: f64,
    limit: f64,
    warning: Option<String>,
}

fn run(accel: f64, end: f64, samples: usize, spinup: f64) -> Run {
    let text = CASE.replace(
        "thermal_acceleration = S",
        &format!("thermal_acceleration = {accel:?}"),
    );
    let case = Case::from_toml(&text, "<validation>", std::path::Path::new(".")).unwrap();
    let mut s = Solver::new(case).unwrap();
    let ts = s
        .time_scales()
        .expect("a moving case with the energy equation");
    let start = Instant::now();
    let stop = |e: sph_thermal::SolverError| -> ! {
        eprintln!("S = {accel}: the run stopped: {e}");
        std::process::exit(1)
    };
    // The flow develops from rest over `spinup` of its own time with the losses off (at
    // S = 100 its start-up would otherwise span 10 to 20 s of the plate's physical time:
    // the fluid's own transients are S times longer, a stated limit, not what is compared).
    s.advance_by(spinup * accel).unwrap_or_else(|e| stop(e));
    s.set_heat_source("plate", LOSSES).unwrap();
    let t0 = s.elapsed();
    let stored0 = s.monitors().stored_energy;
    let budget0 = open_terms(&s);
    let plate = |s: &Solver| {
        let m = s.monitors();
        let w = m.walls.iter().find(|w| w.name == "plate").unwrap();
        (w.t_mean, w.energy)
    };
    let mut out = Vec::with_capacity(samples);
    let (start_t, mut e_last) = plate(&s);
    let h = end / samples as f64;
    for k in 1..=samples {
        s.advance_to(s.case().simulation.start_time + t0 + k as f64 * h)
            .unwrap_or_else(|e| stop(e));
        let (t, e) = plate(&s);
        // The plate's rise since the losses came on, from 320 K.
        out.push((s.elapsed() - t0, 320.0 + (t - start_t), (e - e_last) / h));
        e_last = e;
    }
    let m = s.monitors();
    let [housing, inlets, outlets] = {
        let now = open_terms(&s);
        [0, 1, 2].map(|k| now[k] - budget0[k])
    };
    let losses = LOSSES * (s.elapsed() - t0);
    let flows = losses + housing + inlets - outlets;
    let residual = (m.stored_energy - stored0 - flows).abs()
        / [losses, housing.abs(), inlets.abs(), outlets.abs()]
            .iter()
            .fold(0.0f64, |a, b| a.max(*b));
    Run {
        accel,
        samples: out,
        residual,
        steps: s.steps(),
        wall: start.elapsed().as_secs_f64(),
        limit: ts.max_acceleration,
        warning: ts.warning(accel),
    }
}

/// The housing's heat into the model and the inlets' and outlets' enthalpy since the start
/// [J].
fn open_terms(s: &Solver) -> [f64; 3] {
    let m = s.monitors();
    [
        m.walls.iter().find(|w| w.name == "housing").unwrap().energy,
        s.inlet_flows().iter().map(|f| f.energy).sum(),
        s.outlet_flows().iter().map(|f| f.energy).sum(),
    ]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let end: f64 = arg("--end").map_or(80.0, |v| v.parse().expect("--end: seconds"));
    let list: Vec<f64> = arg("--s")
        .unwrap_or_else(|| "1,10,100,1000".into())
        .split(',')
        .map(|v| v.parse().expect("--s: a list of factors"))
        .collect();
    let csv = arg("--csv");
    let spinup: f64 = arg("--spinup").map_or(0.3, |v| v.parse().expect("--spinup: seconds"));
    let samples = 200;
    let runs: Vec<Run> = list.iter().map(|&a| run(a, end, samples, spinup)).collect();
    let base = &runs[0];
    let t0 = 320.0;
    let swing = base.samples.last().unwrap().1 - t0;
    // tau_s from the reference: the time the plate takes to 1 - 1/e of its swing so far.
    let tau = base
        .samples
        .iter()
        .find(|s| s.1 - t0 >= (1.0 - (-1.0f64).exp()) * swing)
        .map_or(f64::NAN, |s| s.0);
    println!(
        "plate swing over {end} s at S = {}: {swing:.4} K (to {:.4} K); 63 % of it at {tau:.2} s",
        base.accel,
        base.samples.last().unwrap().1
    );
    println!(
        "| S | largest |dT| / swing | heat to the oil: largest |dE| / E(end) | last half's mean Q \
         against S = 1 | budget residual | flow steps | wall s | quasi-steady limit |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    // The heat the plate gave the oil since the start, per sample: the instantaneous flows
    // are noisy (at S = 100 a sample holds a hundredth of the flow's time), their integral
    // is what a wall temperature answers to.
    let given = |r: &Run| -> Vec<f64> {
        let h = end / samples as f64;
        r.samples
            .iter()
            .scan(0.0, |e, s| {
                *e += s.2 * h;
                Some(*e)
            })
            .collect()
    };
    let e_base = given(base);
    let e_end = *e_base.last().unwrap();
    let half = |r: &Run| {
        let tail = &r.samples[samples / 2..];
        tail.iter().map(|s| s.2).sum::<f64>() / tail.len() as f64
    };
    let q_base = half(base);
    for r in &runs {
        let dt = r
            .samples
            .iter()
            .zip(&base.samples)
            .map(|(a, b)| (a.1 - b.1).abs())
            .fold(0.0, f64::max)
            / swing;
        let de = given(r)
            .iter()
            .zip(&e_base)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
            / e_end.abs();
        println!(
            "| {} | {:.3} % | {:.3} % | {:+.3} % | {:.1e} | {} | {:.1} | {:.1} |",
            r.accel,
            100.0 * dt,
            100.0 * de,
            100.0 * (half(r) - q_base) / q_base,
            r.residual,
            r.steps,
            r.wall,
            r.limit
        );
        if let Some(w) = &r.warning {
            println!("  warning at S = {}: {w}", r.accel);
        }
    }
    if let Some(path) = csv {
        if let Some(dir) = std::path::Path::new(&path).parent() {
            std::fs::create_dir_all(dir).unwrap();
        }
        let mut f = std::fs::File::create(&path).unwrap();
        write!(f, "time").unwrap();
        for r in &runs {
            write!(f, ",T_S{0},Q_S{0}", r.accel).unwrap();
        }
        writeln!(f).unwrap();
        for k in 0..samples {
            write!(f, "{}", base.samples[k].0).unwrap();
            for r in &runs {
                write!(f, ",{},{}", r.samples[k].1, r.samples[k].2).unwrap();
            }
            writeln!(f).unwrap();
        }
        println!("wrote {path}");
    }
}
