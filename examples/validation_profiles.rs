//! Runs the bundled slab and composite-slab examples and writes their temperature profiles
//! next to the closed forms (physics.md §2.1 and §2.6) as CSV, for `scripts/plot_validation.py`.
//!
//!     cargo run --release --example validation_profiles -- OUT_DIR

use std::error::Error;
use std::io::Write;
use std::path::{Path, PathBuf};

use sph_thermal::analytic;
use sph_thermal::{Case, Solver};

/// Mean temperature of the particles of `phases` per x column, sorted by x.
fn profile(s: &Solver, phases: &[&str]) -> Vec<(f64, f64)> {
    let p = s.particles();
    let ids: Vec<u16> = phases
        .iter()
        .map(|n| s.case().phase_index(n).expect("phase exists") as u16)
        .collect();
    let mut cols: Vec<(f64, f64, usize)> = Vec::new();
    for i in (0..p.len()).filter(|&i| ids.contains(&p.phase[i])) {
        match cols.iter_mut().find(|c| (c.0 - p.x[i]).abs() < 1e-12) {
            Some(c) => {
                c.1 += p.temp[i];
                c.2 += 1;
            }
            None => cols.push((p.x[i], p.temp[i], 1)),
        }
    }
    cols.sort_by(|a, b| a.0.total_cmp(&b.0));
    cols.into_iter().map(|c| (c.0, c.1 / c.2 as f64)).collect()
}

fn main() -> Result<(), Box<dyn Error>> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "docs/data".into()),
    );
    std::fs::create_dir_all(&out)?;
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");

    // Slab: water between steel walls at 350 and 300 K.
    let case = Case::load(&examples.join("slab.toml"))?;
    let water = &case.phases[case.phase_index("water").unwrap()];
    let alpha = water.heat_cond / (water.rho_0 * water.heat_cap);
    let (t0, t1, t2, l) = (water.temp_0, 350.0, 300.0, 0.05);
    let tau = l * l / alpha;
    let mut s = Solver::new(case)?;
    let mut f = std::fs::File::create(out.join("slab.csv"))?;
    writeln!(f, "t,x,T_sph,T_exact")?;
    let mut worst: f64 = 0.0;
    for frac in [0.02, 0.1, 0.3] {
        s.advance_to(frac * tau)?;
        for (x, t) in profile(&s, &["water"]) {
            let e = analytic::slab(x, s.time(), l, alpha, t0, t1, t2);
            worst = worst.max((t - e).abs() / (t1 - t2));
            writeln!(f, "{},{x},{t},{e}", s.time())?;
        }
    }
    println!("slab: largest error {:.3}% of |T1 - T2|", 100.0 * worst);

    // Composite slab at steady state.
    let case = Case::load(&examples.join("composite_slab.toml"))?;
    let end = case.simulation.end_time;
    let (k1, k2) = (1.0, 20.0);
    let mut s = Solver::new(case)?;
    s.advance_to(end)?;
    let mut f = std::fs::File::create(out.join("composite_slab.csv"))?;
    writeln!(f, "x,T_sph,T_exact")?;
    let mut worst: f64 = 0.0;
    for (x, t) in profile(&s, &["ceramic", "steel"]) {
        let e = analytic::composite_profile(x, k1, 0.02, 400.0, k2, 0.02, 300.0);
        worst = worst.max((t - e).abs() / 100.0);
        writeln!(f, "{x},{t},{e}")?;
    }
    println!(
        "composite slab: largest error {:.3}% of |T1 - T2|; exact interface temperature {:.3} K",
        100.0 * worst,
        analytic::composite_interface(k1, 0.02, 400.0, k2, 0.02, 300.0)
    );
    println!("wrote {}/slab.csv and composite_slab.csv", out.display());
    Ok(())
}
