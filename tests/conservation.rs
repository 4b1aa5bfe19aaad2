//! Pair antisymmetry, energy conservation in a closed box, and the wall energy budget.

mod common;
use common::*;
use sph_thermal::particles::Particles;
use sph_thermal::Solver;

fn two_particle_case() -> String {
    format!(
        "[simulation]\ndimension = 2\ndx = 0.01\nend_time = 1.0\nenergy_transport = true\n\
         [domain]\nlo = [0.0, 0.0]\nhi = [1.0, 1.0]\n{}{}{}",
        phase("a", "FLUID", 900.0, 2000.0, 0.15, 350.0, ""),
        phase(
            "b",
            "WALL",
            7800.0,
            460.0,
            40.0,
            300.0,
            "evolve_temp = true"
        ),
        region_box("a", &[0.0, 0.0], &[0.01, 0.01]),
    )
}

#[test]
fn two_particles_exchange_heat_antisymmetrically() {
    let case = case(&two_particle_case());
    let dx: f64 = 0.01;
    let mut parts = Particles {
        dimension: 2,
        ..Default::default()
    };
    // Oil at 350 K next to steel at 300 K, 1.2 dx apart (inside the support 2h = 3 dx).
    parts.push(
        [0.5, 0.5, 0.0],
        0,
        900.0 * dx * dx,
        900.0,
        2000.0,
        0.15,
        350.0,
        true,
    );
    parts.push(
        [0.512, 0.5, 0.0],
        1,
        7800.0 * dx * dx,
        7800.0,
        460.0,
        40.0,
        300.0,
        true,
    );
    let mut s = Solver::with_particles(case, parts);
    s.evaluate();
    let p = s.particles();
    let (hot, cold) = if p.temp[0] > p.temp[1] {
        (0, 1)
    } else {
        (1, 0)
    };
    assert!(p.temp_rate[hot] < 0.0, "the hot particle cools");
    assert!(p.temp_rate[cold] > 0.0, "the cold particle warms");

    // The pair coefficient is the same number seen from either side, bit for bit, so the
    // heat one gains is exactly what the other loses.
    let (nb0, c0, _) = s.conduction().row(0);
    let (nb1, c1, _) = s.conduction().row(1);
    assert_eq!((nb0, nb1), (&[1u32][..], &[0u32][..]));
    assert_eq!(c0[0].to_bits(), c1[0].to_bits());
    let q01 = c0[0] * (p.temp[1] - p.temp[0]);
    let q10 = c1[0] * (p.temp[0] - p.temp[1]);
    assert_eq!(q01, -q10);
    // And it is physics.md's formula: 4 m_i m_j/(rho_i rho_j) k_i k_j/(k_i+k_j) (-F) c.
    let (m0, m1) = (900.0 * dx * dx, 7800.0 * dx * dx);
    let kk = 0.15 * 40.0 / (0.15 + 40.0);
    let r: f64 = 0.012;
    let h = 1.5 * dx;
    let q = r / h;
    let sigma = 7.0 / (4.0 * std::f64::consts::PI * h * h);
    let dwdr = -5.0 * sigma * q * (1.0 - q / 2.0).powi(3) / h;
    let f = r * dwdr / (r * r + 0.01 * h * h);
    let expected = 4.0 * m0 * m1 / (900.0 * 7800.0) * kk * (-f) * s.setup_info().laplacian_scale;
    assert!(
        (c0[0] / expected - 1.0).abs() < 1e-12,
        "{} vs {expected}",
        c0[0]
    );
    // Energy change rates cancel to round-off.
    let e0 = p.capacity(0) * p.temp_rate[0];
    let e1 = p.capacity(1) * p.temp_rate[1];
    assert!((e0 + e1).abs() < 1e-14 * e0.abs(), "{e0} {e1}");
}

/// A closed 2D box: two fluids (different k and cp, different temperatures) inside an
/// evolving steel shell, nothing outside. No heat leaves, so sum m cp T is conserved and the
/// end state is the m cp-weighted mean (physics.md §2.7).
#[test]
fn closed_adiabatic_box_conserves_energy_and_reaches_weighted_mean() {
    let dx = 0.01;
    let toml = format!(
        "[simulation]\ndimension = 2\ndx = {dx}\nend_time = 1.0\nenergy_transport = true\n\
         [domain]\nlo = [0.0, 0.0]\nhi = [0.12, 0.12]\n{}{}{}{}{}{}",
        // Conductivities 0.6, 4 and 10 W/m/K with diffusivities within a factor 2.5, so that
        // 10^4 steps (set by the most diffusive) equilibrate the least diffusive.
        phase("oil", "FLUID", 300.0, 1000.0, 0.6, 350.0, ""),
        phase("water", "FLUID", 1000.0, 2000.0, 4.0, 290.0, ""),
        phase("steel", "WALL", 2000.0, 1000.0, 10.0, 320.0, "evolve_temp = true"),
        "[[region]]\nphase = \"steel\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.12, 0.12]\nshell = 3\n",
        region_box("oil", &[0.03, 0.03], &[0.06, 0.09]),
        region_box("water", &[0.06, 0.03], &[0.09, 0.09]),
    );
    let mut s = solver(&toml);
    let p = s.particles();
    let (mut ct, mut c) = (0.0, 0.0);
    for i in 0..p.len() {
        ct += p.capacity(i) * p.temp[i];
        c += p.capacity(i);
    }
    let mean = ct / c;
    let e0 = s.monitors().thermal_energy;
    let dt = s.dt_max();
    let mut worst: f64 = 0.0;
    for _ in 0..100 {
        for _ in 0..100 {
            s.step(dt);
        }
        let e = s.monitors().thermal_energy;
        worst = worst.max(((e - e0) / e0).abs());
    }
    println!("10^4 steps: largest relative energy drift {worst:.3e}; weighted mean {mean:.9} K");
    assert!(worst < 1e-12, "energy drift {worst}");
    let p = s.particles();
    let (lo, hi) = p
        .temp
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &t| (a.min(t), b.max(t)));
    println!("end state: {lo:.9} .. {hi:.9} K");
    // 10^4 steps are about 7 diffusion times L^2/alpha of the slowest material across the box,
    // so the field is uniform to far below a microkelvin; the value is the weighted mean.
    assert!((lo - mean).abs() < 1e-6 && (hi - mean).abs() < 1e-6);
}

/// With fixed walls the fluid's energy change equals the energy the walls report, to round-off.
#[test]
fn wall_energy_budget_closes() {
    let slab = Slab {
        nx: 30,
        ..Default::default()
    };
    let mut s = solver(&slab.toml());
    let fluid = s.case().phase_index("fluid").unwrap() as u16;
    let fluid_energy = |s: &Solver| {
        let p = s.particles();
        (0..p.len())
            .filter(|&i| p.phase[i] == fluid)
            .map(|i| p.capacity(i) * p.temp[i])
            .sum::<f64>()
    };
    let e0 = fluid_energy(&s);
    s.advance_to(50.0).unwrap();
    let gained = fluid_energy(&s) - e0;
    let m = s.monitors();
    let from_walls = m.wall("hot").unwrap().energy + m.wall("cold").unwrap().energy;
    println!("fluid gained {gained:.9e} J, walls gave {from_walls:.9e} J");
    assert!(gained > 0.0);
    assert!(((gained - from_walls) / gained).abs() < 1e-10);
}
