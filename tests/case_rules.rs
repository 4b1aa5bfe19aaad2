//! One test per case-file rule: each error names the key (and the line where it can).

use std::path::Path;

use sph_thermal::{Case, CaseError, Solver};

const GOOD: &str = r#"
[simulation]
dimension = 2
dx = 0.01
end_time = 1.0
energy_transport = true

[output]
fields = ["temperature"]

[domain]
lo = [0.0, 0.0]
hi = [0.2, 0.2]

[[phase]]
name = "oil"
type = "FLUID"
rho_0 = 850.0
temp_0 = 300.0
heat_cap = 2000.0
heat_cond = 0.13

[[phase]]
name = "housing"
type = "WALL"
rho_0 = 7850.0
temp_0 = 350.0
heat_cap = 470.0
heat_cond = 45.0
evolve_temp = true

[[region]]
phase = "oil"
shape = "box"
lo = [0.05, 0.05]
hi = [0.15, 0.15]

[[region]]
phase = "housing"
shape = "box"
lo = [0.0, 0.0]
hi = [0.2, 0.2]
shell = 4
"#;

fn load(src: &str) -> Result<Case, CaseError> {
    Case::from_toml(src, "case.toml", Path::new("."))
}

/// Loads `src` (the good case with one edit), expects an error, and returns its message after
/// checking that it names `key`.
fn error_naming(src: &str, key: &str) -> String {
    let err = match load(src).and_then(|c| Solver::new(c).map(|_| ())) {
        Ok(()) => panic!("case was accepted; expected an error about {key}"),
        Err(e) => e,
    };
    let msg = err.to_string();
    assert!(msg.contains(key), "error does not name `{key}`: {msg}");
    msg
}

fn edit(from: &str, to: &str) -> String {
    assert!(GOOD.contains(from), "{from}");
    GOOD.replacen(from, to, 1)
}

#[test]
fn the_good_case_loads() {
    let s = Solver::new(load(GOOD).unwrap()).unwrap();
    let info = s.setup_info();
    assert_eq!(info.particles_per_phase[0], ("oil".to_string(), 100));
    // 20 x 20 box shell of 4 layers minus the 12 x 12 hole.
    assert_eq!(
        info.particles_per_phase[1],
        ("housing".to_string(), 400 - 144)
    );
}

#[test]
fn temperature_output_needs_energy_transport() {
    let src = edit("energy_transport = true", "energy_transport = false");
    let msg = error_naming(&src, "output.fields");
    assert!(
        msg.contains("energy_transport") && msg.contains("case.toml:9:"),
        "{msg}"
    );
}

#[test]
fn temperature_rate_output_needs_energy_transport() {
    let src = edit("energy_transport = true", "energy_transport = false").replace(
        "fields = [\"temperature\"]",
        "fields = [\"density\", \"temperature_rate\"]",
    );
    let msg = error_naming(&src, "output.fields");
    assert!(msg.contains("temperature_rate"), "{msg}");
}

#[test]
fn evolve_temp_on_fluid_is_rejected() {
    let src = edit("heat_cond = 0.13", "heat_cond = 0.13\nevolve_temp = true");
    let msg = error_naming(&src, "phase[0].evolve_temp");
    assert!(
        msg.contains("FLUID") && msg.contains("WALL and MOVINGWALL"),
        "{msg}"
    );
}

#[test]
fn unknown_key_is_rejected_with_its_line() {
    let src = edit(
        "heat_cond = 0.13",
        "heat_cond = 0.13\nheat_conductivity = 0.2",
    );
    let msg = error_naming(&src, "heat_conductivity");
    assert!(msg.contains("line 22"), "{msg}");
}

#[test]
fn missing_key_is_rejected() {
    let src = edit("dx = 0.01\n", "");
    error_naming(&src, "dx");
}

#[test]
fn non_positive_values_are_rejected() {
    for (from, to, key) in [
        ("dx = 0.01", "dx = 0.0", "simulation.dx"),
        ("dx = 0.01", "dx = -0.01", "simulation.dx"),
        ("rho_0 = 850.0", "rho_0 = 0.0", "phase[0].rho_0"),
        ("heat_cap = 2000.0", "heat_cap = -5.0", "phase[0].heat_cap"),
        ("heat_cond = 45.0", "heat_cond = 0.0", "phase[1].heat_cond"),
        ("temp_0 = 300.0", "temp_0 = 0.0", "phase[0].temp_0"),
        ("temp_0 = 350.0", "temp_0 = -20.0", "phase[1].temp_0"),
        ("end_time = 1.0", "end_time = 0.0", "simulation.end_time"),
    ] {
        let msg = error_naming(&edit(from, to), key);
        assert!(msg.contains("case.toml:"), "no location: {msg}");
    }
}

#[test]
fn phase_names_must_be_identifiers() {
    let msg = error_naming(
        &edit("name = \"oil\"", "name = \"hot oil\""),
        "phase[0].name",
    );
    assert!(msg.contains("identifier"), "{msg}");
    error_naming(
        &edit("name = \"housing\"", "name = \"oil\""),
        "phase[1].name",
    );
}

#[test]
fn regions_must_name_known_phases() {
    let msg = error_naming(
        &edit("phase = \"oil\"", "phase = \"water\""),
        "region[0].phase",
    );
    assert!(
        msg.contains("\"water\"") && msg.contains("oil, housing"),
        "{msg}"
    );
}

#[test]
fn a_case_without_particles_is_rejected() {
    // A region outside the domain.
    let src = edit(
        "lo = [0.05, 0.05]\nhi = [0.15, 0.15]",
        "lo = [0.5, 0.5]\nhi = [0.6, 0.6]",
    );
    error_naming(&src, "region[0]");
    // A region too small to hold a lattice point.
    let src = edit(
        "lo = [0.05, 0.05]\nhi = [0.15, 0.15]",
        "lo = [0.051, 0.051]\nhi = [0.052, 0.052]",
    );
    let msg = error_naming(&src, "region[0]");
    assert!(msg.contains("no particles"), "{msg}");
    // No regions at all.
    let cut = GOOD.find("[[region]]").unwrap();
    error_naming(&GOOD[..cut], "region");
}

#[test]
fn shape_keys_are_checked() {
    let msg = error_naming(
        &edit("shell = 4", "shell = 4\nradius = 0.1"),
        "region[1].radius",
    );
    assert!(msg.contains("box"), "{msg}");
    error_naming(
        &edit("hi = [0.15, 0.15]", "hi = [0.15, 0.15, 0.1]"),
        "region[0].hi",
    );
    error_naming(&edit("shell = 4", "shell = 0"), "region[1].shell");
}

#[test]
fn bad_expressions_and_periodic_lengths_are_rejected() {
    let src = edit("shell = 4", "shell = 4\ntemp_init = \"300 + bogus(x)\"");
    error_naming(&src, "region[1].temp_init");
    let src = edit(
        "hi = [0.2, 0.2]\n",
        "hi = [0.2, 0.2]\nperiodic = [true, false]\n",
    )
    .replace("dx = 0.01", "dx = 0.03");
    error_naming(&src, "domain.periodic");
}

#[test]
fn cli_refuses_a_bad_case_without_writing_output() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("bad.toml");
    std::fs::write(&case, edit("heat_cond = 0.13", "heat_cond = -1.0")).unwrap();
    let out = dir.path().join("out");
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_sph-thermal"))
        .args([
            "run",
            "-q",
            case.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("phase[0].heat_cond"), "{stderr}");
    assert!(!out.exists(), "a refused case must not create output");
}

#[test]
fn fluid_dynamics_keys_are_checked() {
    // Fluid keys without fluid_dynamics, and a missing speed of sound with it.
    let msg = error_naming(
        &edit(
            "energy_transport = true",
            "energy_transport = true\ngravity = [0.0, -9.81]",
        ),
        "simulation.gravity",
    );
    assert!(msg.contains("fluid_dynamics"), "{msg}");
    error_naming(
        &edit(
            "energy_transport = true",
            "energy_transport = true\nfluid_dynamics = true",
        ),
        "simulation.sound_speed",
    );
    // dyn_visc on a wall, a law that is negative at temp_0, and a malformed law.
    let msg = error_naming(
        &edit("heat_cond = 45.0", "heat_cond = 45.0\ndyn_visc = 0.1"),
        "phase[1].dyn_visc",
    );
    assert!(msg.contains("FLUID"), "{msg}");
    let msg = error_naming(
        &edit(
            "heat_cond = 0.13",
            "heat_cond = 0.13\ndyn_visc = { polynomial = [1.0, -0.01] }",
        ),
        "phase[0].dyn_visc",
    );
    assert!(msg.contains("temp_0"), "{msg}");
    let msg = error_naming(
        &edit("heat_cond = 0.13", "heat_cond = 0.13\ndyn_visc = { polynomial = [1.0], sutherland = { mu_ref = 1.0, t_ref = 300.0, s = 100.0 } }"),
        "phase[0].dyn_visc",
    );
    assert!(msg.contains("one of them"), "{msg}");
    // energy_every: an integer 1 ..= 1000 or "auto", only with fluid dynamics and an energy
    // equation.
    let fluid = "energy_transport = true\nfluid_dynamics = true\nref_velocity = 0.1";
    for (bad, says) in [
        ("0", "outside 1 ..= 1000"),
        ("1001", "outside"),
        ("2.5", "2.5 is not a whole number of fluid steps"),
        ("\"often\"", "\"often\" is not allowed"),
    ] {
        let msg = error_naming(
            &edit(
                "energy_transport = true",
                &format!("{fluid}\nenergy_every = {bad}"),
            ),
            "energy_every",
        );
        assert!(msg.contains(says), "{msg}");
    }
    let msg = error_naming(
        &edit(
            "energy_transport = true",
            "energy_transport = true\nenergy_every = 10",
        ),
        "simulation.energy_every",
    );
    assert!(msg.contains("fluid_dynamics"), "{msg}");
    let msg = error_naming(
        &edit(
            "energy_transport = true\n\n[output]\nfields = [\"temperature\"]",
            "energy_transport = false\nfluid_dynamics = true\nref_velocity = 0.1\nenergy_every = 10\n\n[output]",
        ),
        "simulation.energy_every",
    );
    assert!(msg.contains("energy_transport is false"), "{msg}");
    load(&edit(
        "energy_transport = true",
        &format!("{fluid}\nenergy_every = 10"),
    ))
    .unwrap();
    // A good law loads.
    load(&edit("heat_cond = 0.13", "heat_cond = 0.13\ndyn_visc = { sutherland = { mu_ref = 1.0e-3, t_ref = 300.0, s = 100.0 } }")).unwrap();
}

#[test]
fn a_speed_of_sound_too_low_for_the_column_is_refused_at_set_up() {
    // 0.2 m of water at rest: with c0 = 0.3 m/s the Tait start compresses its bottom by +104 %,
    // which would stop the first step; the error says so and gives the speed it needs.
    let case = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/cases/collapse_2d.toml"),
    )
    .unwrap();
    let low = case.replace("sound_speed = 2.5", "sound_speed = 0.3");
    assert_ne!(low, case);
    let msg = error_naming(&low, "simulation.sound_speed");
    println!("{msg}");
    // 10 sqrt(g H) with H = 0.195 m (the deepest particle's centre below the surface).
    let needed = format!("{:.3} m/s", 10.0 * (9.81f64 * 0.195).sqrt());
    for part in ["0.3 m/s", "\"water\"", "+104.5 %", "30 %", needed.as_str()] {
        assert!(msg.contains(part), "{part:?} missing: {msg}");
    }
    // The case as it is (2.5 m/s, +18 % at the start) sets up: it fails later, in the run.
    Solver::new(load(&case).unwrap()).unwrap();
}

#[test]
fn motion_keys_are_checked() {
    let fluid = "energy_transport = true\nfluid_dynamics = true\nsound_speed = 10.0";
    let moving = |motion: &str| {
        edit("energy_transport = true", fluid).replace(
            "type = \"WALL\"",
            &format!("type = \"MOVINGWALL\"\nmotion = {motion}"),
        )
    };
    // Motion on a fixed WALL, and motion without the fluid solver.
    let msg = error_naming(
        &edit("energy_transport = true", fluid).replace(
            "evolve_temp = true",
            "evolve_temp = true\nmotion = { translation = { velocity = [1.0, 0.0] } }",
        ),
        "phase[1].motion",
    );
    assert!(msg.contains("MOVINGWALL"), "{msg}");
    let msg = error_naming(
        &GOOD.replace(
            "type = \"WALL\"",
            "type = \"MOVINGWALL\"\nmotion = { rotation = { center = [0.1, 0.1], rpm = 60.0 } }",
        ),
        "phase[1].motion",
    );
    assert!(msg.contains("fluid_dynamics"), "{msg}");
    // Wrong vector length, a 2D rotation about x, table rows of the wrong width or going back
    // in time, a table with both rows and a file, a table file that does not exist.
    let msg = error_naming(
        &moving("{ translation = { velocity = [1.0, 0.0, 0.0] } }"),
        "phase[1].motion.translation.velocity",
    );
    assert!(msg.contains("expected 2"), "{msg}");
    error_naming(
        &moving("{ rotation = { center = [0.1, 0.1], rpm = 60.0, axis = \"x\" } }"),
        "phase[1].motion.rotation.axis",
    );
    let msg = error_naming(
        &moving("{ table = { rows = [[0.0, 0.0, 0.0, 0.0], [1.0, 0.1, 0.0]] } }"),
        "phase[1].motion.table.rows[1]",
    );
    assert!(msg.contains("expected 4"), "{msg}");
    let msg = error_naming(
        &moving("{ table = { rows = [[0.0, 0.0, 0.0, 0.0], [0.0, 0.1, 0.0, 0.0]] } }"),
        "phase[1].motion.table.rows[1]",
    );
    assert!(msg.contains("increase"), "{msg}");
    error_naming(
        &moving("{ table = { rows = [[0.0, 0.0, 0.0, 0.0]], file = \"poses.csv\" } }"),
        "phase[1].motion.table",
    );
    error_naming(
        &moving("{ table = { file = \"no_such_poses.csv\" } }"),
        "phase[1].motion.table.file",
    );
    // Good motions load.
    for m in [
        "{ translation = { velocity = [0.1, 0.0] } }",
        "{ rotation = { center = [0.1, 0.1], rpm = 60.0 } }",
        "{ table = { center = [0.1, 0.1], rows = [[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.01, 90.0]] } }",
    ] {
        load(&moving(m)).unwrap_or_else(|e| panic!("{m}: {e}"));
    }
}

#[test]
fn a_pose_table_is_read_from_csv() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("poses.csv"),
        "t,dx,dy,angle\n0.0,0.0,0.0,0.0\n1.0,0.02,0.0,90.0\n",
    )
    .unwrap();
    let src = edit(
        "energy_transport = true",
        "energy_transport = true\nfluid_dynamics = true\nsound_speed = 10.0",
    )
    .replace(
        "type = \"WALL\"",
        "type = \"MOVINGWALL\"\nmotion = { table = { center = [0.1, 0.1], file = \"poses.csv\" } }",
    );
    let case = Case::from_toml(&src, "case.toml", dir.path()).unwrap();
    let Some(sph_thermal::case::Motion::Table {
        time,
        offset,
        angle,
        ..
    }) = &case.phases[1].motion
    else {
        panic!("expected a table motion");
    };
    assert_eq!(time, &[0.0, 1.0]);
    assert_eq!(offset[1], [0.02, 0.0, 0.0]);
    assert!((angle[1] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    // A bad number names the line and column.
    std::fs::write(
        dir.path().join("poses.csv"),
        "t,dx,dy,angle\n0.0,0.0,zero,0.0\n",
    )
    .unwrap();
    let err = Case::from_toml(&src, "case.toml", dir.path())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("phase[1].motion.table.file") && err.contains("line 2"),
        "{err}"
    );
}
