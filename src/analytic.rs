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
    fn interfaces() {
        assert!((composite_interface(1.0, 1.0, 400.0, 1.0, 1.0, 300.0) - 350.0).abs() < 1e-12);
        assert!((contact_temperature(1.0, 400.0, 3.0, 300.0) - 325.0).abs() < 1e-12);
    }
}
