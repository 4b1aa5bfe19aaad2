//! Closed-form solutions of the heat equation (physics.md §2) that the solver is validated
//! against; public so users can check their own setups the same way.

use std::f64::consts::PI;

/// §2.1: slab `0..l` between `t1` (x = 0) and `t2` (x = l), uniform initial `t0`.
pub fn slab(x: f64, t: f64, l: f64, alpha: f64, t0: f64, t1: f64, t2: f64) -> f64 {
    let mut s = t1 + (t2 - t1) * x / l;
    for n in 1..100_000 {
        let nf = n as f64;
        let decay = (-nf * nf * PI * PI * alpha * t / (l * l)).exp();
        if decay < 1e-17 {
            break;
        }
        let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
        s += 2.0 / (nf * PI) * ((t0 - t1) - sign * (t0 - t2)) * (nf * PI * x / l).sin() * decay;
    }
    s
}

/// §2.2: `theta = (T - Tw)/(T0 - Tw)` in an `l x l` square with all walls at `Tw`.
pub fn square_theta(x: f64, y: f64, t: f64, l: f64, alpha: f64) -> f64 {
    let mut s = 0.0;
    for m in (1..400).step_by(2) {
        for n in (1..400).step_by(2) {
            let (mf, nf) = (m as f64, n as f64);
            let decay = (-(mf * mf + nf * nf) * PI * PI * alpha * t / (l * l)).exp();
            if decay < 1e-16 {
                continue;
            }
            s += 16.0 / (mf * nf * PI * PI)
                * (mf * PI * x / l).sin()
                * (nf * PI * y / l).sin()
                * decay;
        }
    }
    s
}

/// §2.5: interface temperature of two semi-infinite bodies in contact, `e = sqrt(k rho cp)`.
pub fn contact_temperature(e1: f64, t1: f64, e2: f64, t2: f64) -> f64 {
    (e1 * t1 + e2 * t2) / (e1 + e2)
}

/// §2.6: steady interface temperature of a composite slab.
pub fn composite_interface(k1: f64, l1: f64, t1: f64, k2: f64, l2: f64, t2: f64) -> f64 {
    (k1 * t1 / l1 + k2 * t2 / l2) / (k1 / l1 + k2 / l2)
}

/// Steady temperature of the composite slab at `x` (layer 1 on `0..l1`, layer 2 on `l1..l1+l2`).
pub fn composite_profile(x: f64, k1: f64, l1: f64, t1: f64, k2: f64, l2: f64, t2: f64) -> f64 {
    let ti = composite_interface(k1, l1, t1, k2, l2, t2);
    if x <= l1 {
        t1 + (ti - t1) * x / l1
    } else {
        ti + (t2 - ti) * (x - l1) / l2
    }
}

/// Positive roots of `f`, one in each bracket `[lo, hi]` of `brackets`, by bisection.
fn bisect_roots(brackets: &[(f64, f64)], f: impl Fn(f64) -> f64) -> Vec<f64> {
    brackets
        .iter()
        .map(|&(mut a, mut b)| {
            let fa = f(a);
            for _ in 0..100 {
                let m = 0.5 * (a + b);
                if (f(m) > 0.0) == (fa > 0.0) {
                    a = m;
                } else {
                    b = m;
                }
            }
            0.5 * (a + b)
        })
        .collect()
}

/// Mean temperature of a slab of half-thickness L with both faces cooled through a Robin
/// condition (`-k dT/dn = h (T - T_ext)`, `Bi = h L / k`), as a fraction of its initial
/// excess over `T_ext`, at `Fo = alpha t / L^2`: `sum C_n sin(l_n) / l_n exp(-l_n^2 Fo)`,
/// `C_n = 4 sin l_n / (2 l_n + sin 2 l_n)`, `l_n tan l_n = Bi`.
pub fn robin_slab_mean(bi: f64, fo: f64) -> f64 {
    let eps = 1e-12;
    let brackets: Vec<(f64, f64)> = (0..200)
        .map(|k| (k as f64 * PI + eps, (k as f64 + 0.5) * PI - eps))
        .collect();
    bisect_roots(&brackets, |l| l * l.sin() - bi * l.cos())
        .iter()
        .map(|&l| 4.0 * l.sin() / (2.0 * l + (2.0 * l).sin()) * l.sin() / l * (-l * l * fo).exp())
        .sum()
}

/// Bessel function `J_n(x)` from `1/pi int_0^pi cos(n t - x sin t) dt` (the trapezoid rule
/// on this periodic integrand converges exponentially; 400 points hold to 1e-15 for x up to
/// about 150).
pub fn bessel_j(n: i32, x: f64) -> f64 {
    let m = 400;
    let h = PI / m as f64;
    let f = |t: f64| (n as f64 * t - x * t.sin()).cos();
    ((1..m).map(|k| f(k as f64 * h)).sum::<f64>() + 0.5 * (f(0.0) + f(PI))) * h / PI
}

/// The first `n` positive roots of `l J1(l) = Bi J0(l)` (a cylinder's Robin eigenvalues),
/// bracketed on a scan of step 0.05 (consecutive roots lie about pi apart).
pub fn robin_cylinder_roots(bi: f64, n: usize) -> Vec<f64> {
    let f = |l: f64| l * bessel_j(1, l) - bi * bessel_j(0, l);
    let mut brackets = Vec::with_capacity(n);
    let (mut a, mut fa) = (1e-9, f(1e-9));
    while brackets.len() < n {
        let b = a + 0.05;
        let fb = f(b);
        if (fa > 0.0) != (fb > 0.0) {
            brackets.push((a, b));
        }
        (a, fa) = (b, fb);
    }
    bisect_roots(&brackets, f)
}

/// Mean temperature of an infinite cylinder of radius R cooled through a Robin face
/// (`Bi = h R / k`), as a fraction of its initial excess, at `Fo = alpha t / R^2`, from its
/// eigenvalues `roots` ([`robin_cylinder_roots`]): `sum 4 Bi^2 / (l^2 (l^2 + Bi^2))
/// exp(-l^2 Fo)`.
pub fn robin_cylinder_mean(bi: f64, roots: &[f64], fo: f64) -> f64 {
    roots
        .iter()
        .map(|&l| 4.0 * bi * bi / (l * l * (l * l + bi * bi)) * (-l * l * fo).exp())
        .sum()
}

/// A sphere of radius R whose surface is held at the wall's temperature from `Fo = alpha t /
/// R^2 = 0`: its mean excess, `6/pi^2 sum exp(-n^2 pi^2 Fo) / n^2`, and the excess at `x = r /
/// R`, `sum 2 (-1)^(n+1) sin(n pi x) / (n pi x) exp(-n^2 pi^2 Fo)`, as fractions of the initial
/// excess.
pub fn held_sphere(fo: f64, x: f64) -> (f64, f64) {
    let (mut mean, mut at) = (0.0, 0.0);
    for n in 1..400 {
        let nf = n as f64;
        let e = (-nf * nf * PI * PI * fo).exp();
        mean += 6.0 / (PI * PI) * e / (nf * nf);
        let s = if x < 1e-9 {
            1.0
        } else {
            (nf * PI * x).sin() / (nf * PI * x)
        };
        at += 2.0 * if n % 2 == 1 { 1.0 } else { -1.0 } * s * e;
    }
    (mean, at)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slab_limits() {
        // t = 0: the initial temperature inside; t -> infinity: the linear profile.
        assert!((slab(0.3, 1e-9, 1.0, 1.0, 300.0, 400.0, 350.0) - 300.0).abs() < 1e-3);
        assert!((slab(0.3, 100.0, 1.0, 1.0, 300.0, 400.0, 350.0) - 385.0).abs() < 1e-9);
    }

    #[test]
    fn square_centre_at_start_is_one() {
        assert!((square_theta(0.5, 0.5, 1e-6, 1.0, 1.0) - 1.0).abs() < 1e-2);
    }

    #[test]
    fn robin_series_start_whole_and_match_tabulated_eigenvalues() {
        // Bessel values (Abramowitz & Stegun 9.1): J1(1), and the first zero of J0.
        assert!((bessel_j(1, 1.0) - 0.440_050_585_744_933_5).abs() < 1e-14);
        assert!(bessel_j(0, 2.404_825_557_695_773).abs() < 1e-14);
        // First eigenvalues at Bi = 1 (Incropera tables 5.1, 5.3): slab 0.8603, cylinder 1.2558.
        let c = robin_cylinder_roots(1.0, 40);
        assert!((c[0] - 1.2558).abs() < 1e-4, "{}", c[0]);
        // At Fo = 0 the means are the whole initial excess (the 200 slab terms leave a tail of
        // about 2 Bi^2 / (3 pi l^3), 9e-6 at Bi = 100; at Fo >= 0.01 it is gone); the slab's
        // first term at Bi = 1.
        for bi in [0.1, 1.0, 10.0, 100.0] {
            assert!((robin_slab_mean(bi, 0.0) - 1.0).abs() < 2e-5, "{bi}");
            let roots = robin_cylinder_roots(bi, 40);
            assert!(
                (robin_cylinder_mean(bi, &roots, 0.0) - 1.0).abs() < 2e-3,
                "{bi}"
            );
        }
        let l: f64 = 0.8603;
        let first = 4.0 * l.sin() / (2.0 * l + (2.0 * l).sin()) * l.sin() / l * (-l * l).exp();
        assert!((robin_slab_mean(1.0, 1.0) - first).abs() < 1e-3);
        // The held sphere at Fo = 0 (the centre's series converges slowly there: later).
        let (mean, centre) = held_sphere(0.01, 0.0);
        assert!((held_sphere(1e-6, 0.5).0 - 1.0).abs() < 5e-3);
        assert!(mean < 1.0 && (centre - 1.0).abs() < 1e-6, "{mean} {centre}");
    }

    #[test]
    fn interfaces() {
        assert!((composite_interface(1.0, 1.0, 400.0, 1.0, 1.0, 300.0) - 350.0).abs() < 1e-12);
        assert!((contact_temperature(1.0, 400.0, 3.0, 300.0) - 325.0).abs() < 1e-12);
    }
}
