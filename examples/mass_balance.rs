//! Mass in against mass out at steady state over many flow-through times: a 2D channel
//! (10 mm high, 20 mm long, oil at 0.2 m/s, Re 34, Mach 0.1) fed by an inlet and drained by
//! an outlet box, at 10 or 20 particles across.
//!
//!     cargo run --release --example mass_balance -- [--across 10] [--throughs 100]
//!
//! After two flow-through times of settling, prints per tenth of the run the mass fed, the
//! mass drained and the inventory, and at the end `|in - out| / in` over the whole span and
//! the inventory's drift.

use sph_thermal::{Case, Solver};

fn case(across: usize) -> String {
    let dx = 0.01 / across as f64;
    format!(
        "[simulation]\ndimension = 2\ndx = {dx}\nend_time = 1000.0\nenergy_transport = false\n\
         fluid_dynamics = true\ngravity = [0.0, 0.0]\nsound_speed = 2.0\n\
         [domain]\nlo = [-0.004, -0.004]\nhi = [0.03, 0.014]\n\
         [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 320.0\nheat_cap = 2000.0\nheat_cond = 10.0\ndyn_visc = 0.05\n\
         [[phase]]\nname = \"plates\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 320.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
         [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.02, 0.01]\n\
         [[region]]\nphase = \"plates\"\nshape = \"box\"\nlo = [-0.004, -0.004]\nhi = [0.03, 0.0]\n\
         [[region]]\nphase = \"plates\"\nshape = \"box\"\nlo = [-0.004, 0.01]\nhi = [0.03, 0.014]\n\
         [[inlet]]\nname = \"feed\"\nphase = \"oil\"\ncenter = [0.0, 0.005]\nnormal = [1.0, 0.0]\nwidth = 0.01\nmass_flow = 1.7\ntemperature = 320.0\n\
         [[outlet]]\nname = \"drain\"\nlo = [0.02, 0.0]\nhi = [0.03, 0.01]\n"
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let across: usize = arg("--across").map_or(10, |v| v.parse().expect("--across: a count"));
    let throughs: f64 = arg("--throughs").map_or(100.0, |v| v.parse().expect("--throughs"));
    let case = Case::from_toml(&case(across), "<channel>", std::path::Path::new(".")).unwrap();
    let mut s = Solver::new(case).unwrap();
    let oil = s.case().phase_index("oil").unwrap();
    // Flow-through time: the 20 mm channel at 0.2 m/s.
    let tau = 0.02 / 0.2;
    let start = std::time::Instant::now();
    s.advance_by(2.0 * tau).unwrap();
    let (i0, o0, m0) = (
        s.inlet_flows()[0].mass,
        s.outlet_flows()[0].mass,
        s.phase_mass(oil),
    );
    let rho = |s: &Solver| {
        let p = s.particles();
        let (mut sum, mut n) = (0.0, 0);
        for i in 0..p.len() {
            if p.phase[i] as usize == oil && p.buffer[i] == 0 {
                sum += p.rho[i];
                n += 1;
            }
        }
        (sum / n as f64 / 850.0, n)
    };
    println!("{across} across, {throughs} flow-through times after 2 of settling");
    println!("| t [s] | fed [kg/m] | drained [kg/m] | (in - out) / in | inventory change / inventory | mean rho / rho_0 | particles |");
    println!("|---|---|---|---|---|---|---|");
    let tenths = 10;
    for k in 1..=tenths {
        s.advance_by(throughs * tau / tenths as f64).unwrap();
        let (fi, fo) = (s.inlet_flows()[0].mass - i0, s.outlet_flows()[0].mass - o0);
        let (r, n) = rho(&s);
        println!(
            "| {:.2} | {fi:.6e} | {fo:.6e} | {:+.4} % | {:+.4} % | {r:.5} | {n} |",
            s.time(),
            100.0 * (fi - fo) / fi,
            100.0 * (s.phase_mass(oil) - m0) / m0,
        );
        let _ = k;
    }
    println!(
        "wall time {:.1} s, {} steps",
        start.elapsed().as_secs_f64(),
        s.steps()
    );
}
