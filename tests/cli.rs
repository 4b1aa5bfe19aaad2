//! The command-line tool on the bundled slab example: check, run, and what it writes.

use std::process::Command;

use base64::Engine;
use quick_xml::events::Event;
use quick_xml::Reader;

fn tool() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sph-thermal"))
}

#[test]
fn check_reports_counts_time_step_and_memory() {
    let out = tool()
        .args(["check", "examples/slab.toml"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("particles: 464"), "{text}");
    assert!(text.contains("water") && text.contains("400"), "{text}");
    assert!(
        text.contains("time step:") && text.contains("memory:"),
        "{text}"
    );
    assert!(text.contains("measured stability limit"), "{text}");
    assert!(
        text.contains("budget: estimated 464 particles")
            && text.contains("limits: 2.000e7 particles, 16.00 GiB"),
        "{text}"
    );
}

#[test]
fn check_of_a_moving_case_reports_its_thermal_bounds_and_energy_spacing() {
    let text = stdout_of(tool().args(["check", "examples/gear_splash.toml"]));
    // A moving case keeps no pair list: the maximum-principle limit comes from the neighbour
    // search, and the power iteration (which would build the list) runs only when asked.
    assert!(!text.contains("inf s"), "{text}");
    assert!(text.contains("h = 0.0045 m"), "{text}");
    assert!(text.contains("capped by the case's duration"), "{text}");
    assert!(
        text.contains("energy equation every 10 fluid step(s)"),
        "{text}"
    );
    assert!(text.contains("moving fluid: first step"), "{text}");
    assert!(text.contains("maximum-principle limit"), "{text}");
    assert!(
        text.contains("measured stability limit: not measured"),
        "{text}"
    );
    let asked = stdout_of(tool().args([
        "check",
        "--stability-iterations",
        "50",
        "examples/gear_splash.toml",
    ]));
    assert!(
        asked.contains("measured stability limit (power iteration, 50 its)"),
        "{asked}"
    );
    // The same maximum-principle limit either way.
    let line = |t: &str| {
        t.lines()
            .find(|l| l.contains("maximum-principle limit"))
            .map(str::to_owned)
    };
    assert_eq!(line(&text), line(&asked));
}

#[test]
fn check_of_the_cad_example_shows_its_parts_as_placed_and_its_maps() {
    let text = stdout_of(tool().args(["check", "examples/gearbox_stl.toml"]));
    assert!(
        text.contains("housing_cavity.stl: 5740 triangles")
            && text.contains("from (0, 0, 0) to (0.12, 0.03, 0.1), layers outside"),
        "{text}"
    );
    assert!(text.contains("spur_gear.stl: 5712 triangles"), "{text}");
    assert!(
        text.contains("surface map \"housing\": phase \"housing\"")
            && text.contains("averaged over [0.01, 0.05] s"),
        "{text}"
    );
}

/// Reads a VTU file back: number of points and the raw bytes of the data array `name`
/// (base64 decoded, without its byte-count header).
fn vtu_array(path: &std::path::Path, name: &str) -> (usize, Vec<u8>) {
    let xml = std::fs::read_to_string(path).unwrap();
    let mut reader = Reader::from_str(&xml);
    let mut points = 0;
    let mut inside = false;
    loop {
        match reader.read_event().unwrap() {
            Event::Start(e) => {
                inside = false;
                for a in e.attributes() {
                    let a = a.unwrap();
                    let v = String::from_utf8(a.value.to_vec()).unwrap();
                    if a.key.as_ref() == b"NumberOfPoints" {
                        points = v.parse().unwrap();
                    }
                    if a.key.as_ref() == b"Name" && v == name {
                        inside = true;
                    }
                }
            }
            Event::Text(t) if inside => {
                let raw = base64::engine::general_purpose::STANDARD
                    .decode(t.decode().unwrap().trim())
                    .unwrap();
                let len = u64::from_le_bytes(raw[..8].try_into().unwrap()) as usize;
                assert_eq!(len, raw.len() - 8, "header gives the byte count");
                return (points, raw[8..].to_vec());
            }
            Event::Eof => panic!("no array {name:?} in {}", path.display()),
            _ => {}
        }
    }
}

/// Number of points and the decoded `temperature` array of a VTU file.
fn read_vtu(path: &std::path::Path) -> (usize, Vec<f64>) {
    let (points, raw) = vtu_array(path, "temperature");
    let temps = raw
        .chunks(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    (points, temps)
}

#[test]
fn run_writes_monitors_and_a_vtk_series() {
    let dir = tempfile::tempdir().unwrap();
    let out = tool()
        .args(["run", "-q", "examples/slab.toml", "-o"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // 6000 s at 50 s intervals plus the initial row, and a header.
    let csv = std::fs::read_to_string(dir.path().join("monitors.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 1 + 121);
    assert!(
        rows[0].starts_with("time,thermal_energy,stored_energy,hot_wall.Q,hot_wall.E,"),
        "{}",
        rows[0]
    );
    assert!(rows[0].ends_with("water.T_mean,water.T_min,water.T_max"));
    let last: Vec<f64> = rows[121].split(',').map(|v| v.parse().unwrap()).collect();
    assert!((last[0] - 6000.0).abs() < 1e-9);

    // VTK at 0, 1000, ..., 6000 s, all listed in the .pvd.
    let pvd = std::fs::read_to_string(dir.path().join("particles.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), 7);
    let (n0, t0) = read_vtu(&dir.path().join("particles_00000.vtu"));
    let (n5, t5) = read_vtu(&dir.path().join("particles_00006.vtu"));
    assert_eq!((n0, n5), (464, 464));
    assert_eq!(t0.len(), 464);
    // Initially 300 K water and walls at 300 and 350 K; later the water has warmed.
    assert!(t0.iter().all(|&t| t == 300.0 || t == 350.0));
    let warm = t5.iter().filter(|&&t| t > 300.5 && t < 349.5).count();
    assert!(warm > 100, "{warm} particles between the wall temperatures");
    assert!(!dir.path().join("particles_00006.vtu.tmp").exists());
}

#[test]
fn fmu_refuses_a_case_without_energy_transport() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("cold.toml");
    let text = std::fs::read_to_string("examples/slab.toml")
        .unwrap()
        .replace("energy_transport = true", "energy_transport = false")
        .replace(
            "fields = [\"temperature\", \"temperature_rate\"]",
            "fields = []",
        );
    std::fs::write(&case, text).unwrap();
    let out_fmu = dir.path().join("cold.fmu");
    let out = tool()
        .args([
            "fmu",
            case.to_str().unwrap(),
            "-o",
            out_fmu.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("energy_transport = true"), "{err}");
    assert!(!out_fmu.exists());
}

#[test]
fn fmu_packs_the_platforms_asked_for_and_names_a_missing_one() {
    use std::io::Read;
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib.so");
    std::fs::write(&lib, b"the linux64 library").unwrap();
    let dll = dir.path().join("lib.dll");
    std::fs::write(&dll, b"the win64 library").unwrap();
    let out_fmu = dir.path().join("slab.fmu");
    let fmu = |extra: &[&str]| {
        tool()
            .args(["fmu", "examples/slab.toml", "-o", out_fmu.to_str().unwrap()])
            .args(["--binary", lib.to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap()
    };
    let out = fmu(&[
        "--binary-win64",
        dll.to_str().unwrap(),
        "--platforms",
        "linux64,win64",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("(linux64, win64)"));
    let mut zip = zip::ZipArchive::new(std::fs::File::open(&out_fmu).unwrap()).unwrap();
    let mut packed = String::new();
    zip.by_name("binaries/win64/sph_thermal.dll")
        .unwrap()
        .read_to_string(&mut packed)
        .unwrap();
    assert_eq!(packed, "the win64 library");
    assert!(zip.by_name("binaries/linux64/sph_thermal.so").is_ok());
    std::fs::remove_file(&out_fmu).unwrap();
    // A required platform whose binary is missing: refused, naming it, nothing written.
    let out = fmu(&[
        "--binary-win64",
        "/nonexistent/x.dll",
        "--platforms",
        "linux64,win64",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("win64 binary /nonexistent/x.dll does not exist"),
        "{err}"
    );
    assert!(!out_fmu.exists());
    // An unknown platform is refused by the parser.
    let out = fmu(&["--platforms", "linux64,win32"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown platform \"win32\""), "{err}");
    // linux64 only: no win64 entry even with a DLL given.
    let out = fmu(&[
        "--binary-win64",
        dll.to_str().unwrap(),
        "--platforms",
        "linux64",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let zip = zip::ZipArchive::new(std::fs::File::open(&out_fmu).unwrap()).unwrap();
    let names: Vec<String> = zip.file_names().map(|n| n.unwrap().into_owned()).collect();
    assert!(!names.iter().any(|n| n.contains("win64")), "{names:?}");
}

/// Runs the tool, which must succeed, and returns what it printed.
fn stdout_of(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{text}{err}");
    text
}

#[test]
fn a_moving_case_benches_after_advancing_with_a_profile_and_its_run_reports_sorts() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("column.toml");
    std::fs::write(
        &case,
        "[simulation]\ndimension = 2\ndx = 0.01\nend_time = 1.0\nfluid_dynamics = true\n\
         gravity = [0.0, -9.81]\nref_velocity = 1.5\n\
         [domain]\nlo = [-0.04, -0.04]\nhi = [0.44, 0.3]\n\
         [[phase]]\nname = \"water\"\ntype = \"FLUID\"\nrho_0 = 1000.0\ntemp_0 = 293.0\nheat_cap = 4180.0\nheat_cond = 0.6\ndyn_visc = 1.0e-3\n\
         [[phase]]\nname = \"tank\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 293.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
         [[region]]\nphase = \"water\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.1, 0.2]\n\
         [[region]]\nphase = \"tank\"\nshape = \"box\"\nlo = [-0.04, -0.04]\nhi = [0.44, 0.0]\n\
         [[region]]\nphase = \"tank\"\nshape = \"box\"\nlo = [-0.04, 0.0]\nhi = [0.0, 0.3]\n",
    )
    .unwrap();
    // With --threads 1, one row at one thread (the worker count asked for is the one timed).
    let one = stdout_of(
        tool()
            .args(["--threads", "1", "bench", "--steps", "1"])
            .arg(&case),
    );
    let threads: Vec<&str> = one
        .lines()
        .skip(1)
        .filter(|l| !l.contains("share of the loop"))
        .map(|l| l.split_whitespace().nth(1).unwrap_or(""))
        .collect();
    assert_eq!(threads, ["1"], "{one}");
    let text = stdout_of(
        tool()
            .args(["bench", "--steps", "4", "--after", "0.05"])
            .arg(&case),
    );
    // Header, then one row per thread count: name, threads, particles, steps, sorts, ...;
    // each followed by the share of the loop each pass took.
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .filter(|l| !l.contains("share of the loop"))
        .map(|l| l.split_whitespace().collect())
        .collect();
    assert!(!rows.is_empty(), "{text}");
    let profiles: Vec<&str> = text
        .lines()
        .filter(|l| l.contains("share of the loop"))
        .collect();
    assert_eq!(profiles.len(), rows.len(), "{text}");
    for p in profiles {
        // The shares are of the timed loop: each in (0, 100] %, and together at most all of it.
        let shares: Vec<f64> = p
            .split(", ")
            .map(|s| {
                s.trim_end_matches(" %")
                    .rsplit(' ')
                    .next()
                    .unwrap()
                    .parse()
                    .unwrap()
            })
            .collect();
        assert!(p.contains("fluid rates"), "{p}");
        assert!(shares.iter().all(|&s| s > 0.0 && s <= 100.0), "{p}");
        assert!(shares.iter().sum::<f64>() <= 100.5, "{p}");
    }
    for r in &rows {
        assert_eq!(r[0], "column", "{text}");
        assert_eq!(r[3], "4", "{text}");
        let sorts: u64 = r[4].parse().unwrap();
        assert!(sorts <= 4, "{text}");
        // wall seconds per simulated second, steps per simulated second, particle-steps/s,
        // pairs/s, and the measured resident peak per particle.
        for k in [6, 7, 8, 9, 12] {
            let v: f64 = r[k].parse().unwrap();
            assert!(v > 0.0, "column {k}: {text}");
        }
    }
    // A time before the case's start is refused with a message, not a panic.
    let out = tool()
        .args(["bench", "--steps", "1", "--after=-1"])
        .arg(&case)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("before the current time"), "{err}");
    // No steps to time is refused by the parser (it printed rows of inf and NaN).
    let out = tool()
        .args(["bench", "--steps", "0"])
        .arg(&case)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--steps") && err.contains('0'), "{err}");
    // A run of a moving case says how often its particles were re-sorted into cells.
    let text = std::fs::read_to_string(&case).unwrap();
    std::fs::write(&case, text.replace("end_time = 1.0", "end_time = 0.05")).unwrap();
    let out_dir = dir.path().join("out");
    let text = stdout_of(tool().args(["run", "-q", "-o"]).arg(&out_dir).arg(&case));
    let line = text
        .lines()
        .find(|l| l.starts_with("particles re-sorted into cells"))
        .unwrap_or_else(|| panic!("{text}"));
    let sorts: u64 = line.split_whitespace().nth(4).unwrap().parse().unwrap();
    assert!(sorts >= 1, "{line}");
}

/// Runs the tool, which must fail, and returns what it wrote to stderr.
fn stderr_of_failure(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "succeeded: {err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn a_closed_pipe_ends_check_quietly() {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = tool()
        .args(["check", "examples/slab.toml"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Read one line, then close the pipe, as `| head -1` does.
    let mut first = [0u8; 16];
    child
        .stdout
        .as_mut()
        .unwrap()
        .read_exact(&mut first)
        .unwrap();
    drop(child.stdout.take());
    let status = child.wait().unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(!err.contains("panicked"), "{err}");
    assert!(status.success(), "{status:?}: {err}");
}

#[test]
fn limits_come_from_the_environment_and_bad_arguments_are_refused() {
    // A host that knows its machine lowers (or raises) the budget without editing the case.
    let err = stderr_of_failure(
        tool()
            .args(["check", "examples/slab.toml"])
            .env("SPH_THERMAL_MAX_PARTICLES", "100"),
    );
    assert!(
        err.contains("particles") && err.contains("limit of 100"),
        "{err}"
    );
    let err = stderr_of_failure(
        tool()
            .args(["check", "examples/slab.toml"])
            .env("SPH_THERMAL_MAX_PARTICLES", "lots"),
    );
    assert!(
        err.contains("SPH_THERMAL_MAX_PARTICLES = \"lots\""),
        "{err}"
    );
    let err =
        stderr_of_failure(tool().args(["--threads", "100000", "check", "examples/slab.toml"]));
    assert!(err.contains("100000") && err.contains("1..=1024"), "{err}");
    // A power iteration that would never end is refused before it starts.
    let err = stderr_of_failure(tool().args([
        "check",
        "--stability-iterations",
        "18446744073709551615",
        "examples/slab.toml",
    ]));
    assert!(err.contains("--stability-iterations"), "{err}");
    let err = stderr_of_failure(tool().args([
        "check",
        "--stability-iterations",
        "100001",
        "examples/slab.toml",
    ]));
    assert!(err.contains("0..=100000"), "{err}");
}

#[test]
fn check_and_run_refuse_a_case_whose_steps_would_never_end() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("stiff.toml");
    // The winding as a conductor of 1e9 W/m/K: 1.3e7 substeps per 10 s monitor interval.
    let text = std::fs::read_to_string("examples/emotor_cooling.toml")
        .unwrap()
        .replace("heat_cond = 400.0", "heat_cond = 1e9");
    std::fs::write(&case, text).unwrap();
    let err = stderr_of_failure(tool().args(["check", case.to_str().unwrap()]));
    assert!(
        err.contains("substeps") && err.contains("max_substeps"),
        "{err}"
    );
    let out = dir.path().join("out");
    let err = stderr_of_failure(tool().args([
        "run",
        case.to_str().unwrap(),
        "-q",
        "-o",
        out.to_str().unwrap(),
    ]));
    assert!(err.contains("substeps"), "{err}");
    assert!(!out.exists(), "a refused run writes nothing");
}

#[test]
fn a_run_with_an_inlet_and_an_outlet_writes_a_series_of_changing_particle_counts() {
    let text = stdout_of(tool().args(["check", "tests/cases/pipe_2d.toml"]));
    assert!(
        text.contains("inlet \"feed\": oil at 1.7 kg/s and 320 K through 10 particles across (0.01 m), 0.2 m/s; buffer 3 layers (30 particles)")
            && text.contains("outlet \"drain\": fluid leaves in the box from (0.02, 0) to (0.03, 0.01)"),
        "{text}"
    );
    let dir = tempfile::tempdir().unwrap();
    let out = tool()
        .args(["run", "-q", "tests/cases/pipe_2d.toml", "-o"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.path().join("monitors.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert!(
        rows[0].ends_with("oil.mass,feed.M,feed.H_total,drain.M,drain.H_total"),
        "{}",
        rows[0]
    );
    let last: Vec<f64> = rows
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let n = last.len();
    let (fed, drained) = (last[n - 4], last[n - 2]);
    // 0.1 s at 1.7 kg/s per metre: 20 rows of 10 particles of 0.85 g.
    assert!((fed - 0.17).abs() < 1e-12, "{fed}");
    assert!(drained > 0.1, "{drained}");
    // The series: three files, each with its own count and unique ids.
    let pvd = std::fs::read_to_string(dir.path().join("particles.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), 3);
    let mut counts = Vec::new();
    for k in 0..3 {
        let path = dir.path().join(format!("particles_{k:05}.vtu"));
        let (points, temps) = read_vtu(&path);
        let ids = read_ids(&path);
        assert_eq!((temps.len(), ids.len()), (points, points));
        let mut sorted = ids.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), points, "ids unique in file {k}");
        counts.push(points);
    }
    println!(
        "pipe run: particles per VTK file {counts:?}, fed {fed:.4} kg/m, drained {drained:.4} kg/m"
    );
    assert!(
        counts[0] != counts[1] || counts[1] != counts[2],
        "{counts:?}"
    );
}

/// The `id` array of a VTU file.
fn read_ids(path: &std::path::Path) -> Vec<u32> {
    vtu_array(path, "id")
        .1
        .chunks(4)
        .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

#[test]
fn a_fifo_as_case_file_is_refused_not_waited_on() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("case.toml");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    for verb in ["check", "run", "bench"] {
        let t = std::time::Instant::now();
        let err = stderr_of_failure(tool().arg(verb).arg(&fifo));
        assert!(
            err.contains("is not a regular file") && err.contains("case.toml"),
            "{verb}: {err}"
        );
        assert!(t.elapsed().as_secs() < 20, "{verb} waited");
    }
}

#[test]
fn bench_steps_are_bounded_by_the_substep_budget() {
    let t = std::time::Instant::now();
    let err = stderr_of_failure(tool().args([
        "bench",
        "--steps",
        "18446744073709551615",
        "examples/slab.toml",
    ]));
    assert!(
        err.contains("--steps 18446744073709551615") && err.contains("limits.max_substeps"),
        "{err}"
    );
    assert!(t.elapsed().as_secs() < 20);
}
