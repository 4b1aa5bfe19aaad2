//! The boundary convergence cases (issue 23): a Robin slab, a Robin cylinder and a sphere
//! inside a held skin, each measured against its series solution. Shared by
//! `examples/wall_convergence.rs` (the tables) and `tests/robin.rs` (the bars).
#![allow(dead_code)]

use std::f64::consts::PI;

use sph_thermal::analytic::{
    held_sphere, robin_cylinder_mean, robin_cylinder_roots, robin_slab_mean,
};
use sph_thermal::{Case, Solver};

const K: f64 = 1.0;
const RHO: f64 = 1000.0;
const CP: f64 = 1000.0;
const ALPHA: f64 = K / (RHO * CP);
const T0: f64 = 400.0;
const TX: f64 = 300.0;

fn phase(name: &str, kind: &str, t: f64, extra: &str) -> String {
    format!(
        "[[phase]]\nname = \"{name}\"\ntype = \"{kind}\"\nrho_0 = {RHO}\ntemp_0 = {t}\n\
         heat_cap = {CP}\nheat_cond = {K}\n{extra}"
    )
}

/// Mass-weighted mean temperature of phase `pi`.
fn mean(s: &Solver, pi: usize) -> f64 {
    let p = s.particles();
    let (mut m, mut mt) = (0.0, 0.0);
    for i in 0..p.len() {
        if p.phase[i] as usize == pi {
            m += p.mass[i];
            mt += p.mass[i] * p.temp[i];
        }
    }
    mt / m
}

/// Runs `s` through the Fourier numbers `fos` (time `fo * scale`) and returns the largest
/// `|f(s, fo)|` on the way.
fn worst(s: &mut Solver, fos: &[f64], scale: f64, f: impl Fn(&Solver, f64) -> f64) -> f64 {
    let mut w: f64 = 0.0;
    for &fo in fos {
        s.advance_to(fo * scale).unwrap();
        w = w.max(f(s, fo).abs());
    }
    w
}

fn samples(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| lo * (hi / lo).powf(k as f64 / (n - 1) as f64))
        .collect()
}

/// Observed orders between successive halvings of the spacing.
pub fn order(e: &[f64]) -> String {
    e.windows(2)
        .map(|w| format!("{:.2}", (w[0] / w[1]).log2()))
        .collect::<Vec<_>>()
        .join(" → ")
}

/// Robin slab, both faces at `Bi`, `across` spacings over its half-thickness: the largest
/// `|mean - series|` over Fo = 0.1 ... 1, in % of the swing.
pub fn robin_slab(bi: f64, across: usize) -> f64 {
    let l = 0.01;
    let dx = l / across as f64;
    let ly = 8.0 * dx;
    let src = format!(
        "[simulation]\ndimension = 2\ndx = {dx}\nend_time = {}\nenergy_transport = true\n\
         [domain]\nlo = [0.0, 0.0]\nhi = [{}, {ly}]\nperiodic = [false, true]\n{}\
         [[region]]\nphase = \"slab\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [{}, {ly}]\n",
        1.01 * l * l / ALPHA,
        2.0 * l,
        phase("slab", "WALL", T0, "evolve_temp = true\nrobin = true\n"),
        2.0 * l
    );
    let mut s =
        Solver::new(Case::from_toml(&src, "<robin slab>", std::path::Path::new(".")).unwrap())
            .unwrap();
    // Both faces, each ly long (per metre of depth).
    let h = bi * K / l;
    s.set_external("slab", TX, h * 2.0 * ly).unwrap();
    worst(&mut s, &samples(0.1, 1.0, 12), l * l / ALPHA, |s, fo| {
        100.0 * ((mean(s, 0) - TX) / (T0 - TX) - robin_slab_mean(bi, fo))
    })
}

/// A sphere of `across` spacings in radius inside a held skin of three layers: the largest
/// deviations of its mean and of its centre over Fo = 0.05 ... 0.2 (% of the initial
/// difference), and the particle count.
pub fn held_sphere_case(across: usize) -> (f64, f64, usize) {
    let r = 0.1;
    let dx = r / across as f64;
    let c = 0.5 * r + 4.0 * dx + r;
    let hi = 2.0 * c;
    let src = format!(
        "[simulation]\ndimension = 3\ndx = {dx}\nend_time = {}\nenergy_transport = true\n\
         [domain]\nlo = [0.0, 0.0, 0.0]\nhi = [{hi}, {hi}, {hi}]\n{}{}\
         [[region]]\nphase = \"core\"\nshape = \"sphere\"\ncenter = [{c}, {c}, {c}]\nradius = {r}\n\
         [[region]]\nphase = \"skin\"\nshape = \"sphere\"\ncenter = [{c}, {c}, {c}]\nradius = {}\nshell = 3\n",
        0.21 * r * r / ALPHA,
        phase("core", "FLUID", T0, ""),
        phase("skin", "WALL", TX, ""),
        r + 3.0 * dx
    );
    let mut s =
        Solver::new(Case::from_toml(&src, "<held sphere>", std::path::Path::new(".")).unwrap())
            .unwrap();
    let p = s.particles();
    let centre = (0..p.len())
        .filter(|&i| p.phase[i] == 0)
        .min_by(|&a, &b| {
            let d = |i: usize| (p.x[i] - c).powi(2) + (p.y[i] - c).powi(2) + (p.z[i] - c).powi(2);
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    let id = p.id[centre];
    let n = p.len();
    let fos = samples(0.05, 0.2, 8);
    let (mut wm, mut wc): (f64, f64) = (0.0, 0.0);
    for &fo in &fos {
        s.advance_to(fo * r * r / ALPHA).unwrap();
        let p = s.particles();
        let i = (0..p.len()).find(|&i| p.id[i] == id).unwrap();
        let x = ((p.x[i] - c).powi(2) + (p.y[i] - c).powi(2) + (p.z[i] - c).powi(2)).sqrt() / r;
        let (em, ec) = held_sphere(fo, x);
        wm = wm.max((100.0 * ((mean(&s, 0) - TX) / (T0 - TX) - em)).abs());
        wc = wc.max((100.0 * ((p.temp[i] - TX) / (T0 - TX) - ec)).abs());
    }
    (wm, wc, n)
}

/// A disk (an infinite cylinder) of `across` spacings in radius cooled through its Robin face
/// at Bi = 10: the largest `|mean - series|` over Fo = 0.05 ... 0.5, in % of the swing.
pub fn robin_cylinder(across: usize) -> f64 {
    let bi = 10.0;
    let r = 0.01;
    let dx = r / across as f64;
    let c = r + 2.0 * dx;
    let src = format!(
        "[simulation]\ndimension = 2\ndx = {dx}\nend_time = {}\nenergy_transport = true\n\
         [domain]\nlo = [0.0, 0.0]\nhi = [{}, {}]\n{}\
         [[region]]\nphase = \"rod\"\nshape = \"cylinder\"\ncenter = [{c}, {c}]\nradius = {r}\n",
        0.51 * r * r / ALPHA,
        2.0 * c,
        2.0 * c,
        phase("rod", "WALL", T0, "evolve_temp = true\nrobin = true\n"),
    );
    let mut s =
        Solver::new(Case::from_toml(&src, "<robin cylinder>", std::path::Path::new(".")).unwrap())
            .unwrap();
    let h = bi * K / r;
    s.set_external("rod", TX, h * 2.0 * PI * r).unwrap();
    let roots = robin_cylinder_roots(bi, 40);
    worst(&mut s, &samples(0.05, 0.5, 10), r * r / ALPHA, |s, fo| {
        100.0 * ((mean(s, 0) - TX) / (T0 - TX) - robin_cylinder_mean(bi, &roots, fo))
    })
}
