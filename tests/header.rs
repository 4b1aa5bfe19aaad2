//! The committed C header must be what cbindgen generates from the current source.
//! Regenerate with `SPH_BLESS=1 cargo test --test header`.

use std::path::Path;

use sph_thermal::fmi2::exports::FUNCTIONS;

fn generate() -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut config = cbindgen::Config::from_file(root.join("cbindgen.toml")).unwrap();
    // The FMI functions are declared by the standard's fmi2Functions.h, not here.
    config
        .export
        .exclude
        .extend(FUNCTIONS.iter().map(|s| s.to_string()));
    let mut out = Vec::new();
    cbindgen::Builder::new()
        .with_crate(root)
        .with_config(config)
        .generate()
        .expect("cbindgen parses the crate")
        .write(&mut out);
    String::from_utf8(out).unwrap()
}

#[test]
fn committed_header_is_current() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("include/sph_thermal.h");
    let fresh = generate();
    if std::env::var_os("SPH_BLESS").is_some() {
        std::fs::write(&path, &fresh).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == fresh,
        "include/sph_thermal.h is stale: run `SPH_BLESS=1 cargo test --test header`"
    );
    assert!(fresh.contains("sph_load") && fresh.contains("SphWallMonitor"));
    assert!(!fresh.contains("fmi2DoStep"));
}
