//! Smoothing kernels, as types with `w` and `dw_dr`. Both have support `2h`.

use std::f64::consts::PI;

use crate::case::KernelKind;

pub trait Kernel: Send + Sync {
    /// Radius beyond which the kernel is zero [m].
    fn support(&self) -> f64;
    /// W(r).
    fn w(&self, r: f64) -> f64;
    /// dW/dr (negative for r > 0: the kernels decrease radially).
    fn dw_dr(&self, r: f64) -> f64;
    /// (dW/dr) / r, the factor that turns `r_ij` into `grad_i W_ij`; finite at r = 0.
    fn dw_dr_over_r(&self, r: f64) -> f64;
    /// (dW/dr) / r as `(numerator, denominator)`, for a pair term that divides anyway and
    /// can share one division (the vectorised passes, where a division is the dearest
    /// operation). The denominator is positive for r > 0; at r = 0 it may be zero.
    #[inline]
    fn dw_dr_over_r_parts(&self, r: f64) -> (f64, f64) {
        (self.dw_dr_over_r(r), 1.0)
    }
}

/// Wendland C2: `W = sigma (1 - q/2)^4 (2q + 1)`, `q = r/h`, support `2h`.
#[derive(Debug, Clone, Copy)]
pub struct WendlandC2 {
    h: f64,
    sigma: f64,
    inv_h: f64,
    /// 5 sigma / h^2: dW/dr = -5 sigma q (1 - q/2)^3 / h = -(5 sigma / h^2) r (1 - q/2)^3.
    grad: f64,
}

impl WendlandC2 {
    pub fn new(h: f64, dim: usize) -> Self {
        let sigma = match dim {
            2 => 7.0 / (4.0 * PI * h * h),
            _ => 21.0 / (16.0 * PI * h * h * h),
        };
        WendlandC2 {
            h,
            sigma,
            inv_h: 1.0 / h,
            grad: 5.0 * sigma / (h * h),
        }
    }
}

impl Kernel for WendlandC2 {
    #[inline]
    fn support(&self) -> f64 {
        2.0 * self.h
    }

    #[inline]
    fn w(&self, r: f64) -> f64 {
        let q = r / self.h;
        if q >= 2.0 {
            return 0.0;
        }
        let a = 1.0 - 0.5 * q;
        self.sigma * a * a * a * a * (2.0 * q + 1.0)
    }

    #[inline]
    fn dw_dr(&self, r: f64) -> f64 {
        r * self.dw_dr_over_r(r)
    }

    #[inline]
    fn dw_dr_over_r(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let a = 1.0 - 0.5 * q;
        -self.grad * a * a * a
    }
}

/// Monaghan's cubic B-spline, support `2h`.
#[derive(Debug, Clone, Copy)]
pub struct CubicSpline {
    h: f64,
    sigma: f64,
    inv_h: f64,
    /// sigma / h^2: dW/dr / r = (sigma / h^2) (-3 + 9 q / 4) for q < 1 and
    /// -(3 sigma / 4 h^2) (2 - q)^2 / q for 1 <= q < 2 (one division a pair, not four).
    grad: f64,
}

impl CubicSpline {
    pub fn new(h: f64, dim: usize) -> Self {
        let sigma = match dim {
            2 => 10.0 / (7.0 * PI * h * h),
            _ => 1.0 / (PI * h * h * h),
        };
        CubicSpline {
            h,
            sigma,
            inv_h: 1.0 / h,
            grad: sigma / (h * h),
        }
    }
}

impl Kernel for CubicSpline {
    #[inline]
    fn support(&self) -> f64 {
        2.0 * self.h
    }

    #[inline]
    fn w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q < 1.0 {
            self.sigma * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
        } else if q < 2.0 {
            self.sigma * 0.25 * (2.0 - q).powi(3)
        } else {
            0.0
        }
    }

    #[inline]
    fn dw_dr(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        let dq = if q < 1.0 {
            -3.0 * q + 2.25 * q * q
        } else if q < 2.0 {
            -0.75 * (2.0 - q).powi(2)
        } else {
            0.0
        };
        self.sigma * dq * self.inv_h
    }

    #[inline]
    fn dw_dr_over_r(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        // Both branches computed and one selected: the inner/outer split is data-dependent
        // (about a quarter of the pairs inside q = 1), a branch the predictor misses often.
        // Finite at r = 0 (coincident particles): the inner form is selected there.
        let inner = -3.0 + 2.25 * q;
        let t = 2.0 - q;
        let outer = -0.75 * t * t / q;
        let g = if q < 1.0 { inner } else { outer };
        if q < 2.0 {
            self.grad * g
        } else {
            0.0
        }
    }

    #[inline]
    fn dw_dr_over_r_parts(&self, r: f64) -> (f64, f64) {
        // The outer form's division by q moved to the denominator (the inner one times q).
        let q = r * self.inv_h;
        let t = 2.0 - q;
        let n = if q < 1.0 {
            (-3.0 + 2.25 * q) * q
        } else {
            -0.75 * t * t
        };
        (if q < 2.0 { self.grad * n } else { 0.0 }, q)
    }
}

/// One of the kernels, chosen per case. An enum rather than a trait object: the pair loops
/// are generic over [`Kernel`], so with this type they inline the kernel (one well-predicted
/// branch) instead of calling through a vtable for every pair.
#[derive(Debug, Clone, Copy)]
pub enum AnyKernel {
    WendlandC2(WendlandC2),
    CubicSpline(CubicSpline),
}

macro_rules! dispatch {
    ($self:ident, $k:ident => $e:expr) => {
        match $self {
            AnyKernel::WendlandC2($k) => $e,
            AnyKernel::CubicSpline($k) => $e,
        }
    };
}

/// Evaluates `$e` with `$k` bound to the concrete kernel inside the [`AnyKernel`] `$any`: a
/// pass generic over [`Kernel`] is then compiled once per kernel, with the kernel's constants
/// hoisted and no match on the variant for every pair.
macro_rules! with_kernel {
    ($any:expr, $k:ident => $e:expr) => {
        match $any {
            $crate::kernel::AnyKernel::WendlandC2($k) => $e,
            $crate::kernel::AnyKernel::CubicSpline($k) => $e,
        }
    };
}
pub(crate) use with_kernel;

impl Kernel for AnyKernel {
    #[inline]
    fn support(&self) -> f64 {
        dispatch!(self, k => k.support())
    }

    #[inline]
    fn w(&self, r: f64) -> f64 {
        dispatch!(self, k => k.w(r))
    }

    #[inline]
    fn dw_dr(&self, r: f64) -> f64 {
        dispatch!(self, k => k.dw_dr(r))
    }

    #[inline]
    fn dw_dr_over_r(&self, r: f64) -> f64 {
        dispatch!(self, k => k.dw_dr_over_r(r))
    }

    #[inline]
    fn dw_dr_over_r_parts(&self, r: f64) -> (f64, f64) {
        dispatch!(self, k => k.dw_dr_over_r_parts(r))
    }
}

/// The kernel a case asks for.
pub fn make(kind: KernelKind, h: f64, dim: usize) -> AnyKernel {
    match kind {
        KernelKind::WendlandC2 => AnyKernel::WendlandC2(WendlandC2::new(h, dim)),
        KernelKind::CubicSpline => AnyKernel::CubicSpline(CubicSpline::new(h, dim)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integral of W over its support by the midpoint rule on a fine lattice.
    fn integral(k: &dyn Kernel, dim: usize) -> f64 {
        let n = 200;
        let s = k.support();
        let d = 2.0 * s / n as f64;
        let mut sum = 0.0;
        for i in 0..n {
            for j in 0..n {
                let x = -s + (i as f64 + 0.5) * d;
                let y = -s + (j as f64 + 0.5) * d;
                if dim == 2 {
                    sum += k.w((x * x + y * y).sqrt()) * d * d;
                } else {
                    for l in 0..n {
                        let z = -s + (l as f64 + 0.5) * d;
                        sum += k.w((x * x + y * y + z * z).sqrt()) * d * d * d;
                    }
                }
            }
        }
        sum
    }

    #[test]
    fn kernels_are_normalised() {
        for dim in [2, 3] {
            for k in [
                make(KernelKind::WendlandC2, 0.1, dim),
                make(KernelKind::CubicSpline, 0.1, dim),
            ] {
                let i = integral(&k, dim);
                // Midpoint rule on 200^d cells: error well below 1e-3.
                assert!((i - 1.0).abs() < 1e-3, "dim {dim}: integral {i}");
            }
        }
    }

    #[test]
    fn derivative_matches_finite_difference() {
        for k in [
            make(KernelKind::WendlandC2, 0.3, 3),
            make(KernelKind::CubicSpline, 0.3, 2),
        ] {
            for r in [0.05, 0.2, 0.31, 0.45, 0.59] {
                let e = 1e-6;
                let fd = (k.w(r + e) - k.w(r - e)) / (2.0 * e);
                assert!((fd - k.dw_dr(r)).abs() < 1e-6 * k.dw_dr(0.2).abs(), "r {r}");
                assert!(k.dw_dr(r) < 0.0);
                let over = k.dw_dr(r) / r;
                assert!(
                    (k.dw_dr_over_r(r) - over).abs() < 1e-12 * over.abs(),
                    "r {r}"
                );
            }
            // Finite at r = 0, where coincident particles would meet it.
            assert!(k.dw_dr_over_r(0.0).is_finite() && k.dw_dr_over_r(0.0) < 0.0);
            assert_eq!(k.w(0.6), 0.0);
            assert_eq!(k.dw_dr(0.61), 0.0);
        }
    }
}
