//! Validation against closed forms: composite slab (§2.6), two bodies in contact (§2.5),
//! the square plate (§2.2) and the periodic decay benchmark.

mod common;
use common::*;
use sph_thermal::Solver;
use std::f64::consts::PI;

/// Interface temperature between the particles of phases `a` (left) and `b` (right) of a
/// 1D-like layout along x, from flux continuity across the gap between the two nearest
/// particles: k_a (T_int - T_a) = k_b (T_b - T_int).
fn interface_temperature(s: &Solver, a: &str, b: &str, x_int: f64) -> f64 {
    let p = s.particles();
    let (pa, pb) = (
        s.case().phase_index(a).unwrap() as u16,
        s.case().phase_index(b).unwrap() as u16,
    );
    let mean_at = |phase: u16, x: f64| {
        let v: Vec<f64> = (0..p.len())
            .filter(|&i| p.phase[i] == phase && (p.x[i] - x).abs() < 1e-9)
            .map(|i| p.temp[i])
            .collect();
        assert!(!v.is_empty());
        v.iter().sum::<f64>() / v.len() as f64
    };
    let dx = s.case().simulation.dx;
    let ta = mean_at(pa, x_int - 0.5 * dx);
    let tb = mean_at(pb, x_int + 0.5 * dx);
    let (ka, kb) = (
        s.case().phases[pa as usize].heat_cond,
        s.case().phases[pb as usize].heat_cond,
    );
    (ka * ta + kb * tb) / (ka + kb)
}

/// Two layers `a` on 0..l1 and `b` on l1..l1+l2 along x, y periodic. `walls`: fixed walls at
/// t1 (left) and t2 (right) of conductivity `k_wall`; otherwise the outer ends are free.
#[allow(clippy::too_many_arguments)]
fn layers_case(
    dx: f64,
    l1: f64,
    l2: f64,
    a: (f64, f64, f64, f64),
    b: (f64, f64, f64, f64),
    walls: Option<(f64, f64, f64)>,
    end_time: f64,
) -> String {
    let w = 8.0 * dx;
    let wall = if walls.is_some() { 4.0 * dx } else { 0.0 };
    let l = l1 + l2;
    let mut s = format!(
        "[simulation]\ndimension = 2\ndx = {dx:?}\nend_time = {end_time:?}\nenergy_transport = true\n\
         [domain]\nlo = [{:?}, 0.0]\nhi = [{:?}, {w:?}]\nperiodic = [false, true]\n{}{}{}{}",
        -wall,
        l + wall,
        phase("a", "FLUID", a.0, a.1, a.2, a.3, ""),
        phase("b", "WALL", b.0, b.1, b.2, b.3, "evolve_temp = true"),
        region_box("a", &[0.0, 0.0], &[l1, w]),
        region_box("b", &[l1, 0.0], &[l, w]),
    );
    if let Some((t1, t2, kw)) = walls {
        s += &phase("hot", "WALL", 1000.0, 1000.0, kw, t1, "");
        s += &phase("cold", "WALL", 1000.0, 1000.0, kw, t2, "");
        s += &region_box("hot", &[-wall, 0.0], &[0.0, w]);
        s += &region_box("cold", &[l, 0.0], &[l + wall, w]);
    }
    s
}

#[test]
fn composite_slab_interface_temperature() {
    // k jumps by 20x at the interface; rho cp chosen so both layers have alpha = 1e-6 m^2/s.
    let (k1, k2) = (1.0, 20.0);
    let (t1, t2) = (400.0, 300.0);
    let (l1, l2) = (0.5, 0.5);
    let alpha = 1e-6;
    let exact = (k1 * t1 / l1 + k2 * t2 / l2) / (k1 / l1 + k2 / l2);
    let mut errors = Vec::new();
    for nx in [50, 100] {
        let dx = (l1 + l2) / nx as f64;
        let end = 3.0 * (l1 + l2).powi(2) / alpha; // transients decay as exp(-3 pi^2)
        let toml = layers_case(
            dx,
            l1,
            l2,
            (1000.0, k1 / alpha / 1000.0, k1, 350.0),
            (1000.0, k2 / alpha / 1000.0, k2, 350.0),
            Some((t1, t2, 1000.0 * k2)),
            end,
        );
        let mut s = solver(&toml);
        s.advance_to(end).unwrap();
        let t_int = interface_temperature(&s, "a", "b", l1);
        let err = (t_int - exact).abs() / (t1 - t2);
        println!("composite slab nx = {nx}: T_int = {t_int:.5} K, exact {exact:.5} K, error {:.4}% of dT", 100.0 * err);
        // Steady heat flow through the composite: dT / (L1/k1 + L2/k2) per unit area.
        let q_exact = (t1 - t2) / (l1 / k1 + l2 / k2) * 8.0 * dx;
        let q = s.monitors().wall("hot").unwrap().heat_flow;
        println!("  Q_hot = {q:.6} W, exact {q_exact:.6} W");
        assert!((q / q_exact - 1.0).abs() < 0.02);
        errors.push(err);
    }
    // The bar: within 1 % at the default resolution.
    assert!(errors[0] < 0.01 && errors[1] < 0.01, "{errors:?}");
}

#[test]
fn bodies_in_contact_keep_a_constant_interface_temperature() {
    // Same alpha = 1e-5 m^2/s in both, conductivities 1 and 10: effusivities differ 10x.
    let alpha: f64 = 1e-5;
    let (k1, k2) = (1.0, 10.0);
    let (t1, t2) = (400.0, 300.0);
    let (e1, e2) = (k1 / alpha.sqrt(), k2 / alpha.sqrt());
    let exact = (e1 * t1 + e2 * t2) / (e1 + e2);
    let l = 1.0;
    let dx = 0.01;
    let toml = layers_case(
        dx,
        l,
        l,
        (1000.0, k1 / alpha / 1000.0, k1, t1),
        (1000.0, k2 / alpha / 1000.0, k2, t2),
        None,
        10_000.0,
    );
    let mut s = solver(&toml);
    let mut seen = Vec::new();
    // Up to 4 sqrt(alpha t) = 0.8 L, so both bodies stay semi-infinite.
    for t in [250.0, 1000.0, 2000.0, 4000.0] {
        s.advance_to(t).unwrap();
        let t_int = interface_temperature(&s, "a", "b", l);
        println!("contact t = {t}: T_int = {t_int:.5} K (exact {exact:.5} K)");
        seen.push(t_int);
    }
    for t in &seen {
        assert!((t - exact).abs() < 0.02 * (t1 - t2), "{t} vs {exact}");
    }
    let spread = seen.iter().cloned().fold(f64::MIN, f64::max)
        - seen.iter().cloned().fold(f64::MAX, f64::min);
    println!("spread over time: {spread:.5} K");
    assert!(
        spread < 0.01 * (t1 - t2),
        "interface temperature drifts by {spread} K"
    );
}

#[test]
fn square_plate_cools_like_the_double_series() {
    let (tw, t0) = (300.0, 400.0);
    let l = 1.0;
    let (rho, cp, k) = (1000.0, 1000.0, 1000.0);
    let alpha = k / (rho * cp);
    let mut errs = Vec::new();
    for nx in [20, 40] {
        let dx = l / nx as f64;
        let wall = 4.0 * dx;
        let toml = format!(
            "[simulation]\ndimension = 2\ndx = {dx:?}\nend_time = 1000.0\nenergy_transport = true\n\
             [domain]\nlo = [{lo:?}, {lo:?}]\nhi = [{hi:?}, {hi:?}]\n{}{}\
             [[region]]\nphase = \"wall\"\nshape = \"box\"\nlo = [{lo:?}, {lo:?}]\nhi = [{hi:?}, {hi:?}]\nshell = 4\n{}",
            phase("fluid", "FLUID", rho, cp, k, t0, ""),
            phase("wall", "WALL", 1000.0, 1000.0, 1000.0 * k, tw, ""),
            region_box("fluid", &[0.0, 0.0], &[l, l]),
            lo = -wall,
            hi = l + wall,
        );
        let mut s = solver(&toml);
        let mut worst: f64 = 0.0;
        for f in [0.02, 0.05, 0.1] {
            s.advance_to(f * l * l / alpha).unwrap();
            let p = s.particles();
            let fluid = s.case().phase_index("fluid").unwrap() as u16;
            for i in (0..p.len()).filter(|&i| p.phase[i] == fluid) {
                let theta = (p.temp[i] - tw) / (t0 - tw);
                let ex = square_theta(p.x[i], p.y[i], s.time(), l, alpha);
                worst = worst.max((theta - ex).abs());
            }
        }
        println!("square plate nx = {nx}: max |theta - exact| = {worst:.5}");
        errs.push(worst);
    }
    // First-order wall error: about 2 % at 20 particles across, halving with refinement.
    assert!(errs[1] < 0.015 && errs[1] < errs[0], "{errs:?}");
}

/// The periodic decay benchmark: unit square, both axes periodic, alpha = 1,
/// T = 2 + sin(2 pi x) sin(2 pi y), exact T0 exp(-8 pi^2 t).
pub fn decay_case(nx: usize, end: f64, correction: bool) -> String {
    let dx = 1.0 / nx as f64;
    format!(
        "[simulation]\ndimension = 2\ndx = {dx:?}\nend_time = {end:?}\nenergy_transport = true\n\
         laplacian_correction = {correction}\n\
         [domain]\nlo = [0.0, 0.0]\nhi = [1.0, 1.0]\nperiodic = [true, true]\n{}\
         [[region]]\nphase = \"fluid\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [1.0, 1.0]\n\
         temp_init = \"2 + sin(2*pi*x)*sin(2*pi*y)\"\n",
        phase("fluid", "FLUID", 1.0, 1.0, 1.0, 2.0, "")
    )
}

/// Relative L2 error of the decaying mode, and the diffusivity error it implies.
fn decay_error(nx: usize, end: f64, correction: bool) -> (f64, f64) {
    let mut s = solver(&decay_case(nx, end, correction));
    s.advance_to(end).unwrap();
    let p = s.particles();
    let decay = (-8.0 * PI * PI * end).exp();
    let (mut num, mut den, mut proj, mut norm) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..p.len() {
        let mode = (2.0 * PI * p.x[i]).sin() * (2.0 * PI * p.y[i]).sin();
        let exact = 2.0 + mode * decay;
        num += (p.temp[i] - exact).powi(2);
        den += (mode * decay).powi(2);
        proj += (p.temp[i] - 2.0) * mode;
        norm += mode * mode;
    }
    let amplitude = proj / norm;
    let alpha_eff = -amplitude.ln() / (8.0 * PI * PI * end);
    ((num / den).sqrt(), alpha_eff - 1.0)
}

#[test]
fn periodic_decay_benchmark() {
    let mut corrected = Vec::new();
    for (nx, end) in [(100, 0.005), (200, 0.00125)] {
        for correction in [false, true] {
            let (l2, dalpha) = decay_error(nx, end, correction);
            println!(
                "periodic decay nx = {nx}, t = {end}, laplacian_correction = {correction}: relative L2 error {:.4}%, diffusivity error {:+.4}%",
                100.0 * l2,
                100.0 * dalpha
            );
            if correction {
                corrected.push((l2, dalpha));
            } else {
                // Without the correction the plain operator carries the lattice error of
                // Wendland C2 at h = 1.5 dx with eta = 0.1 h: about -1.5 % in diffusivity,
                // independent of dx (the stall other codes show).
                assert!(dalpha < -0.01 && dalpha > -0.02, "{dalpha}");
            }
        }
    }
    // With it, the diffusivity error is far below the stall and shrinks with dx.
    assert!(corrected[0].1.abs() < 1e-3 && corrected[1].1.abs() < corrected[0].1.abs());
    assert!(corrected[0].0 < 1e-3 && corrected[1].0 < 1e-3);
}
