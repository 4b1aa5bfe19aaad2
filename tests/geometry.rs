//! Shapes filled with particles: counts against the shapes' areas and volumes, shells of N
//! layers, overlap order, CSV particles.

use std::f64::consts::PI;
use std::path::Path;

use sph_thermal::{geometry, Case};

fn case(body: &str, dim: usize, hi: f64) -> Case {
    let hi_v = vec![hi; dim];
    let lo_v = vec![0.0; dim];
    let src = format!(
        "[simulation]\ndimension = {dim}\ndx = 0.01\nend_time = 1.0\nenergy_transport = true\n\
         [domain]\nlo = {lo_v:?}\nhi = {hi_v:?}\n\
         [[phase]]\nname = \"a\"\ntype = \"FLUID\"\nrho_0 = 1000.0\ntemp_0 = 300.0\nheat_cap = 1.0\nheat_cond = 1.0\n\
         [[phase]]\nname = \"w\"\ntype = \"WALL\"\nrho_0 = 2000.0\ntemp_0 = 350.0\nheat_cap = 1.0\nheat_cond = 1.0\n{body}"
    );
    Case::from_toml(&src, "<geometry>", Path::new(env!("CARGO_MANIFEST_DIR")))
        .unwrap_or_else(|e| panic!("{e}"))
}

fn count(c: &Case, phase: u16) -> usize {
    let p = geometry::generate(c).unwrap();
    p.phase.iter().filter(|&&x| x == phase).count()
}

#[test]
fn disk_and_sphere_hold_their_area_and_volume() {
    let disk = case(
        "[[region]]\nphase = \"a\"\nshape = \"cylinder\"\ncenter = [0.5, 0.5]\nradius = 0.3\n",
        2,
        1.0,
    );
    let n = count(&disk, 0) as f64;
    let exact = PI * 0.3 * 0.3 / 1e-4;
    // Lattice points in a circle of 30 spacings: the count is within 1 % of the area.
    assert!((n / exact - 1.0).abs() < 0.01, "{n} vs {exact}");

    let sphere = case(
        "[[region]]\nphase = \"a\"\nshape = \"sphere\"\ncenter = [0.2, 0.2, 0.2]\nradius = 0.15\n",
        3,
        0.4,
    );
    let n = count(&sphere, 0) as f64;
    let exact = 4.0 / 3.0 * PI * 0.15f64.powi(3) / 1e-6;
    // 15 spacings of radius in 3D: the lattice count fluctuates by about 1 % (measured +1.35 %).
    assert!((n / exact - 1.0).abs() < 0.02, "{n} vs {exact}");

    let cyl = case(
        "[[region]]\nphase = \"a\"\nshape = \"cylinder\"\ncenter = [0.2, 0.2, 0.2]\nradius = 0.1\naxis = \"x\"\nlength = 0.2\n",
        3,
        0.4,
    );
    let n = count(&cyl, 0) as f64;
    let exact = PI * 0.01 * 0.2 / 1e-6;
    assert!((n / exact - 1.0).abs() < 0.02, "{n} vs {exact}");
}

#[test]
fn shells_have_n_layers() {
    // A 20 x 20 box shell of 3 layers: 400 - 14 x 14.
    let c = case(
        "[[region]]\nphase = \"w\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.2, 0.2]\nshell = 3\n",
        2,
        0.2,
    );
    assert_eq!(count(&c, 1), 400 - 196);
    // A hollow disk of 2 layers: the ring between r = R - 2 dx and R.
    let c = case(
        "[[region]]\nphase = \"w\"\nshape = \"sphere\"\ncenter = [0.5, 0.5]\nradius = 0.4\nshell = 2\n",
        2,
        1.0,
    );
    let n = count(&c, 1) as f64;
    let ring = PI * (0.4f64.powi(2) - 0.38f64.powi(2)) / 1e-4;
    assert!((n / ring - 1.0).abs() < 0.03, "{n} vs {ring}");
}

#[test]
fn a_cylinder_spanning_its_periodic_axis_has_no_ends() {
    // A hollow cylinder along z through a domain 10 spacings deep: with z periodic the shell is
    // the 2D ring repeated on each of the 10 layers; with z closed its two ends are walls too.
    let slab = |periodic: bool| {
        let src = format!(
            "[simulation]\ndimension = 3\ndx = 0.01\nend_time = 1.0\nenergy_transport = true\n\
             [domain]\nlo = [0.0, 0.0, 0.0]\nhi = [0.2, 0.2, 0.1]\nperiodic = [false, false, {periodic}]\n\
             [[phase]]\nname = \"w\"\ntype = \"WALL\"\nrho_0 = 2000.0\ntemp_0 = 350.0\nheat_cap = 1.0\nheat_cond = 1.0\n\
             [[region]]\nphase = \"w\"\nshape = \"cylinder\"\ncenter = [0.1, 0.1, 0.05]\nradius = 0.08\nlength = 0.1\nshell = 2\n"
        );
        let c =
            Case::from_toml(&src, "<geometry>", Path::new(".")).unwrap_or_else(|e| panic!("{e}"));
        count(&c, 0)
    };
    let ring = count(
        &case(
            "[[region]]\nphase = \"w\"\nshape = \"cylinder\"\ncenter = [0.1, 0.1]\nradius = 0.08\nshell = 2\n",
            2,
            0.2,
        ),
        1,
    );
    assert_eq!(slab(true), 10 * ring);
    // Closed: 2 end layers of the full disk on each side replace the ring there.
    let disk = count(
        &case(
            "[[region]]\nphase = \"w\"\nshape = \"cylinder\"\ncenter = [0.1, 0.1]\nradius = 0.08\n",
            2,
            0.2,
        ),
        1,
    );
    assert_eq!(slab(false), 6 * ring + 4 * disk);
}

#[test]
fn later_regions_win_where_they_overlap() {
    // A fluid box, then a wall shell over its outer 2 layers, then a fluid disk in the
    // middle: every lattice point has one owner.
    let c = case(
        "[[region]]\nphase = \"a\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.2, 0.2]\n\
         [[region]]\nphase = \"w\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.2, 0.2]\nshell = 2\n",
        2,
        0.2,
    );
    let p = geometry::generate(&c).unwrap();
    assert_eq!(p.len(), 400);
    assert_eq!(p.phase.iter().filter(|&&x| x == 1).count(), 400 - 256);
    // Masses follow each phase's density.
    for i in 0..p.len() {
        let rho = if p.phase[i] == 0 { 1000.0 } else { 2000.0 };
        assert_eq!(p.mass[i], rho * 1e-4);
    }
}

#[test]
fn csv_particles_are_read_with_phase_and_temperature() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("p.csv");
    std::fs::write(
        &csv,
        "x,y,phase,temp\n0.1,0.1,a,310\n0.12,0.1,w,355.5\n0.3,0.3,a,301\n",
    )
    .unwrap();
    let body = format!(
        "[[region]]\nshape = \"csv\"\nfile = \"{}\"\n",
        csv.display()
    );
    let c = case(&body, 2, 1.0);
    let p = geometry::generate(&c).unwrap();
    assert_eq!(p.len(), 3);
    assert_eq!((p.phase[1], p.temp[1]), (1, 355.5));
    assert_eq!((p.x[2], p.y[2], p.temp[2]), (0.3, 0.3, 301.0));

    std::fs::write(&csv, "x,y,phase\n0.1,0.1,a\n0.2,nan,a\n").unwrap();
    let err = geometry::generate(&case(&body, 2, 1.0))
        .unwrap_err()
        .to_string();
    assert!(err.contains("line 3") && err.contains("column y"), "{err}");
    std::fs::write(&csv, "x,y,phase\n0.1,0.1,oil\n").unwrap();
    let err = geometry::generate(&case(&body, 2, 1.0))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("\"oil\"") && err.contains("region[0].file"),
        "{err}"
    );
    std::fs::write(&csv, "x,y,phase\n2.0,0.1,a\n").unwrap();
    let err = geometry::generate(&case(&body, 2, 1.0))
        .unwrap_err()
        .to_string();
    assert!(err.contains("outside the domain"), "{err}");
}

#[test]
fn initial_temperature_expressions_are_evaluated_per_particle() {
    let c = case(
        "[[region]]\nphase = \"a\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.1, 0.1]\ntemp_init = \"300 + 100*x\"\n",
        2,
        0.1,
    );
    let p = geometry::generate(&c).unwrap();
    for i in 0..p.len() {
        assert!((p.temp[i] - (300.0 + 100.0 * p.x[i])).abs() < 1e-12);
    }
    let c = case(
        "[[region]]\nphase = \"a\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.1, 0.1]\ntemp_init = \"100 - 2000*x\"\n",
        2,
        0.1,
    );
    let err = geometry::generate(&c).unwrap_err().to_string();
    assert!(
        err.contains("region[0].temp_init") && err.contains("(0, 100000] K"),
        "{err}"
    );
}
