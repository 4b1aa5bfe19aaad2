//! Slab between two fixed walls against the Fourier series (physics.md §2.1), its steady
//! wall heat flow against Fourier's law, and the 3D slab.

mod common;
use common::*;

/// Errors at t / (L^2/alpha) = 0.02, 0.1, 0.3 (early steep profile to near steady).
fn slab_errors(slab: &Slab) -> Vec<f64> {
    let tau = slab.l * slab.l / slab.alpha();
    let mut s = solver(&slab.toml());
    [0.02, 0.1, 0.3]
        .iter()
        .map(|f| {
            s.advance_to(f * tau).unwrap();
            slab.max_error(&s) / (slab.t1 - slab.t2).abs()
        })
        .collect()
}

#[test]
fn slab_matches_fourier_series_and_converges() {
    let mut results = Vec::new();
    for nx in [25, 50, 100] {
        let slab = Slab {
            nx,
            ..Default::default()
        };
        let e = slab_errors(&slab);
        println!(
            "slab 2D nx = {nx}: max error / |T1 - T2| at t = 0.02, 0.1, 0.3 L^2/alpha: {e:.5?}"
        );
        results.push(e);
    }
    // Default resolution (nx = 50): below 1 % of |T1 - T2| at every time (the bar;
    // with the held surface where the geometry is, 0.05 % at most).
    for e in &results[1] {
        assert!(*e < 0.01, "nx = 50: {e}");
    }
    // Refinement reduces the error at every time; report the observed order.
    #[allow(clippy::needless_range_loop)]
    for t in 0..3 {
        let o1 = order(results[0][t], results[1][t], 2.0);
        let o2 = order(results[1][t], results[2][t], 2.0);
        println!("time {t}: observed order {o1:.2} (25 -> 50), {o2:.2} (50 -> 100)");
        assert!(results[1][t] < results[0][t] && results[2][t] < results[1][t]);
        // Second order since the held wall's surface sits at the geometry's (1.56-1.92
        // measured; 0.94-0.99 when it sat at the first wall layer).
        assert!(o1 > 1.4 && o2 > 1.4, "order {o1}, {o2} at time {t}");
    }
}

#[test]
fn slab_3d_matches_fourier_series() {
    let slab = Slab {
        dim: 3,
        nx: 30,
        ..Default::default()
    };
    let e = slab_errors(&slab);
    println!("slab 3D nx = 30: {e:.5?}");
    // Coarser than the 2D default (30 instead of 50 particles across), so 1.5 %.
    for x in e {
        assert!(x < 0.015, "{x}");
    }
}

#[test]
fn steady_slab_heat_flow_is_fouriers_law() {
    for dim in [2, 3] {
        let slab = Slab {
            dim,
            nx: if dim == 2 { 50 } else { 25 },
            ..Default::default()
        };
        let mut s = solver(&slab.toml());
        // 3 L^2/alpha: the slowest transient has decayed by exp(-3 pi^2) ~ 1e-13.
        s.advance_to(3.0 * slab.l * slab.l / slab.alpha()).unwrap();
        let m = s.monitors();
        let w = 8.0 * slab.dx();
        let area = if dim == 2 { w } else { w * w };
        let fourier = slab.k * (slab.t1 - slab.t2) / slab.l * area;
        let hot = m.wall("hot").unwrap();
        let cold = m.wall("cold").unwrap();
        println!(
            "{dim}D steady: Q_hot = {:.6}, Q_cold = {:.6}, k dT A / L = {fourier:.6}, A = {:.6e} (true {area:.6e})",
            hot.heat_flow, cold.heat_flow, hot.area
        );
        // The bar: 2 %. Energy in = energy out at steady state.
        assert!((hot.heat_flow / fourier - 1.0).abs() < 0.02);
        assert!((cold.heat_flow / -fourier - 1.0).abs() < 0.02);
        // Wetted area of a flat wall within 2 % of the true area.
        assert!((hot.area / area - 1.0).abs() < 0.02, "area {}", hot.area);
        assert!((cold.area / area - 1.0).abs() < 0.02);
        // q = Q / A, and the steady profile's wall-near fluid is cooler than the hot wall.
        assert!((hot.heat_flux - hot.heat_flow / hot.area).abs() < 1e-9 * hot.heat_flux.abs());
        assert!(hot.t_ref < hot.t_surface && hot.htc > 0.0);
    }
}

#[test]
fn a_sphere_inside_a_held_skin_cools_as_the_series_says() {
    // A curved held surface on a staircase: the depth below it is read from the colour
    // corrected for the face's curvature (the divergence of the face normals). Before the
    // held-face pairs (session 13) the mean was 7.9 % / 3.9 % off at R = 10 / 20 spacings;
    // with flat-face depths 0.77 % / 0.36 %; now 0.21 % / 0.096 %.
    let (m10, c10, _) = common::walls::held_sphere_case(10);
    let (m20, c20, _) = common::walls::held_sphere_case(20);
    println!(
        "held sphere: mean {m10:.3} / {m20:.3} %, centre {c10:.3} / {c20:.3} % at R = 10 / 20 dx"
    );
    assert!(m10 < 0.5 && m20 < 0.5, "mean {m10} {m20}");
    assert!(c20 < 0.2, "centre {c20}");
    // The mean's error changes sign between 10 and 20 spacings (no clean order to assert):
    // each halving must still bring both closer.
    assert!(
        m20 < m10 && c20 < c10,
        "mean {m10} -> {m20}, centre {c10} -> {c20}"
    );
}
