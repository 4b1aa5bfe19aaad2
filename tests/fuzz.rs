//! The project's own fuzzing, on stable Rust, bounded in time so CI runs it: case files
//! (mutated examples and generated ones) through validation and set-up, STL files (mutated
//! bytes of the example gear) through reading, checking, filling and mapping, serialised FMU states
//! (truncated, bit-flipped, random, edited and re-checksummed) through restore, and random FMI
//! call sequences through the exported functions.
//!
//! Every input runs on a worker thread under a deadline and inside `catch_unwind`; the suite
//! counts inputs, refusals, panics and hangs, prints the counts and asserts there are no
//! panics or hangs and that every refusal is a clear message (non-empty, bounded, no runaway
//! digits). Inputs that once failed live in `tests/fuzz_corpus/` and are replayed first; a new
//! failure is written to `target/fuzz-failures/` for the corpus.
//!
//! `SPH_FUZZ_SECONDS` sets the time per target (default 12 s); `SPH_FUZZ_SEED` the seed
//! (default fixed, so CI is reproducible).

use std::ffi::CString;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use sph_thermal::case::Case;
use sph_thermal::fmi2::exports::*;
use sph_thermal::fmi2::fmu_state;
use sph_thermal::fmi2::instance::FmuState;
use sph_thermal::fmi2::model_description::guid;
use sph_thermal::fmi2::types::*;
use sph_thermal::Solver;

mod common;
use common::fmi::*;

use fmi2Status::*;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Time one input may take before it counts as a hang.
const DEADLINE: Duration = Duration::from_secs(20);

fn budget() -> Duration {
    let s = std::env::var("SPH_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(12.0);
    Duration::from_secs_f64(s)
}

fn rng() -> fastrand::Rng {
    let seed = std::env::var("SPH_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20261216);
    fastrand::Rng::with_seed(seed)
}

/// Small budgets so that any accepted input runs in moments: the fuzz cases are judged on
/// how they fail, not on big runs. (Each target is its own process under nextest; under
/// cargo test they share these values, which all targets want alike.)
fn small_limits() {
    std::env::set_var("SPH_THERMAL_MAX_PARTICLES", "20000");
    std::env::set_var("SPH_THERMAL_MAX_SUBSTEPS", "20000");
}

/// What one input did.
#[derive(Debug, Clone, PartialEq)]
enum Outcome {
    Accepted,
    Refused(String),
}

#[derive(Debug, Default)]
struct Tally {
    inputs: u64,
    accepted: u64,
    refused: u64,
    panics: Vec<String>,
    hangs: Vec<String>,
    unclear: Vec<String>,
}

impl Tally {
    fn report(&self, target: &str) {
        println!(
            "fuzz {target}: {} inputs, {} accepted, {} refused, {} panics, {} hangs, {} unclear messages",
            self.inputs,
            self.accepted,
            self.refused,
            self.panics.len(),
            self.hangs.len(),
            self.unclear.len()
        );
        for p in self
            .panics
            .iter()
            .chain(&self.hangs)
            .chain(&self.unclear)
            .take(5)
        {
            println!("  {p}");
        }
        assert!(
            self.panics.is_empty(),
            "{target}: panics: {:?}",
            self.panics
        );
        assert!(self.hangs.is_empty(), "{target}: hangs: {:?}", self.hangs);
        assert!(
            self.unclear.is_empty(),
            "{target}: unclear: {:?}",
            self.unclear
        );
        assert!(self.inputs > 0);
    }
}

/// Why a refusal message is not clear, if it is not: empty, huge, or printing a number with
/// more than 40 digits that the input did not hold (the TOML parser quotes the input's own
/// line, which is fair; `1e308` printed as 309 digits is not).
fn unclear(msg: &str, input: &[u8]) -> Option<&'static str> {
    if msg.trim().is_empty() {
        return Some("empty");
    }
    if msg.len() > 4000 {
        return Some("longer than 4000 bytes");
    }
    let input = String::from_utf8_lossy(input);
    let runaway = msg
        .split(|c: char| !c.is_ascii_digit())
        .any(|run| run.len() > 40 && !input.contains(run));
    runaway.then_some("a number of more than 40 digits")
}

/// Keeps a failing input where a developer finds it, for `tests/fuzz_corpus/`.
fn keep_failure(target: &str, n: u64, input: &[u8]) -> PathBuf {
    let dir = Path::new(ROOT).join("target/fuzz-failures").join(target);
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join(format!("{n:06}"));
    let _ = std::fs::write(&path, input);
    path
}

/// Runs `f` on a worker thread (a 256 KiB stack, as a host's might be) under the deadline,
/// catching panics; records the outcome. `input` is what to keep if it fails.
fn trial(
    tally: &mut Tally,
    target: &str,
    input: &[u8],
    f: impl FnOnce() -> Outcome + Send + 'static,
) {
    tally.inputs += 1;
    let (tx, rx) = mpsc::channel();
    let spawned = std::thread::Builder::new()
        .stack_size(256 << 10)
        .spawn(move || {
            let r = catch_unwind(AssertUnwindSafe(f));
            let _ = tx.send(r.map_err(|p| {
                p.downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "panic".into())
            }));
        });
    if spawned.is_err() {
        tally.hangs.push("could not start a worker thread".into());
        return;
    }
    match rx.recv_timeout(DEADLINE) {
        Ok(Ok(Outcome::Accepted)) => tally.accepted += 1,
        Ok(Ok(Outcome::Refused(msg))) => {
            tally.refused += 1;
            if let Some(why) = unclear(&msg, input) {
                let kept = keep_failure(target, tally.inputs, input);
                tally
                    .unclear
                    .push(format!("{why}: {:.200} ({})", msg, kept.display()));
            }
        }
        Ok(Err(p)) => {
            let kept = keep_failure(target, tally.inputs, input);
            tally.panics.push(format!("{p} ({})", kept.display()));
        }
        Err(_) => {
            // A disconnect without a message is a panic that killed the sender; a timeout
            // is a hang. Either way the input is kept.
            let kept = keep_failure(target, tally.inputs, input);
            tally.hangs.push(format!(
                "no answer within {DEADLINE:?} ({})",
                kept.display()
            ));
        }
    }
}

// ---------------------------------------------------------------------------------------
// Case files

const SEEDS: [&str; 6] = [
    "examples/slab.toml",
    "examples/emotor_cooling.toml",
    "examples/composite_slab.toml",
    "tests/cases/rotor_2d.toml",
    "tests/cases/collapse_2d.toml",
    "tests/cases/pipe_2d.toml",
];

/// Values that have broken parsers and solvers before.
const NUMBERS: [&str; 22] = [
    "0",
    "-0.0",
    "-1",
    "1",
    "2",
    "3",
    "4",
    "1e308",
    "-1e308",
    "5e-324",
    "1e-9",
    "1e9",
    "nan",
    "inf",
    "-inf",
    "9223372036854775807",
    "-9223372036854775808",
    "0.5",
    "1e-300",
    "65536",
    "1e16",
    "0.001",
];

const STRINGS: [&str; 10] = [
    "\"\"",
    "\"../../x.csv\"",
    "\"/etc/passwd\"",
    "\"FLUID\"",
    "\"WALL\"",
    "\"x\"",
    "\"300 + sin(2*pi*x)\"",
    "\"((((((((((((((((((((((((((((((((((((((((1))))))))))))))))))))))))))))))))))))))))\"",
    "\"1/0\"",
    "\"\\u0000\"",
];

/// Byte ranges of the numbers in `text` (runs of digits, signs, dots and exponents).
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            || ((b[i] == b'-' || b[i] == b'.') && i + 1 < b.len() && b[i + 1].is_ascii_digit());
        let after_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && !after_word {
            let s = i;
            i += 1;
            while i < b.len()
                && (b[i].is_ascii_digit() || matches!(b[i], b'.' | b'e' | b'E' | b'-' | b'+'))
            {
                i += 1;
            }
            spans.push((s, i));
        } else {
            i += 1;
        }
    }
    spans
}

fn mutate_case(rng: &mut fastrand::Rng, text: &str) -> String {
    let mut t = text.to_string();
    for _ in 0..rng.usize(1..4) {
        match rng.u8(0..8) {
            // A number replaced by an extreme one.
            0..=2 => {
                let spans = number_spans(&t);
                if let Some(&(a, b)) = spans.get(rng.usize(0..spans.len().max(1))) {
                    t.replace_range(a..b, NUMBERS[rng.usize(0..NUMBERS.len())]);
                }
            }
            // A string replaced.
            3 => {
                let quotes: Vec<usize> = t.match_indices('"').map(|m| m.0).collect();
                if quotes.len() >= 2 {
                    let k = rng.usize(0..quotes.len() / 2) * 2;
                    let (a, b) = (quotes[k], quotes[k + 1] + 1);
                    t.replace_range(a..b, STRINGS[rng.usize(0..STRINGS.len())]);
                }
            }
            // A line deleted or duplicated.
            4 | 5 => {
                let mut lines: Vec<&str> = t.lines().collect();
                if !lines.is_empty() {
                    let k = rng.usize(0..lines.len());
                    if rng.bool() {
                        lines.remove(k);
                    } else {
                        lines.insert(k, lines[k]);
                    }
                }
                t = lines.join("\n");
            }
            // Cut short.
            6 => {
                let mut at = rng.usize(0..t.len().max(1));
                while !t.is_char_boundary(at) {
                    at -= 1;
                }
                t.truncate(at);
            }
            // A key added that the schema may not know, or a limits table.
            _ => {
                let extra = [
                    "\n[limits]\nmax_particles = 0\n",
                    "\n[output]\nvtk_interval = 1e-9\n",
                    "\nshell = 70000\n",
                    "\n[[phase]]\nname = \"extra\"\ntype = \"WALL\"\nrho_0 = 1.0\ntemp_0 = 1.0\nheat_cap = 1.0\nheat_cond = 1.0\n",
                    "\n[[region]]\nshape = \"sphere\"\nphase = \"oil\"\ncenter = [0.0, 0.0]\nradius = 1e300\n",
                ];
                t.push_str(extra[rng.usize(0..extra.len())]);
            }
        }
    }
    t
}

/// A case made from scratch: random dimension, spacing, domain, phases and regions.
fn generated_case(rng: &mut fastrand::Rng) -> String {
    let dim = if rng.u8(0..4) == 0 { 3 } else { 2 };
    let pick = |rng: &mut fastrand::Rng, xs: &[f64]| xs[rng.usize(0..xs.len())];
    let dx = pick(rng, &[1e-3, 2e-3, 5e-3, 1e-2, 1e-9, 1.0, 1e-4]);
    let size = pick(rng, &[0.01, 0.02, 0.05, 1.0, 100.0, 1e6, 1e-12]);
    let v = |x: f64| vec![x; dim];
    let mut t = format!(
        "[simulation]\ndimension = {dim}\ndx = {dx:e}\nend_time = {}\nenergy_transport = {}\n",
        pick(rng, &[1.0, 10.0, 1e-6, 1e9]),
        rng.u8(0..5) > 0
    );
    if rng.u8(0..4) == 0 {
        t += &format!(
            "fluid_dynamics = true\nsound_speed = {}\ngravity = {:?}\n",
            pick(rng, &[1.0, 10.0, 50.0, 1e-3]),
            {
                let mut g = v(0.0);
                g[dim - 1] = -9.81;
                g
            }
        );
    }
    t += &format!("[domain]\nlo = {:?}\nhi = {:?}\n", v(0.0), v(size));
    let kinds = ["FLUID", "WALL", "MOVINGWALL"];
    let phases = rng.usize(1..4);
    for p in 0..phases {
        let kind = kinds[rng.usize(0..if p == 0 { 1 } else { 2 })];
        t += &format!(
            "[[phase]]\nname = \"p{p}\"\ntype = \"{kind}\"\nrho_0 = {}\ntemp_0 = {}\nheat_cap = {}\nheat_cond = {}\n",
            pick(rng, &[1000.0, 1.0, 1e4]),
            pick(rng, &[300.0, 1.0, 5000.0]),
            pick(rng, &[1000.0, 1.0, 1e5]),
            pick(rng, &[0.1, 1.0, 400.0, 1e8]),
        );
        if kind == "WALL" && rng.bool() {
            t += "evolve_temp = true\n";
        }
    }
    let moving = t.contains("fluid_dynamics = true");
    for _ in 0..rng.usize(1..4) {
        let p = rng.usize(0..phases);
        let a = size * pick(rng, &[0.0, 0.1, 0.25]);
        let b = size * pick(rng, &[0.5, 0.75, 1.0, 2.0]);
        t += &match rng.u8(0..3) {
            0 => format!(
                "[[region]]\nphase = \"p{p}\"\nshape = \"box\"\nlo = {:?}\nhi = {:?}\n",
                v(a),
                v(b)
            ),
            1 => format!(
                "[[region]]\nphase = \"p{p}\"\nshape = \"sphere\"\ncenter = {:?}\nradius = {}\nshell = {}\n",
                v(0.5 * size),
                b * 0.4,
                rng.u32(1..4)
            ),
            _ => format!(
                "[[region]]\nphase = \"p{p}\"\nshape = \"box\"\nlo = {:?}\nhi = {:?}\ntemp_init = \"300 + 10*x\"\n",
                v(a),
                v(b)
            ),
        };
    }
    // Inlets (and an outlet) of any size and place: buffers that overlap, leave the
    // domain, pass the budget alone or together, sit inside a region or off its lattice.
    if moving || rng.u8(0..8) == 0 {
        for k in 0..rng.usize(0..3) {
            let mut c = v(size * pick(rng, &[0.5, 0.25, 0.9, 0.0, 1.5]));
            c[dim - 1] =
                size * pick(rng, &[0.9, 0.5, 0.75, 1.0]) + dx * pick(rng, &[0.0, 0.5, 0.25]);
            let mut normal = v(0.0);
            normal[dim - 1] = pick(rng, &[-1.0, 1.0, 0.0]);
            normal[0] += pick(rng, &[0.0, 0.0, 0.3, 1e-300]);
            let w = size * pick(rng, &[0.1, 0.3, 1e-6, 1e3, 0.02]);
            let patch = if dim == 2 {
                format!("width = {w}\n")
            } else if rng.bool() {
                format!("radius = {}\n", 0.5 * w)
            } else {
                format!("width = {w}\nheight = {w}\nwidth_axis = [1.0, 0.0, 0.0]\n")
            };
            t += &format!(
                "[[inlet]]\nname = \"in{k}\"\nphase = \"p0\"\ncenter = {c:?}\nnormal = {normal:?}\n{patch}mass_flow = {}\ntemperature = {}\n{}",
                pick(rng, &[0.01, 0.0, 1.0, 1e6]),
                pick(rng, &[300.0, 0.0, 1e5]),
                if rng.u8(0..3) == 0 {
                    format!("layers = {}\n", rng.i64(-1..25))
                } else {
                    String::new()
                }
            );
        }
        if rng.bool() {
            t += &format!(
                "[[outlet]]\nname = \"out\"\nlo = {:?}\nhi = {:?}\n",
                v(0.0),
                v(size * pick(rng, &[0.1, 0.5, 1.0]))
            );
        }
        if rng.u8(0..3) == 0 {
            t += &format!(
                "[limits]\nmax_bytes = {}\n",
                pick(rng, &[1e5, 1e6, 1e7, 1e3])
            );
        }
    }
    t
}

/// Validates, sets up and plans the case, and advances it a little when it sets up.
fn try_case(text: String, base: PathBuf) -> Outcome {
    let case = match Case::from_toml(&text, "<fuzz>", &base) {
        Ok(c) => c,
        Err(e) => return Outcome::Refused(e.to_string()),
    };
    let mut solver = match Solver::new(case) {
        Ok(s) => s,
        Err(e) => return Outcome::Refused(e.to_string()),
    };
    if let Err(e) = sph_thermal::run::plan(&solver) {
        return Outcome::Refused(e.to_string());
    }
    let end = solver.case().simulation.end_time;
    let start = solver.case().simulation.start_time;
    let target = start + (end - start).min(10.0 * solver.stable_step()).min(1e-3);
    match solver.advance_to(target) {
        Ok(_) => match solver.monitors().first_non_finite() {
            None => Outcome::Accepted,
            // A monitor that is not finite after a step that reported success would be a
            // wrong answer: as loud as a panic.
            Some((c, v)) => panic!("monitor {c} = {v} after a successful step"),
        },
        Err(e) => Outcome::Refused(e.to_string()),
    }
}

#[test]
fn fuzz_case_files() {
    small_limits();
    let mut rng = rng();
    let mut tally = Tally::default();
    let seeds: Vec<(String, PathBuf)> = SEEDS
        .iter()
        .map(|p| {
            let path = Path::new(ROOT).join(p);
            (
                std::fs::read_to_string(&path).unwrap(),
                path.parent().unwrap().to_path_buf(),
            )
        })
        .collect();
    // The corpus first: every case that once broke something.
    let corpus = Path::new(ROOT).join("tests/fuzz_corpus/cases");
    let mut replayed = 0;
    for entry in std::fs::read_dir(&corpus).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let base = corpus.clone();
        let input = text.clone().into_bytes();
        trial(&mut tally, "cases", &input, move || try_case(text, base));
        replayed += 1;
    }
    assert!(replayed >= 10, "the corpus holds the issue's inputs");
    let t0 = Instant::now();
    while t0.elapsed() < budget() {
        let (text, base) = if rng.u8(0..3) == 0 {
            (generated_case(&mut rng), PathBuf::from(ROOT))
        } else {
            let (seed, base) = &seeds[rng.usize(0..seeds.len())];
            (mutate_case(&mut rng, seed), base.clone())
        };
        let input = text.clone().into_bytes();
        trial(&mut tally, "cases", &input, move || try_case(text, base));
    }
    println!("fuzz cases: {replayed} corpus inputs replayed");
    tally.report("cases");
}

// ---------------------------------------------------------------------------------------
// STL files

/// A small 3D case that fills `part.stl` (in `dir`) as a wall in oil and maps it.
fn stl_case(dir: &Path) -> (String, PathBuf) {
    let text = "[simulation]\ndimension = 3\ndx = 0.02\nend_time = 1.0\nenergy_transport = true\n\
        [domain]\nlo = [0.0, 0.0, 0.0]\nhi = [0.4, 0.4, 0.4]\n\
        [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 300.0\nheat_cap = 2000.0\nheat_cond = 0.15\n\
        [[phase]]\nname = \"part\"\ntype = \"WALL\"\nrho_0 = 7800.0\ntemp_0 = 400.0\nheat_cap = 500.0\nheat_cond = 40.0\n\
        [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0, 0.0]\nhi = [0.4, 0.4, 0.4]\n\
        [[region]]\nphase = \"part\"\nshape = \"stl\"\nfile = \"part.stl\"\nunits = \"mm\"\n\
        [[surface_output]]\nphase = \"part\"\ninterval = 0.5\n";
    (text.to_string(), dir.to_path_buf())
}

/// Mutates an STL file's bytes: bit flips, truncation or growth, a triangle count that lies,
/// coordinates replaced by values that have broken geometry code (NaN, inf, 1e38, subnormals,
/// a corner moved onto another).
fn mutate_stl(rng: &mut fastrand::Rng, base: &[u8]) -> Vec<u8> {
    let mut b = base.to_vec();
    let floats = [
        f32::NAN,
        f32::INFINITY,
        -f32::INFINITY,
        1e38,
        -1e38,
        1e-40,
        0.0,
        -0.0,
        1e6,
    ];
    for _ in 0..rng.usize(1..4) {
        match rng.u8(0..6) {
            0 => {
                let i = rng.usize(0..b.len());
                b[i] ^= 1 << rng.u8(0..8);
            }
            1 => b.truncate(rng.usize(0..b.len())),
            2 if b.len() >= 84 => {
                let n = [0u32, 1, 11, 13, u32::MAX, 1 << 30][rng.usize(0..6)];
                b[80..84].copy_from_slice(&n.to_le_bytes());
            }
            3 if b.len() > 84 + 50 => {
                // One coordinate of one triangle.
                let t = rng.usize(0..(b.len() - 84) / 50);
                let at = 84 + 50 * t + 12 + 4 * rng.usize(0..9);
                let x = floats[rng.usize(0..floats.len())];
                b[at..at + 4].copy_from_slice(&x.to_le_bytes());
            }
            4 if b.len() > 84 + 100 => {
                // A corner copied onto another (degenerate or flipped triangles).
                let t = rng.usize(0..(b.len() - 84) / 50);
                let (from, to) = (rng.usize(0..3), rng.usize(0..3));
                let start = 84 + 50 * t + 12;
                let v: Vec<u8> = b[start + 12 * from..start + 12 * from + 12].to_vec();
                b[start + 12 * to..start + 12 * to + 12].copy_from_slice(&v);
            }
            _ => {
                let extra = rng.usize(0..200);
                b.extend((0..extra).map(|_| rng.u8(..)));
            }
        }
    }
    b
}

/// An STL that is not one mutated gear: ASCII with upper-case keywords, tabs, a byte-order
/// mark or cut short; several shells, inward, crossing, nested or apart; parts far smaller
/// or larger than the spacing (all in millimetres, in the 0.4 m box of [`stl_case`]).
fn stl_variant(rng: &mut fastrand::Rng) -> Vec<u8> {
    use common::meshes::{cuboid, Mesh};
    let mut shells: Vec<Mesh> = Vec::new();
    for _ in 0..rng.usize(1..4) {
        let lo = [50.0, 100.0, 150.0, 190.0, 0.0][rng.usize(0..5)];
        let size = [60.0, 100.0, 1e-3, 1e-20, 39.0, 20.0][rng.usize(0..6)];
        let (v, mut f) = cuboid(
            [lo, lo, lo],
            [lo + size, lo + size, lo + size],
            rng.usize(1..3),
        );
        if rng.u8(0..3) == 0 {
            for t in &mut f {
                t.swap(1, 2);
            }
        }
        shells.push((v, f));
    }
    let (mut v, mut f) = (Vec::new(), Vec::new());
    for (sv, sf) in shells {
        let n = v.len() as u32;
        v.extend(sv);
        f.extend(sf.into_iter().map(|t| t.map(|i| i + n)));
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v.stl");
    if rng.bool() {
        common::meshes::write_binary(&path, &(v, f));
        return std::fs::read(&path).unwrap();
    }
    common::meshes::write_ascii(&path, &(v, f));
    let mut text = std::fs::read_to_string(&path).unwrap();
    match rng.u8(0..5) {
        0 => text = text.to_uppercase(),
        1 => text = text.replace(' ', "\t"),
        2 => text = format!("\u{feff}{text}"),
        3 => text.truncate(rng.usize(0..text.len())),
        _ => text = text.replace("vertex", "VERTEX").replace("\n", "\r\n"),
    }
    text.into_bytes()
}

#[test]
fn fuzz_stl_files() {
    small_limits();
    let mut rng = rng();
    let mut tally = Tally::default();
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read(Path::new(ROOT).join("examples/stl/spur_gear.stl")).unwrap();
    // The example gear (millimetres) inside a 0.4 m box; every later input a mutation of it.
    let t0 = Instant::now();
    let mut n = 0u64;
    while t0.elapsed() < budget() {
        n += 1;
        let sub = dir.path().join(format!("{n}"));
        std::fs::create_dir_all(&sub).unwrap();
        let bytes = match (n, rng.u8(0..4)) {
            (1, _) => base.clone(),
            (_, 0) => stl_variant(&mut rng),
            _ => mutate_stl(&mut rng, &base),
        };
        std::fs::write(sub.join("part.stl"), &bytes).unwrap();
        let (text, at) = stl_case(&sub);
        trial(&mut tally, "stl", &bytes, move || try_case(text, at));
        let _ = std::fs::remove_dir_all(&sub);
    }
    tally.report("stl");
}

// ---------------------------------------------------------------------------------------
// Serialised FMU states

/// Variables of the FMU of case `text`.
fn variable_count(text: &str) -> u32 {
    let case = Case::from_toml(text, "<fuzz>", Path::new(ROOT)).unwrap();
    sph_thermal::fmi2::variables::variables(&case).len() as u32
}

/// An instance of `text` stepped a little, and its state serialised.
fn stepped(text: &str, h: f64) -> (Fmu, fmi2Component, Vec<u8>) {
    let f = fmu_of(text);
    unsafe {
        let c = ready(&f, 0.0);
        assert_eq!(fmi2DoStep(c, 0.0, h, 1), fmi2OK);
        let bytes = serialized(c);
        (f, c, bytes)
    }
}

/// Every output of an instance (value references that are outputs read without error).
unsafe fn outputs(c: fmi2Component, n: u32) -> Vec<f64> {
    (0..n)
        .map(|vr| {
            let mut v = f64::NAN;
            let s = unsafe { fmi2GetReal(c, &vr, 1, &mut v) };
            if s == fmi2OK {
                v
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// Sets a random f64 somewhere in the state to an extreme value.
fn edit_state(rng: &mut fastrand::Rng, s: &mut FmuState) {
    let values = [
        f64::NAN,
        f64::INFINITY,
        -1.0,
        0.0,
        1e308,
        -1e308,
        5e-324,
        1e9,
    ];
    let x = values[rng.usize(0..values.len())];
    let pick = |rng: &mut fastrand::Rng, v: &mut Vec<f64>| {
        if !v.is_empty() {
            let k = rng.usize(0..v.len());
            v[k] = x;
        }
    };
    match rng.u8(0..10) {
        0 => s.time = x,
        1 => s.start_time = x,
        2 => s.stop_time = Some(x),
        3 => {
            if !s.materials.is_empty() {
                let k = rng.usize(0..s.materials.len());
                match rng.u8(0..3) {
                    0 => s.materials[k].temp_0 = x,
                    1 => s.materials[k].heat_cap = x,
                    _ => s.materials[k].heat_cond = x,
                }
            }
        }
        4 => pick(rng, &mut s.inputs),
        5 => pick(rng, &mut s.outputs),
        _ => {
            if let Some(snap) = &mut s.solver {
                match rng.u8(0..6) {
                    0 => snap.elapsed = x,
                    1 => pick(rng, &mut snap.wall_energy),
                    2 => pick(rng, &mut snap.heat_source),
                    3 => {
                        let n = snap.temp.len();
                        snap.temp.truncate(rng.usize(0..n.max(1)));
                    }
                    4 if !snap.inlets.is_empty() => {
                        let k = rng.usize(0..snap.inlets.len());
                        match rng.u8(0..3) {
                            0 => snap.inlets[k].mass_flow = x,
                            1 => snap.inlets[k].temperature = x,
                            _ => snap.inlets[k].mass = x,
                        }
                    }
                    _ => match &mut snap.kinematics {
                        Some(k) => match rng.u8(0..9) {
                            0 => pick(rng, &mut k.x),
                            1 => pick(rng, &mut k.vy),
                            2 => pick(rng, &mut k.rho),
                            3 => {
                                let n = k.id.len();
                                if n > 1 {
                                    k.id[rng.usize(0..n)] = k.id[rng.usize(0..n)];
                                }
                            }
                            4 => pick(rng, &mut k.mass),
                            5 if !k.phase.is_empty() => {
                                let n = k.phase.len();
                                k.phase[rng.usize(0..n)] = rng.u16(..);
                            }
                            6 if !k.buffer.is_empty() => {
                                let n = k.buffer.len();
                                k.buffer[rng.usize(0..n)] = rng.u16(0..4);
                            }
                            7 => k.next_id = rng.u32(..),
                            _ => k.id.push(u32::MAX),
                        },
                        None => pick(rng, &mut snap.temp),
                    },
                }
            }
        }
    }
}

#[test]
fn fuzz_serialised_states() {
    small_limits();
    let mut rng = rng();
    let mut tally = Tally::default();
    let emotor =
        std::fs::read_to_string(Path::new(ROOT).join("examples/emotor_cooling.toml")).unwrap();
    let rotor = std::fs::read_to_string(Path::new(ROOT).join("tests/cases/rotor_2d.toml")).unwrap();
    let pipe = std::fs::read_to_string(Path::new(ROOT).join("tests/cases/pipe_2d.toml")).unwrap();
    let t0 = Instant::now();
    let per_case = budget() / 3;
    for (text, h) in [(emotor, 5.0), (rotor, 0.01), (pipe, 0.01)] {
        let nvars = variable_count(&text);
        let (f, c, bytes) = stepped(&text, h);
        let g = guid(&text);
        let valid = fmu_state::deserialize(&g, &bytes).unwrap();
        let c_addr = c as usize;
        let before = unsafe { outputs(c, nvars) };
        let start = Instant::now();
        while start.elapsed() < per_case {
            let mut b = bytes.clone();
            match rng.u8(0..5) {
                0 => b.truncate(rng.usize(0..b.len())),
                1 => {
                    for _ in 0..rng.usize(1..8) {
                        let k = rng.usize(0..b.len() * 8);
                        b[k / 8] ^= 1 << (k % 8);
                    }
                }
                2 => {
                    let n = rng.usize(0..256);
                    b = (0..n).map(|_| rng.u8(..)).collect();
                }
                3 => b.extend((0..rng.usize(1..16)).map(|_| rng.u8(..))),
                _ => {
                    // Edited values under a valid checksum: only the value checks stand.
                    let mut s = valid.clone();
                    edit_state(&mut rng, &mut s);
                    b = fmu_state::serialize(&g, &s);
                }
            }
            let input = b.clone();
            let expected = before.clone();
            let good = bytes.clone();
            trial(&mut tally, "states", &input, move || unsafe {
                let c = c_addr as fmi2Component;
                let mut s: fmi2FMUstate = std::ptr::null_mut();
                let read =
                    fmi2DeSerializeFMUstate(c, b.as_ptr() as *const fmi2Byte, b.len(), &mut s);
                let outcome = if read != fmi2OK {
                    assert_eq!(read, fmi2Error, "never fatal");
                    Outcome::Refused("deserialise refused".into())
                } else {
                    let set = fmi2SetFMUstate(c, s);
                    fmi2FreeFMUstate(c, &mut s);
                    assert!(set == fmi2OK || set == fmi2Error, "never fatal: {set:?}");
                    if set == fmi2OK {
                        Outcome::Accepted
                    } else {
                        // Refused: the instance is as it was.
                        let now = outputs(c, nvars);
                        assert!(
                            now.iter()
                                .zip(&expected)
                                .all(|(a, b)| a == b || (a.is_nan() && b.is_nan())),
                            "a refused state changed the outputs"
                        );
                        Outcome::Refused("set refused".into())
                    }
                };
                // Either way the instance goes on: back to the saved state, one more step.
                let mut s: fmi2FMUstate = std::ptr::null_mut();
                assert_eq!(
                    fmi2DeSerializeFMUstate(
                        c,
                        good.as_ptr() as *const fmi2Byte,
                        good.len(),
                        &mut s
                    ),
                    fmi2OK
                );
                assert_eq!(fmi2SetFMUstate(c, s), fmi2OK);
                fmi2FreeFMUstate(c, &mut s);
                outcome
            });
            // Stop at the first failure: the instance may be left in any state.
            if !tally.panics.is_empty() || !tally.hangs.is_empty() {
                break;
            }
        }
        unsafe {
            let t = valid.time;
            assert_eq!(fmi2DoStep(c, t, h, 1), fmi2OK, "the instance still steps");
            fmi2FreeInstance(c);
        }
        drop(f);
    }
    println!("fuzz states: {:.1} s", t0.elapsed().as_secs_f64());
    tally.report("states");
}

// ---------------------------------------------------------------------------------------
// FMI call sequences

/// One random exported call with random (sometimes absurd) arguments; returns its status.
unsafe fn random_call(
    rng: &mut fastrand::Rng,
    c: fmi2Component,
    t: &mut f64,
    n: u32,
    maps: &Path,
) -> fmi2Status {
    let reals = [
        0.0,
        -1.0,
        f64::NAN,
        f64::INFINITY,
        1e308,
        300.0,
        350.0,
        1e-300,
        5.0,
        1e5,
    ];
    let x = reals[rng.usize(0..reals.len())];
    let vr = if rng.u8(0..8) == 0 {
        n + rng.u32(0..3)
    } else {
        rng.u32(0..n)
    };
    unsafe {
        match rng.u8(0..19) {
            0 => fmi2SetupExperiment(c, rng.i32(0..2), 0.0, *t, rng.i32(0..2), *t + x.abs()),
            1 => fmi2EnterInitializationMode(c),
            2 => fmi2ExitInitializationMode(c),
            3 => {
                let mut v = 0.0;
                fmi2GetReal(c, &vr, 1, &mut v)
            }
            4 | 5 => fmi2SetReal(c, &vr, 1, &x),
            6..=8 => {
                let h = [1e-3, 0.01, 0.1, 1e300, -1.0, 0.0, f64::NAN, 1e-12][rng.usize(0..8)];
                let s = fmi2DoStep(c, *t, h, 1);
                if s == fmi2OK {
                    *t += h;
                }
                s
            }
            9 => fmi2Reset(c),
            10 => fmi2Terminate(c),
            11 => {
                let mut s: fmi2FMUstate = std::ptr::null_mut();
                let got = fmi2GetFMUstate(c, &mut s);
                if got == fmi2OK {
                    let set = fmi2SetFMUstate(c, s);
                    fmi2FreeFMUstate(c, &mut s);
                    set
                } else {
                    got
                }
            }
            12 => {
                let mut v = 0;
                fmi2GetInteger(c, &vr, 1, &mut v)
            }
            13 => {
                let mut s = fmi2Status::fmi2OK;
                fmi2GetStatus(c, rng.i32(0..5), &mut s)
            }
            14 => fmi2CancelStep(c),
            // The maps' folder (its value reference is the first after the Reals): a good
            // one, one shared by name, none, a bad one, and a call that mixes good and bad.
            16 => {
                let dirs = [
                    CString::new(maps.to_str().unwrap()).unwrap(),
                    CString::new("").unwrap(),
                    CString::new("/proc/no/such/folder").unwrap(),
                ];
                let d = &dirs[rng.usize(0..dirs.len())];
                let bad = [0xffu8, 0];
                let values = [d.as_ptr(), bad.as_ptr() as *const std::ffi::c_char];
                let k = rng.usize(1..3);
                fmi2SetString(c, [n, n].as_ptr(), k, values.as_ptr())
            }
            17 => {
                // Two values, the second perhaps refused: all or nothing.
                let y = reals[rng.usize(0..reals.len())];
                let other = rng.u32(0..n);
                fmi2SetReal(c, [vr, other].as_ptr(), 2, [x, y].as_ptr())
            }
            _ => {
                let mut v = 0.0;
                fmi2GetRealStatus(c, rng.i32(0..5), &mut v)
            }
        }
    }
}

/// The call sequences' case with a surface map (its STL is written into each FMU).
const MAPPED: &str = "<a block in oil, mapped>";

fn mapped_case() -> String {
    "[simulation]\ndimension = 3\ndx = 0.02\nend_time = 10.0\nenergy_transport = true\n\
        [domain]\nlo = [0.0, 0.0, 0.0]\nhi = [0.2, 0.2, 0.2]\n\
        [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 300.0\nheat_cap = 2000.0\nheat_cond = 0.15\n\
        [[phase]]\nname = \"block\"\ntype = \"WALL\"\nrho_0 = 7800.0\ntemp_0 = 400.0\nheat_cap = 500.0\nheat_cond = 40.0\n\
        [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0, 0.0]\nhi = [0.2, 0.2, 0.2]\n\
        [[region]]\nphase = \"block\"\nshape = \"stl\"\nfile = \"block.stl\"\n\
        [[surface_output]]\nphase = \"block\"\ninterval = 0.01\n"
        .to_string()
}

static CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
static REFUSED_CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

#[test]
fn fuzz_fmi_call_sequences() {
    small_limits();
    let mut rng = rng();
    let mut tally = Tally::default();
    let cases = [
        "examples/emotor_cooling.toml",
        "tests/cases/rotor_2d.toml",
        "tests/cases/pipe_2d.toml",
        MAPPED,
    ];
    let t0 = Instant::now();
    while t0.elapsed() < budget() {
        let path = cases[rng.usize(0..cases.len())];
        let text = if path == MAPPED {
            mapped_case()
        } else {
            std::fs::read_to_string(Path::new(ROOT).join(path)).unwrap()
        };
        let n = if path == MAPPED {
            let dir = tempfile::tempdir().unwrap();
            common::meshes::write_binary(
                &dir.path().join("block.stl"),
                &common::meshes::cuboid([0.05; 3], [0.13, 0.15, 0.11], 2),
            );
            let case = Case::from_toml(&text, "<fuzz>", dir.path()).unwrap();
            sph_thermal::fmi2::variables::variables(&case).len() as u32
        } else {
            variable_count(&text)
        };
        let seed = rng.u64(..);
        let input = format!("{path} seed {seed}").into_bytes();
        trial(&mut tally, "calls", &input, move || {
            let mut rng = fastrand::Rng::with_seed(seed);
            let f = fmu_of(&text);
            common::meshes::write_binary(
                &f._dir.path().join("resources/block.stl"),
                &common::meshes::cuboid([0.05; 3], [0.13, 0.15, 0.11], 2),
            );
            let maps = f._dir.path().join("maps");
            unsafe {
                let c = instantiate(&f);
                assert!(!c.is_null());
                let mut t = 0.0;
                let mut errors = 0;
                for _ in 0..40 {
                    let s = random_call(&mut rng, c, &mut t, n, &maps);
                    assert_ne!(s, fmi2Fatal, "a call ended fatally (a caught panic)");
                    CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if s == fmi2Error {
                        errors += 1;
                        REFUSED_CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    }
                    // Outputs readable in any state that allows it are finite.
                    for vr in 0..n {
                        let mut v = 0.0;
                        if fmi2GetReal(c, &vr, 1, &mut v) == fmi2OK {
                            assert!(v.is_finite(), "vr {vr} = {v}");
                        }
                    }
                }
                fmi2FreeInstance(c);
                if errors > 0 {
                    Outcome::Refused(format!("{errors} calls refused"))
                } else {
                    Outcome::Accepted
                }
            }
        });
    }
    let calls = CALLS.load(std::sync::atomic::Ordering::Relaxed);
    let refused = REFUSED_CALLS.load(std::sync::atomic::Ordering::Relaxed);
    println!("fuzz calls: {calls} calls in all, {refused} refused with fmi2Error, none fatal");
    tally.report("calls");
}
