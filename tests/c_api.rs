//! Compiles a C program against include/ and links it to the library built for these tests,
//! then runs it on the slab example.

use std::path::Path;
use std::process::Command;

#[test]
fn c_program_steps_a_case_and_checks_heat_flow() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    // The test binaries live in target/<profile>/deps, next to the cdylib built for them
    // (the copy one level up is only refreshed by plain builds).
    let exe = std::env::current_exe().unwrap();
    let lib_dir = exe.parent().unwrap();
    assert!(
        lib_dir.join("libsph_thermal.so").is_file(),
        "no libsph_thermal.so in {}",
        lib_dir.display()
    );
    let out = tempfile::tempdir().unwrap();
    let bin = out.path().join("step_case");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let build = Command::new(&cc)
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&bin)
        .arg(root.join("tests/c/step_case.c"))
        .arg("-I")
        .arg(root.join("include"))
        .arg("-L")
        .arg(lib_dir)
        .arg(format!("-Wl,-rpath,{}", lib_dir.display()))
        .args(["-lsph_thermal", "-lm"])
        .output()
        .expect("a C compiler (cc) is installed");
    assert!(
        build.status.success(),
        "C build failed:\n{}",
        String::from_utf8_lossy(&build.stderr)
    );
    // cargo's LD_LIBRARY_PATH may point at a stale copy of the library: use this one.
    let run = Command::new(&bin)
        .env("LD_LIBRARY_PATH", lib_dir)
        .arg(root.join("examples/slab.toml"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        run.status.success(),
        "C program failed:\n{stdout}\n{stderr}"
    );
    assert!(stdout.contains("Q_hot ="), "{stdout}");
}
