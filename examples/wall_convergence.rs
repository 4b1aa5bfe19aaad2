//! Where the boundaries' surfaces act (issue: second-order heat flow at held, evolving and
//! Robin boundaries): three cases against their series solutions, each at three resolutions,
//! with the observed order of convergence.
//!
//!     cargo run --release --example wall_convergence -- [robin] [sphere] [cylinder]
//!
//! - **Robin slab** (2D, y periodic): an evolving slab of half-thickness L, both faces Robin
//!   with `h = Bi k / L` to T_ext; at Bi = 0.1, 1, 10, 100 and 10, 20, 40 spacings across L,
//!   the largest deviation of its mean temperature from the series over Fo = 0.1 ... 1, in %
//!   of the swing T_0 - T_ext.
//! - **Held-skin sphere** (3D): a sphere of radius R at rest inside a skin of three layers held
//!   at T_w; at R = 10, 20, 40 spacings, the largest deviation of its mean and of its centre
//!   (the particle nearest it, against the series at its radius) over Fo = 0.05 ... 0.2.
//! - **Robin cylinder** (2D disk): Bi = hR/k = 10 through its outer face; at R = 10, 20, 40
//!   spacings, the mean over Fo = 0.05 ... 0.5.
//!
//! The order between two resolutions is log2 of the ratio of their errors (the spacing halves).

#[path = "../tests/common/walls.rs"]
mod walls;

use walls::{held_sphere_case, order, robin_cylinder, robin_slab};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(bad) = args
        .iter()
        .find(|a| !["robin", "sphere", "cylinder"].contains(&a.as_str()))
    {
        eprintln!("wall_convergence: unknown case {bad:?} (expected robin, sphere or cylinder)");
        std::process::exit(2);
    }
    let all = args.is_empty();
    let want = |name: &str| all || args.iter().any(|a| a == name);
    let res = [10usize, 20, 40];
    if want("robin") {
        println!(
            "Robin slab, both faces: largest |mean - series| over Fo = 0.1 ... 1, % of the swing"
        );
        println!("| Bi | 10 across L | 20 across L | 40 across L | observed order |");
        println!("|---|---|---|---|---|");
        for bi in [0.1, 1.0, 10.0, 100.0] {
            let e: Vec<f64> = res.iter().map(|&n| robin_slab(bi, n)).collect();
            println!(
                "| {bi} | {:.3} % | {:.3} % | {:.3} % | {} |",
                e[0],
                e[1],
                e[2],
                order(&e)
            );
        }
    }
    if want("sphere") {
        println!("Held-skin sphere: largest deviation over Fo = 0.05 ... 0.2, % of the initial difference");
        println!("| R / dx | particles | mean | centre |");
        println!("|---|---|---|---|");
        let mut em = Vec::new();
        let mut ec = Vec::new();
        for &n in &res {
            let (m, c, np) = held_sphere_case(n);
            println!("| {n} | {np} | {m:.3} % | {c:.3} % |");
            em.push(m);
            ec.push(c);
        }
        println!("observed order: mean {}, centre {}", order(&em), order(&ec));
    }
    if want("cylinder") {
        println!("Robin cylinder, Bi = 10: largest |mean - series| over Fo = 0.05 ... 0.5, % of the swing");
        let e: Vec<f64> = res.iter().map(|&n| robin_cylinder(n)).collect();
        println!("| R / dx | 10 | 20 | 40 |\n|---|---|---|---|");
        println!("| error | {:.3} % | {:.3} % | {:.3} % |", e[0], e[1], e[2]);
        println!("observed order: {}", order(&e));
    }
}
