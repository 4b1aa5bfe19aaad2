//! The committed modelDescription.xml of the bundled case must match what the generator
//! writes. Regenerate with `SPH_BLESS=1 cargo test --test model_description`.

use std::path::Path;

use sph_thermal::fmi2::model_description::{guid, model_description};
use sph_thermal::Case;

#[test]
fn committed_model_description_matches_the_generator() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let case_path = root.join("examples/emotor_cooling.toml");
    let text = std::fs::read_to_string(&case_path).unwrap();
    let case = Case::load(&case_path).unwrap();
    let fresh = model_description(&case, &text, "emotor_cooling");
    let committed_path = root.join("modelDescription/modelDescription.xml");
    if std::env::var_os("SPH_BLESS").is_some() {
        std::fs::write(&committed_path, &fresh).unwrap();
    }
    let committed = std::fs::read_to_string(&committed_path).unwrap_or_default();
    assert!(
        committed == fresh,
        "modelDescription/modelDescription.xml drifted from the generator: run `SPH_BLESS=1 cargo test --test model_description`"
    );
    assert!(fresh.contains(&guid(&text)));
}

#[test]
fn guid_follows_the_case() {
    let a = guid("[simulation]\ndx = 0.1\n");
    assert_eq!(a, guid("[simulation]\ndx = 0.1\n"));
    assert_ne!(a, guid("[simulation]\ndx = 0.2\n"));
    assert!(a.starts_with('{') && a.ends_with('}') && a.len() == 38);
}

/// A 2D case with `n` fixed walls around one fluid: each wall brings an input and six
/// outputs, so the description grows with `n`.
fn many_walls(n: usize) -> (Case, String) {
    let mut text = String::from(
        "[simulation]\ndimension = 2\ndx = 0.01\nend_time = 1.0\nenergy_transport = true\n\
         [domain]\nlo = [0.0, 0.0]\nhi = [1.0, 1.0]\n\
         [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 800.0\ntemp_0 = 300.0\n\
         heat_cap = 2000.0\nheat_cond = 0.15\n",
    );
    for k in 0..n {
        text.push_str(&format!(
            "[[phase]]\nname = \"w{k}\"\ntype = \"WALL\"\nrho_0 = 7800.0\ntemp_0 = 350.0\n\
             heat_cap = 460.0\nheat_cond = 45.0\n"
        ));
    }
    text.push_str(
        "[[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [1.0, 1.0]\n",
    );
    let case = Case::from_toml(&text, "<walls>", Path::new(".")).unwrap();
    (case, text)
}

#[test]
fn the_description_grows_linearly_with_the_phase_count() {
    let size = |n: usize| {
        let (case, text) = many_walls(n);
        model_description(&case, &text, "walls").len() as f64
    };
    let (s100, s400) = (size(100), size(400));
    let ratio = (s400 - size(0)) / (s100 - size(0));
    println!("model description: {s100} bytes at 100 walls, {s400} at 400 (ratio {ratio:.3})");
    // Linear growth gives 4; listing every known under every output gave about 16.
    assert!((3.9..4.1).contains(&ratio), "ratio {ratio}");
    // Initial unknowns name no dependencies: FMI 2.0 reads that as "all knowns".
    let (case, text) = many_walls(3);
    let xml = model_description(&case, &text, "walls");
    let initial = xml.split("<InitialUnknowns>").nth(1).unwrap();
    assert!(!initial.contains("dependencies"), "{initial}");
}
