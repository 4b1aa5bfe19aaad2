//! Filling a lattice from STL meshes of about 1e5 triangles: `cargo bench --bench fill_stl`.
//! Prints, per mesh: triangles, lattice points in the mesh's box, particles, and the seconds
//! to load and check the mesh (with its search tree) and to fill the lattice.

#[allow(dead_code)]
#[path = "../tests/common/meshes.rs"]
mod meshes;

use std::time::Instant;

use sph_thermal::{geometry, Case};

fn main() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let threads = rayon::current_num_threads();
    println!("STL fill benchmark, {threads} threads");
    println!(
        "{:<34} {:>9} {:>12} {:>11} {:>8} {:>8}",
        "mesh", "triangles", "lattice pts", "particles", "load s", "fill s"
    );
    let cases = [
        (
            "icosphere, level 6",
            meshes::icosphere([0.5; 3], 0.5, 6),
            "",
        ),
        (
            "cube, 92 x 92 squares a face",
            meshes::cuboid([0.0; 3], [1.0; 3], 92),
            "",
        ),
        (
            "icosphere, shell of 3 layers",
            meshes::icosphere([0.5; 3], 0.5, 6),
            "fill = \"shell\"\nlayers = 3\n",
        ),
    ];
    for (name, mesh, keys) in cases {
        let file = dir.path().join("mesh.stl");
        meshes::write_binary(&file, &mesh);
        // 100^3 = 1e6 lattice points in the unit box.
        let src = format!(
            "[simulation]\ndimension = 3\ndx = 0.01\nend_time = 1.0\nenergy_transport = true\n\
             [domain]\nlo = [0.0, 0.0, 0.0]\nhi = [1.0, 1.0, 1.0]\n\
             [[phase]]\nname = \"steel\"\ntype = \"WALL\"\nrho_0 = 7800.0\ntemp_0 = 300.0\nheat_cap = 500.0\nheat_cond = 40.0\n\
             [[region]]\nphase = \"steel\"\nshape = \"stl\"\nfile = \"mesh.stl\"\n{keys}"
        );
        let t = Instant::now();
        let case = Case::from_toml(&src, "bench", dir.path()).expect("a valid case");
        let load = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let parts = geometry::generate(&case).expect("particles");
        let fill = t.elapsed().as_secs_f64();
        println!(
            "{:<34} {:>9} {:>12} {:>11} {:>8.3} {:>8.3}",
            name,
            mesh.1.len(),
            1_000_000,
            parts.len(),
            load,
            fill
        );
    }
}
