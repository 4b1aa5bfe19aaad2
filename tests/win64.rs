//! The win64 DLL, cross-built by `scripts/build_win64.sh`, packed beside linux64 and run under
//! Wine by a C host (tests/c/fmu_host.c) built with MinGW-w64; the same host built for Linux
//! runs the linux64 library of the same FMU. Both must print the same outputs, number for
//! number (a serialised state and its replay included), leave no worker thread behind after
//! the last fmi2FreeInstance, and keep running after unloading the library.
//!
//! Needs MinGW-w64 (`gcc-mingw-w64-x86-64`), Wine (`wine64`) and the DLL. Without them the
//! tests say why and pass, except under CI (`CI=true`), where `.ci/run` installs them and
//! `scripts/test.sh` builds the DLL first: there a missing piece fails.
//!
//! Debian's Wine 8.0 lacks `bcryptprimitives.dll` (it arrived in Wine 8.13), from which Rust's
//! standard library imports `ProcessPrng` on Windows 10 and later: the test builds a tiny
//! stand-in (tests/c/bcryptprimitives.c, `ProcessPrng` through `BCryptGenRandom`) beside the
//! host, never inside the FMU.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use sph_thermal::fmi2::exports::FUNCTIONS;
use sph_thermal::fmi2::model_description::guid;
use sph_thermal::fmi2::package::{write_fmu_with, Binaries, PackageError, Platform};
use sph_thermal::fmi2::variables::variables;

const MINGW: &str = "x86_64-w64-mingw32-gcc";
const OBJDUMP: &str = "x86_64-w64-mingw32-objdump";

/// DLLs every Windows 10 has; the FMU's DLL may import nothing else.
const SYSTEM_DLLS: [&str; 8] = [
    "kernel32.dll",
    "ntdll.dll",
    "msvcrt.dll",
    "advapi32.dll",
    "userenv.dll",
    "ws2_32.dll",
    "api-ms-win-core-synch-l1-2-0.dll",
    "bcryptprimitives.dll",
];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Skips the test (printing why) outside CI; fails it in CI, where everything is installed.
fn unavailable(why: String) {
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!(
            "{why} (CI=true: .ci/run installs MinGW-w64 and Wine, scripts/test.sh builds the DLL)"
        );
    }
    println!("SKIPPED: {why}");
}

fn found(cmd: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {cmd}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Debian installs the 64-bit loader as /usr/lib/wine/wine64 (the `wine` package adds
/// /usr/bin/wine).
fn wine() -> Option<PathBuf> {
    ["wine64", "wine"]
        .iter()
        .find(|w| found(w))
        .map(PathBuf::from)
        .or_else(|| {
            let p = PathBuf::from("/usr/lib/wine/wine64");
            p.is_file().then_some(p)
        })
}

fn run(cmd: &mut Command) -> Output {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The test binaries live in target/<profile>/deps, next to the libraries built for them.
fn linux_library() -> PathBuf {
    let lib = std::env::current_exe()
        .unwrap()
        .parent()
        .unwrap()
        .join("libsph_thermal.so");
    assert!(lib.is_file(), "no {}", lib.display());
    lib
}

/// The FMU with both binaries, packed as `sph-thermal fmu --platforms linux64,win64` packs it
/// (the win64 DLL from the cross-build's folder, refused if older than the sources). None
/// (and the reason printed) when the DLL is not built.
fn fmu_with_both(case: &Path, out: &Path) -> Option<()> {
    let binaries = Binaries {
        platforms: Some(vec![Platform::Linux64, Platform::Win64]),
        paths: vec![(Platform::Linux64, linux_library())],
    };
    match write_fmu_with(case, &binaries, out) {
        Ok(packed) => {
            assert_eq!(packed.platforms, [Platform::Linux64, Platform::Win64]);
            Some(())
        }
        Err(e @ (PackageError::MissingPlatform { .. } | PackageError::StalePlatform { .. })) => {
            unavailable(e.to_string());
            None
        }
        Err(e) => panic!("{e}"),
    }
}

fn tools() -> Option<PathBuf> {
    for tool in [MINGW, OBJDUMP] {
        if !found(tool) {
            unavailable(format!(
                "{tool} is not installed (apt-get install gcc-mingw-w64-x86-64)"
            ));
            return None;
        }
    }
    let w = wine();
    if w.is_none() {
        unavailable("Wine is not installed (apt-get install wine64)".into());
    }
    w
}

/// A Wine prefix of the tests' own, kept in target/ between runs (creating one takes
/// seconds), with the crash debugger off: a crash then ends the host with an error status
/// instead of waiting in winedbg. On Wine 8.0 deleting AeDebug's `Debugger` value is not
/// enough; an empty one is.
fn wine_prefix(wine: &Path) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    // target/<profile>/deps/<test> -> target/
    let target = exe.ancestors().nth(3).unwrap().to_path_buf();
    let prefix = target.join("wine64-prefix");
    let ready = prefix.join("sph-thermal-ready");
    if !ready.is_file() {
        std::fs::create_dir_all(&prefix).unwrap();
        let wine_cmd = || {
            let mut c = Command::new(wine);
            c.env("WINEPREFIX", &prefix)
                .env("WINEDEBUG", "-all")
                // No Mono or Gecko installers.
                .env("WINEDLLOVERRIDES", "mscoree,mshtml=");
            c
        };
        run(wine_cmd().args(["wineboot", "--init"]));
        run(wine_cmd().args([
            "reg",
            "add",
            r"HKLM\Software\Microsoft\Windows NT\CurrentVersion\AeDebug",
            "/v",
            "Debugger",
            "/t",
            "REG_SZ",
            "/d",
            "",
            "/f",
        ]));
        let q = run(wine_cmd().args([
            "reg",
            "query",
            r"HKLM\Software\Microsoft\Windows NT\CurrentVersion\AeDebug",
            "/v",
            "Debugger",
        ]));
        let q = String::from_utf8_lossy(&q.stdout);
        assert!(
            q.lines()
                .any(|l| l.contains("Debugger") && l.trim_end().ends_with("REG_SZ")),
            "the crash debugger is still set:\n{q}"
        );
        // wineserver writes the registry out when the prefix goes idle.
        let _ = Command::new(wine.with_file_name("wineserver"))
            .env("WINEPREFIX", &prefix)
            .arg("-w")
            .status();
        std::fs::write(&ready, "AeDebug Debugger = \"\"\n").unwrap();
    }
    prefix
}

/// A Linux path as Wine sees it (its Z: drive is the root).
fn windows_path(p: &Path) -> String {
    format!("Z:{}", p.display()).replace('/', "\\")
}

/// `p` as a file: URI, percent-encoded.
fn file_uri(p: &str) -> String {
    let encoded: String = p
        .split('/')
        .map(|s| {
            percent_encoding::utf8_percent_encode(s, percent_encoding::NON_ALPHANUMERIC).to_string()
        })
        .collect::<Vec<_>>()
        .join("/")
        // Drive letters keep their colon.
        .replace("%3A", ":");
    format!(
        "file://{}{encoded}",
        if p.starts_with('/') { "" } else { "/" }
    )
}

fn stdout_of(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).replace('\r', "")
}

#[test]
fn the_dll_under_wine_prints_what_linux64_prints_and_unloads_safely() {
    let Some(wine) = tools() else { return };
    let case = root().join("tests/cases/rotor_2d.toml");
    let dir = tempfile::tempdir().unwrap();
    let fmu = dir.path().join("rotor.fmu");
    if fmu_with_both(&case, &fmu).is_none() {
        return;
    }
    // Unzipped into a folder with a space: the resource URI is percent-encoded.
    let unzipped = dir.path().join("My FMU");
    zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap())
        .unwrap()
        .extract(&unzipped)
        .unwrap();
    let text = std::fs::read_to_string(unzipped.join("resources/case.toml")).unwrap();
    let guid = guid(&text);
    let vars = variables(&sph_thermal::Case::load(&case).unwrap());
    let n = vars.len().to_string();
    let input = vars
        .iter()
        .find(|v| v.name == "stator.T")
        .expect("the stator's temperature is an input")
        .vr
        .to_string();

    // The host, for both platforms, and the stand-in for Wine 8.0's missing DLL.
    let host_src = root().join("tests/c/fmu_host.c");
    let include = root().join("tests/c");
    let linux_host = dir.path().join("fmu_host");
    run(
        Command::new(std::env::var("CC").unwrap_or_else(|_| "cc".into()))
            .args(["-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", "-o"])
            .arg(&linux_host)
            .arg(&host_src)
            .arg("-I")
            .arg(&include)
            .args(["-ldl", "-lpthread"]),
    );
    let win_dir = dir.path().join("win");
    std::fs::create_dir_all(&win_dir).unwrap();
    let win_host = win_dir.join("fmu_host.exe");
    run(Command::new(MINGW)
        .args(["-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&win_host)
        .arg(&host_src)
        .arg("-I")
        .arg(&include));
    run(Command::new(MINGW)
        .args(["-shared", "-O1", "-Wall", "-Werror", "-o"])
        .arg(win_dir.join("bcryptprimitives.dll"))
        .arg(root().join("tests/c/bcryptprimitives.c"))
        .arg("-lbcrypt"));

    let resources = unzipped.join("resources");
    let host_args = |lib: String, uri: String| {
        vec![
            lib,
            uri,
            guid.clone(),
            n.clone(),
            input.clone(),
            "330".into(),
        ]
    };
    let linux = |threads: Option<&str>| {
        let mut c = Command::new("timeout");
        c.arg("120").arg(&linux_host).args(host_args(
            unzipped
                .join("binaries/linux64/sph_thermal.so")
                .display()
                .to_string(),
            file_uri(&resources.display().to_string()),
        ));
        if let Some(t) = threads {
            c.env("RAYON_NUM_THREADS", t);
        }
        run(&mut c)
    };
    let on_linux = linux(None);
    let on_linux_1 = linux(Some("1"));
    let prefix = wine_prefix(&wine);
    let on_wine = run(Command::new("timeout")
        .arg("300")
        .arg(&wine)
        .arg(&win_host)
        .args(host_args(
            windows_path(&unzipped.join("binaries/win64/sph_thermal.dll")),
            file_uri(&windows_path(&resources).replace('\\', "/")),
        ))
        .env("WINEPREFIX", &prefix)
        .env("WINEDEBUG", "-all")
        .env("WINEDLLOVERRIDES", "mscoree,mshtml="));

    let (l, l1, w) = (
        stdout_of(&on_linux),
        stdout_of(&on_linux_1),
        stdout_of(&on_wine),
    );
    println!("linux64:\n{l}");
    for (name, o) in [
        ("linux64", &on_linux),
        ("linux64, 1 thread", &on_linux_1),
        ("win64 (Wine)", &on_wine),
    ] {
        let err = String::from_utf8_lossy(&o.stderr);
        let counts: Vec<&str> = err.lines().filter(|l| l.contains("threads")).collect();
        println!("{name}: {}", counts.join("; "));
    }
    assert_eq!(
        l.lines().filter(|l| l.starts_with("step ")).count(),
        10,
        "{l}"
    );
    assert!(
        l.contains("replay from the serialised state: identical"),
        "{l}"
    );
    assert!(l.ends_with("unloaded, still running\n"), "{l}");
    assert_eq!(l, l1, "the outputs depend on the number of threads");
    assert_eq!(l, w, "win64 under Wine differs from linux64");
}

/// `objdump -p`: the names the DLL exports and the DLLs it imports.
fn exports_and_imports(dll: &Path) -> (Vec<String>, Vec<String>) {
    let out = run(Command::new(OBJDUMP).arg("-p").arg(dll));
    let text = String::from_utf8_lossy(&out.stdout);
    let mut exports = Vec::new();
    let mut imports = Vec::new();
    let mut in_names = false;
    for line in text.lines() {
        let t = line.trim();
        if let Some(name) = t.strip_prefix("DLL Name:") {
            imports.push(name.trim().to_lowercase());
        }
        if t.starts_with("[Ordinal/Name Pointer] Table") {
            in_names = true;
            continue;
        }
        if in_names {
            // "[   0] fmi2CancelStep"
            match t.strip_prefix('[').and_then(|r| r.split_once(']')) {
                Some((_, name)) => exports.push(name.trim().to_string()),
                None => in_names = false,
            }
        }
    }
    (exports, imports)
}

#[test]
fn the_dll_exports_the_fmi_and_c_api_names_and_imports_only_system_dlls() {
    if tools().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let fmu = dir.path().join("emotor.fmu");
    if fmu_with_both(&root().join("examples/emotor_cooling.toml"), &fmu).is_none() {
        return;
    }
    let unzipped = dir.path().join("fmu");
    zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap())
        .unwrap()
        .extract(&unzipped)
        .unwrap();
    let dll = unzipped.join("binaries/win64/sph_thermal.dll");
    let (exports, imports) = exports_and_imports(&dll);
    println!(
        "{} bytes; exports ({}): {exports:?}\nimports: {imports:?}",
        std::fs::metadata(&dll).unwrap().len(),
        exports.len()
    );
    let fmi: Vec<&String> = exports.iter().filter(|e| e.starts_with("fmi2")).collect();
    assert_eq!(fmi.len(), FUNCTIONS.len(), "{fmi:?}");
    for f in FUNCTIONS {
        assert!(exports.iter().any(|e| e == f), "{f} is not exported");
    }
    let others: Vec<&String> = exports
        .iter()
        .filter(|e| !e.starts_with("fmi2") && !e.starts_with("sph_"))
        .collect();
    assert!(
        others.is_empty(),
        "exports beyond fmi2* and sph_*: {others:?}"
    );
    // The native C API's functions, as its header declares them.
    let header = std::fs::read_to_string(root().join("include/sph_thermal.h")).unwrap();
    for e in exports.iter().filter(|e| e.starts_with("sph_")) {
        assert!(
            header.contains(&format!("{e}(")),
            "{e} is not in include/sph_thermal.h"
        );
    }
    assert!(!imports.is_empty());
    for i in &imports {
        assert!(
            SYSTEM_DLLS.contains(&i.as_str()),
            "imports {i}, not a system DLL"
        );
    }
}
