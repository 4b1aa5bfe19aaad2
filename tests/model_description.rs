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
