//! STL regions: a mesh fills exactly what the same built-in shape fills, units and placement
//! land it where they say, and every bad mesh is refused with the file and the defect named.

mod common;

use std::f64::consts::PI;
use std::path::Path;

use common::meshes::{cuboid, icosphere, write_ascii, write_binary};
use sph_thermal::particles::Particles;
use sph_thermal::{geometry, Case};

const PHASES: &str = "[[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 350.0\nheat_cap = 2000.0\nheat_cond = 0.15\n\
[[phase]]\nname = \"steel\"\ntype = \"WALL\"\nrho_0 = 7800.0\ntemp_0 = 300.0\nheat_cap = 500.0\nheat_cond = 40.0\n";

fn source(dx: f64, lo: [f64; 3], hi: [f64; 3], regions: &str) -> String {
    format!(
        "[simulation]\ndimension = 3\ndx = {dx:?}\nend_time = 1.0\nenergy_transport = true\n\
         [domain]\nlo = {lo:?}\nhi = {hi:?}\n{PHASES}{regions}"
    )
}

fn load(dir: &Path, src: &str) -> Result<Case, String> {
    Case::from_toml(src, "case.toml", dir).map_err(|e| e.to_string())
}

fn particles(dir: &Path, src: &str) -> Particles {
    let case = load(dir, src).unwrap_or_else(|e| panic!("{e}"));
    geometry::generate(&case).unwrap_or_else(|e| panic!("{e}"))
}

/// Positions as integer lattice coordinates, sorted, for exact comparison.
fn points(p: &Particles, dx: f64) -> Vec<[i64; 3]> {
    let mut v: Vec<[i64; 3]> = (0..p.len())
        .map(|i| p.position(i).map(|x| (x / dx * 2.0).round() as i64))
        .collect();
    v.sort();
    v
}

/// Asserts two fills hold the same lattice points, naming the first that differs.
fn same_points(a: &Particles, b: &Particles, dx: f64) {
    let (pa, pb) = (points(a, dx), points(b, dx));
    let only_a = pa.iter().find(|p| pb.binary_search(p).is_err());
    let only_b = pb.iter().find(|p| pa.binary_search(p).is_err());
    assert!(
        only_a.is_none() && only_b.is_none(),
        "{} against {} points; first only in the first: {only_a:?}, only in the second: {only_b:?} (half-spacings)",
        pa.len(),
        pb.len()
    );
}

fn region(phase: &str, shape: &str, keys: &str) -> String {
    format!("[[region]]\nphase = \"{phase}\"\nshape = \"{shape}\"\n{keys}\n")
}

#[test]
fn an_stl_cube_gives_exactly_the_particles_of_the_same_box() {
    let dir = tempfile::tempdir().unwrap();
    let (lo, hi) = ([0.2, 0.16, 0.3], [0.6, 0.7, 0.5]);
    write_binary(&dir.path().join("cube.stl"), &cuboid(lo, hi, 1));
    write_ascii(&dir.path().join("cube_ascii.stl"), &cuboid(lo, hi, 3));
    let dx = 0.02;
    let (dlo, dhi) = ([0.0; 3], [1.0; 3]);
    let boxed = |extra: &str| {
        particles(
            dir.path(),
            &source(
                dx,
                dlo,
                dhi,
                &region(
                    "steel",
                    "box",
                    &format!("lo = {lo:?}\nhi = {hi:?}\n{extra}"),
                ),
            ),
        )
    };
    for (file, triangles) in [("cube.stl", 12), ("cube_ascii.stl", 108)] {
        let stl = |extra: &str| {
            particles(
                dir.path(),
                &source(
                    dx,
                    dlo,
                    dhi,
                    &region("steel", "stl", &format!("file = \"{file}\"\n{extra}")),
                ),
            )
        };
        let (a, b) = (stl(""), boxed(""));
        println!(
            "{file} ({triangles} triangles): solid {} particles, box {}",
            a.len(),
            b.len()
        );
        same_points(&a, &b, dx);
        let (a, b) = (stl("fill = \"shell\"\nlayers = 2"), boxed("shell = 2"));
        println!(
            "{file}: shell of 2 layers {} particles, box shell {}",
            a.len(),
            b.len()
        );
        same_points(&a, &b, dx);
    }
}

#[test]
fn an_stl_sphere_fills_its_volume_and_its_shell_matches_the_built_in_one() {
    let dir = tempfile::tempdir().unwrap();
    let (c, r, dx) = ([0.25, 0.25, 0.25], 0.2, 0.01);
    // Level 5: 20480 triangles.
    let mesh = icosphere(c, r, 5);
    assert_eq!(mesh.1.len(), 20480);
    write_binary(&dir.path().join("sphere.stl"), &mesh);
    let (dlo, dhi) = ([0.0; 3], [0.5; 3]);
    let solid = particles(
        dir.path(),
        &source(dx, dlo, dhi, &region("oil", "stl", "file = \"sphere.stl\"")),
    );
    let exact = 4.0 / 3.0 * PI * r.powi(3) / dx.powi(3);
    let err = solid.len() as f64 / exact - 1.0;
    println!(
        "solid sphere R = 20 dx: {} particles against 4/3 pi R^3 / dx^3 = {exact:.1}: {:+.3} %",
        solid.len(),
        100.0 * err
    );
    assert!(err.abs() < 0.005, "{err}");
    for layers in [1, 3] {
        let stl = particles(
            dir.path(),
            &source(
                dx,
                dlo,
                dhi,
                &region(
                    "steel",
                    "stl",
                    &format!("file = \"sphere.stl\"\nfill = \"shell\"\nlayers = {layers}"),
                ),
            ),
        );
        let built_in = particles(
            dir.path(),
            &source(
                dx,
                dlo,
                dhi,
                &region(
                    "steel",
                    "sphere",
                    &format!("center = {c:?}\nradius = {r:?}\nshell = {layers}"),
                ),
            ),
        );
        let err = stl.len() as f64 / built_in.len() as f64 - 1.0;
        println!(
            "shell of {layers}: STL {} particles, built-in sphere {}: {:+.3} %",
            stl.len(),
            built_in.len(),
            100.0 * err
        );
        assert!(err.abs() < 0.01, "{err}");
    }
}

#[test]
fn millimetres_and_a_placement_land_the_mesh_where_expected() {
    let dir = tempfile::tempdir().unwrap();
    // 100 x 200 x 50 mm at the file's origin, translated by (0.1, 0.05, 0.2) m, then turned
    // 90 degrees about z: (x, y) -> (-y, x).
    write_binary(
        &dir.path().join("part.stl"),
        &cuboid([0.0; 3], [100.0, 200.0, 50.0], 2),
    );
    let (dlo, dhi, dx) = ([-0.3, 0.0, 0.0], [0.3, 0.3, 0.3], 0.01);
    let expected = particles(
        dir.path(),
        &source(
            dx,
            dlo,
            dhi,
            &region(
                "steel",
                "box",
                "lo = [-0.25, 0.1, 0.2]\nhi = [-0.05, 0.2, 0.25]",
            ),
        ),
    );
    for rotate in [
        "{ axis = [0.0, 0.0, 2.0], degrees = 90.0 }",
        "{ matrix = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]] }",
    ] {
        let placed = particles(
            dir.path(),
            &source(
                dx,
                dlo,
                dhi,
                &region("steel", "stl", &format!("file = \"part.stl\"\nunits = \"mm\"\ntranslate = [0.1, 0.05, 0.2]\nrotate = {rotate}")),
            ),
        );
        println!(
            "rotate = {rotate}: {} particles, box {}",
            placed.len(),
            expected.len()
        );
        same_points(&placed, &expected, dx);
    }
    // A factor is metres per file unit.
    let factor = particles(
        dir.path(),
        &source(
            dx,
            dlo,
            dhi,
            &region(
                "steel",
                "stl",
                "file = \"part.stl\"\nunits = 0.001\ntranslate = [0.1, 0.05, 0.2]",
            ),
        ),
    );
    let shifted = particles(
        dir.path(),
        &source(
            dx,
            dlo,
            dhi,
            &region(
                "steel",
                "box",
                "lo = [0.1, 0.05, 0.2]\nhi = [0.2, 0.25, 0.25]",
            ),
        ),
    );
    same_points(&factor, &shifted, dx);
}

#[test]
fn layers_outside_a_cavity_wrap_it_and_later_regions_own_their_points() {
    let dir = tempfile::tempdir().unwrap();
    let (lo, hi, dx) = ([0.1, 0.1, 0.1], [0.4, 0.3, 0.35], 0.01);
    write_binary(&dir.path().join("cavity.stl"), &cuboid(lo, hi, 4));
    write_binary(
        &dir.path().join("rotor.stl"),
        &icosphere([0.25, 0.2, 0.22], 0.06, 3),
    );
    let (dlo, dhi) = ([0.0; 3], [0.5; 3]);
    let regions = region("oil", "stl", "file = \"cavity.stl\"")
        + &region(
            "steel",
            "stl",
            "file = \"cavity.stl\"\nside = \"outside\"\nlayers = 3",
        )
        + &region("steel", "stl", "file = \"rotor.stl\"");
    let p = particles(dir.path(), &source(dx, dlo, dhi, &regions));
    let inside = |x: [f64; 3]| (0..3).all(|a| x[a] > lo[a] && x[a] < hi[a]);
    let outside_distance = |x: [f64; 3]| {
        (0..3)
            .map(|a| (lo[a] - x[a]).max(x[a] - hi[a]).max(0.0).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let (mut oil, mut wall, mut rotor) = (0, 0, 0);
    for i in 0..p.len() {
        let x = p.position(i);
        let in_rotor = (0..3)
            .map(|a| (x[a] - [0.25, 0.2, 0.22][a]).powi(2))
            .sum::<f64>()
            .sqrt()
            < 0.06;
        match (p.phase[i], inside(x)) {
            (0, true) => oil += 1,
            (1, true) => {
                assert!(in_rotor, "a wall particle at {x:?} inside the cavity");
                rotor += 1
            }
            (1, false) => {
                let d = outside_distance(x);
                assert!(d > 0.0 && d < 3.0 * dx, "{x:?} is {d} m outside");
                wall += 1
            }
            other => panic!("particle {i} at {x:?}: {other:?}"),
        }
    }
    // Three layers on each face, the edges and corners rounded (Euclidean distance).
    let (a, b, c) = (30.0, 20.0, 25.0);
    let faces = 2.0 * (a * b + b * c + a * c) * 3.0;
    println!(
        "cavity: {oil} oil, {wall} wall in 3 outside layers (faces alone {faces}), rotor {rotor}"
    );
    assert_eq!(oil + rotor, (a * b * c) as usize);
    assert!(wall as f64 > faces && (wall as f64) < faces + 12.0 * 9.0 * 30.0);
    assert!(
        (rotor as f64 / (4.0 / 3.0 * PI * 216.0) - 1.0).abs() < 0.05,
        "{rotor}"
    );
}

#[test]
fn an_inward_facing_export_fills_as_the_outward_one() {
    let dir = tempfile::tempdir().unwrap();
    let (v, mut f) = icosphere([0.25; 3], 0.15, 3);
    write_binary(&dir.path().join("out.stl"), &(v.clone(), f.clone()));
    for t in &mut f {
        t.swap(1, 2);
    }
    write_binary(&dir.path().join("in.stl"), &(v, f));
    let fill = |file: &str| {
        particles(
            dir.path(),
            &source(
                0.01,
                [0.0; 3],
                [0.5; 3],
                &region("oil", "stl", &format!("file = \"{file}\"")),
            ),
        )
    };
    same_points(&fill("out.stl"), &fill("in.stl"), 0.01);
}

/// The error for `file` holding `mesh` (or the given bytes), with `keys` on the region.
fn refused(dir: &Path, name: &str, keys: &str, limits: &str) -> String {
    let src = source(
        0.01,
        [0.0; 3],
        [1.0; 3],
        &region("steel", "stl", &format!("file = \"{name}\"\n{keys}")),
    ) + limits;
    let err = match load(dir, &src) {
        Err(e) => e,
        Ok(case) => geometry::generate(&case)
            .map(|_| ())
            .expect_err("a bad mesh was accepted")
            .to_string(),
    };
    println!("{name}: {err}");
    err
}

#[test]
fn bad_meshes_are_refused_with_the_file_and_the_defect_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (v, f) = cuboid([0.2; 3], [0.6; 3], 2);

    // One triangle missing: its three edges are open.
    let mut open = f.clone();
    open.remove(5);
    write_binary(&d.join("open.stl"), &(v.clone(), open));
    let e = refused(d, "open.stl", "", "");
    assert!(
        e.contains("open.stl") && e.contains("region[0].file"),
        "{e}"
    );
    assert!(e.contains("is not closed: 3 open edges"), "{e}");
    assert!(e.contains("one from ("), "{e}");

    // One triangle turned: its three edges are run the same way twice.
    let mut flipped = f.clone();
    flipped[7].swap(1, 2);
    write_binary(&d.join("flipped.stl"), &(v.clone(), flipped));
    let e = refused(d, "flipped.stl", "", "");
    assert!(e.contains("inconsistent orientation: 3 edges"), "{e}");

    // Two zero-area triangles (a repeated corner, three collinear corners).
    let mut degenerate = (v.clone(), f.clone());
    degenerate.1.push([0, 0, 1]);
    let n = degenerate.0.len() as u32;
    degenerate
        .0
        .extend([[0.3, 0.3, 0.3], [0.4, 0.4, 0.4], [0.5, 0.5, 0.5]]);
    degenerate.1.push([n, n + 1, n + 2]);
    write_ascii(&d.join("degenerate.stl"), &degenerate);
    let e = refused(d, "degenerate.stl", "", "");
    assert!(
        e.contains("has 2 degenerate (zero-area) triangles of 50"),
        "{e}"
    );

    // Three triangles on one edge.
    let mut fin = (v.clone(), f.clone());
    let n = fin.0.len() as u32;
    fin.0.push([0.9, 0.9, 0.9]);
    let [a, b, _] = f[0];
    fin.1.push([a, b, n]);
    write_binary(&d.join("fin.stl"), &fin);
    let e = refused(d, "fin.stl", "", "");
    assert!(e.contains("is not manifold"), "{e}");

    // Metres read as millimetres' worth: the mesh lands outside the domain.
    write_binary(
        &d.join("big.stl"),
        &cuboid([0.0; 3], [200.0, 100.0, 50.0], 1),
    );
    let e = refused(d, "big.stl", "", "");
    assert!(
        e.contains("outside the domain") && e.contains("check `units`"),
        "{e}"
    );

    // Not an STL at all, and a binary header that promises more than the file holds.
    std::fs::write(d.join("text.stl"), "this is not a mesh\n").unwrap();
    let e = refused(d, "text.stl", "", "");
    assert!(e.contains("text.stl") && e.contains("STL"), "{e}");
    let mut bytes = vec![0u8; 84 + 50];
    bytes[80..84].copy_from_slice(&1000u32.to_le_bytes());
    std::fs::write(d.join("short.stl"), bytes).unwrap();
    let e = refused(d, "short.stl", "", "");
    assert!(e.contains("states 1000 triangles"), "{e}");

    // A mesh too large for the memory budget, and a fill past the particle limit.
    write_binary(&d.join("cube.stl"), &(v.clone(), f.clone()));
    let e = refused(d, "cube.stl", "", "[limits]\nmax_bytes = 1000\n");
    assert!(
        e.contains("past the limit of") && e.contains("triangles"),
        "{e}"
    );
    let e = refused(d, "cube.stl", "", "[limits]\nmax_particles = 1000\n");
    assert!(
        e.contains("about 64.0k particles") || e.contains("particles at dx"),
        "{e}"
    );
    assert!(e.contains("past the limit of 1000"), "{e}");

    // Keys: layers without a shell, a shell without layers, a bad unit, a mirror.
    let e = refused(d, "cube.stl", "layers = 2", "");
    assert!(
        e.contains("region[0].layers") && e.contains("only used with"),
        "{e}"
    );
    let e = refused(d, "cube.stl", "fill = \"shell\"", "");
    assert!(e.contains("needs `layers`"), "{e}");
    let e = refused(d, "cube.stl", "units = \"inch\"", "");
    assert!(
        e.contains("region[0].units") && e.contains("\"inch\""),
        "{e}"
    );
    let e = refused(
        d,
        "cube.stl",
        "rotate = { matrix = [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] }",
        "",
    );
    assert!(
        e.contains("not a rotation matrix") && e.contains("det"),
        "{e}"
    );
    let e = refused(d, "cube.stl", "shell = 2", "");
    assert!(
        e.contains("region[0].shell") && e.contains("is not a key of shape \"stl\""),
        "{e}"
    );

    // A 2D case refuses the shape by name.
    let src = "[simulation]\ndimension = 2\ndx = 0.01\nend_time = 1.0\nenergy_transport = true\n\
               [domain]\nlo = [0.0, 0.0]\nhi = [1.0, 1.0]\n"
        .to_string()
        + PHASES
        + &region("steel", "stl", "file = \"cube.stl\"");
    let e = load(d, &src).unwrap_err();
    println!("2D: {e}");
    assert!(e.contains("region[0].shape") && e.contains("3D"), "{e}");
}

/// Mean excess temperature of a sphere whose surface is held at the wall's temperature:
/// `6/pi^2 sum 1/n^2 exp(-n^2 pi^2 alpha t / R^2)` of the initial excess.
fn sphere_mean_excess(fo: f64) -> f64 {
    let pi2 = PI * PI;
    6.0 / pi2
        * (1..200)
            .map(|n| {
                let n2 = (n * n) as f64;
                (-n2 * pi2 * fo).exp() / n2
            })
            .sum::<f64>()
}

#[test]
fn a_sphere_cools_alike_from_its_stl_and_from_the_built_in_shape() {
    let dir = tempfile::tempdir().unwrap();
    let (c, r, dx) = ([0.15; 3], 0.1, 0.01);
    write_binary(&dir.path().join("ball.stl"), &icosphere(c, r, 5));
    let head = "[simulation]\ndimension = 3\ndx = 0.01\nend_time = 500.0\nenergy_transport = true\n\
        [domain]\nlo = [0.0, 0.0, 0.0]\nhi = [0.3, 0.3, 0.3]\n\
        [[phase]]\nname = \"core\"\ntype = \"FLUID\"\nrho_0 = 1000.0\ntemp_0 = 400.0\nheat_cap = 1000.0\nheat_cond = 1.0\n\
        [[phase]]\nname = \"skin\"\ntype = \"WALL\"\nrho_0 = 1000.0\ntemp_0 = 300.0\nheat_cap = 1000.0\nheat_cond = 1.0\n";
    let stl = format!(
        "{head}{}{}",
        region("core", "stl", "file = \"ball.stl\""),
        region(
            "skin",
            "stl",
            "file = \"ball.stl\"\nside = \"outside\"\nlayers = 3"
        )
    );
    let built_in = format!(
        "{head}{}{}",
        region("core", "sphere", &format!("center = {c:?}\nradius = {r:?}")),
        region(
            "skin",
            "sphere",
            &format!("center = {c:?}\nradius = {:?}\nshell = 3", r + 3.0 * dx)
        )
    );
    let alpha = 1.0 / (1000.0 * 1000.0);
    let t = 500.0;
    let exact = sphere_mean_excess(alpha * t / (r * r));
    let mut excess = Vec::new();
    for (name, src) in [("STL sphere", stl), ("built-in sphere", built_in)] {
        let case = load(dir.path(), &src).unwrap();
        let mut s = sph_thermal::Solver::new(case).unwrap();
        s.advance_to(t).unwrap();
        let mean = s.monitors().fluids[0].t_mean;
        let e = (mean - 300.0) / 100.0;
        println!(
            "{name}: {} particles, mean excess at Fo = {:.3}: {e:.5} (closed form {exact:.5}, {:+.2} % of the initial excess)",
            s.particles().len(),
            alpha * t / (r * r),
            100.0 * (e - exact)
        );
        // R = 10 dx: the held skin's surface sits at R (the pairs with it continue the core's
        // temperature linearly to the surface: -0.77 %; when the skin acted at its first layer,
        // half a spacing beyond R, it was +7.9 %, and +3.9 % at R = 20 dx).
        assert!((e - exact).abs() < 0.01, "{e} {exact}");
        excess.push(e);
    }
    let diff = (excess[0] - excess[1]).abs();
    println!(
        "STL against built-in: {:.4} % of the initial temperature difference (bar 0.2 %)",
        100.0 * diff
    );
    assert!(diff < 0.002, "{diff}");
}
