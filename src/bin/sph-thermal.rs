//! The command-line tool: `check`, `run` and `bench` a case. A thin layer over the library.

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use sph_thermal::solver::Pass;
use sph_thermal::{Case, Solver};

/// Counts heap bytes so the benchmark can report peak memory per particle.
struct CountingAlloc;

static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = CURRENT.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        CURRENT.fetch_sub(layout.size(), Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// `println!` that returns an error instead of panicking when stdout is gone (`check CASE |
/// head -1` closes the pipe after one line); `main` ends quietly on a broken pipe.
macro_rules! say {
    ($($arg:tt)*) => {
        writeln!(std::io::stdout(), $($arg)*)?
    };
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
unsafe extern "C" {
    /// glibc: returns the free memory of every arena to the system.
    fn malloc_trim(pad: usize) -> i32;
    /// glibc: sets one of malloc's parameters.
    fn mallopt(param: i32, value: i32) -> i32;
}

/// Blocks of this size or more [bytes] are mapped on their own and go back to the system when
/// freed. glibc raises its default threshold (128 KiB) to the size of each mapped block freed,
/// up to 32 MiB, after which the particle arrays of set-up come from the heap's arena and
/// their freed space stays resident beside the solver's: fixed here, a run's peak resident set
/// is the heap the solver holds plus the program (about 3.5 MB less on the 257k-particle dam
/// break).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const MMAP_THRESHOLD: i32 = 256 * 1024;

/// Fixes glibc's mmap threshold at [`MMAP_THRESHOLD`] (the library, loaded into a host as an
/// FMU, leaves the host's allocator as it is: only this tool sets it).
fn fix_mmap_threshold() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets a malloc parameter (M_MMAP_THRESHOLD = -3); no pointers.
    unsafe {
        mallopt(-3, MMAP_THRESHOLD);
    }
}

fn reset_peak() {
    // What the last case freed goes back to the system first: glibc keeps it resident in the
    // arena of the thread that freed it, and a new pool's threads may allocate in others, so
    // without this the resident peak of a row counted the row before it.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only releases free pages; it takes no pointers.
    unsafe {
        malloc_trim(0);
    }
    PEAK.store(CURRENT.load(Ordering::Relaxed), Ordering::Relaxed);
    // The kernel's resident-set peak too (Linux: writing 5 to clear_refs resets VmHWM).
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// Peak resident set of this process since [`reset_peak`] [bytes], where the system says
/// (Linux `VmHWM`): memory as the machine sees it, beside the heap the allocator counts.
fn peak_resident() -> Option<usize> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: usize = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

#[derive(Parser)]
#[command(
    version,
    about = "SPH heat-transfer solver (Cleary-Monaghan energy equation)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Worker threads, 1 to 1024 (default: all cores).
    #[arg(long, global = true, value_parser = clap::value_parser!(u16).range(1..=1024))]
    threads: Option<u16>,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a case and print particle counts, time step and memory estimate.
    Check {
        case: PathBuf,
        /// Power iterations for the measured stability limit, 0 to 100000 (0 to skip; default
        /// 200 for a case at rest, 0 for a moving one, whose pair list it would build).
        #[arg(long, value_parser = clap::value_parser!(u32).range(0..=100_000))]
        stability_iterations: Option<u32>,
        /// A moving case with thermal acceleration: also run it for this much of the flow's
        /// own time [s] and measure each evolving wall's conductance (its heat over its excess
        /// above the feed) for tau_s, instead of only bounding it.
        #[arg(long)]
        probe: Option<f64>,
    },
    /// Simulate a case to its end time, writing monitors (CSV) and particles (VTK).
    Run {
        case: PathBuf,
        /// Output directory (default: the case's output.directory, relative to the case file).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// No progress bar.
        #[arg(short, long)]
        quiet: bool,
    },
    /// Package a case as an FMI 2.0 Co-Simulation FMU.
    Fmu {
        case: PathBuf,
        /// Output file.
        #[arg(short, long)]
        output: PathBuf,
        /// The linux64 binary (default: libsph_thermal.so next to this executable).
        #[arg(long)]
        binary: Option<PathBuf>,
        /// The win64 binary (default: target/x86_64-pc-windows-gnu/release/sph_thermal.dll,
        /// built by scripts/build_win64.sh).
        #[arg(long)]
        binary_win64: Option<PathBuf>,
        /// Platforms the FMU must carry, exactly these, comma-separated (linux64, win64): a
        /// missing or stale binary is an error. Default: linux64, and win64 where its DLL is
        /// built and not older than the sources.
        #[arg(long, value_delimiter = ',')]
        platforms: Option<Vec<sph_thermal::fmi2::package::Platform>>,
    },
    /// Write the modelDescription.xml a case's FMU would carry.
    ModelDescription {
        case: PathBuf,
        /// Output file (default: standard output).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Time the step loop of benchmark cases with one thread and with all threads (or as
    /// many as --threads says).
    Bench {
        /// Case files (default: every .toml in benches/cases).
        cases: Vec<PathBuf>,
        /// Steps timed per case and thread count, at least 1 (default: enough for about a
        /// second).
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
        steps: Option<u64>,
        /// Advance each case to this simulation time [s] before timing (untimed): a moving
        /// case started from rest seldom re-sorts its particles in its first steps.
        #[arg(long)]
        after: Option<f64>,
    },
}

fn main() -> ExitCode {
    fix_mmap_threshold();
    let cli = Cli::parse();
    if let Some(n) = cli.threads {
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n as usize)
            .build_global()
        {
            eprintln!("error: cannot start {n} threads: {e}");
            return ExitCode::FAILURE;
        }
    }
    let result = match cli.command {
        Command::Check {
            case,
            stability_iterations,
            probe,
        } => check(&case, stability_iterations, probe),
        Command::Run {
            case,
            output,
            quiet,
        } => run(&case, output, quiet),
        Command::Bench {
            cases,
            steps,
            after,
        } => bench(cases, steps, after, cli.threads),
        Command::Fmu {
            case,
            output,
            binary,
            binary_win64,
            platforms,
        } => fmu(&case, &output, binary, binary_win64, platforms),
        Command::ModelDescription { case, output } => model_description(&case, output),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e)
            if e.downcast_ref::<std::io::Error>()
                .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe) =>
        {
            // The reader stopped reading (`| head`): not an error of this tool.
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

type Result<T> = std::result::Result<T, Box<dyn std::error::Error + Send + Sync>>;

fn check(path: &Path, iterations: Option<u32>, probe: Option<f64>) -> Result<()> {
    if let Some(span) = probe.filter(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(format!(
            "--probe {span}: expected a positive, finite span of the flow's own time [s]"
        )
        .into());
    }
    let case = Case::load(path)?;
    let estimate = sph_thermal::geometry::check_budget(&case)?;
    let solver = Solver::new(case)?;
    // The schedule a run would follow, checked as `run` checks it.
    sph_thermal::run::plan(&solver)?;
    let info = solver.setup_info();
    let sim = &solver.case().simulation;
    say!("case: {}", path.display());
    say!(
        "dimension {}D, dx = {} m, h = {} m ({} dx), kernel {:?}",
        sim.dimension,
        sim.dx,
        sph_thermal::significant(info.h),
        sim.h_factor,
        sim.kernel
    );
    let total: usize = info.particles_per_phase.iter().map(|p| p.1).sum();
    say!("particles: {total}");
    for ((name, n), phase) in info.particles_per_phase.iter().zip(&solver.case().phases) {
        let mode = if phase.kind.is_wall() {
            if phase.evolve_temp {
                ", evolving temperature"
            } else {
                ", fixed temperature"
            }
        } else {
            ""
        };
        say!("  {name:<20} {:<10} {n:>10}{mode}", phase.kind.as_str());
    }
    // The CAD parts as placed: a wrong unit or placement shows here first.
    for (i, r) in solver.case().regions.iter().enumerate() {
        if let sph_thermal::case::Shape::Stl { mesh, outside } = &r.shape {
            say!(
                "  region[{i}] {}: {} triangles, {:.4e} m^2, {:.4e} m^3, from {} to {}{}",
                mesh.file.display(),
                mesh.triangles.len(),
                mesh.area,
                mesh.volume,
                sph_thermal::geometry::stl::point(mesh.lo),
                sph_thermal::geometry::stl::point(mesh.hi),
                if *outside { ", layers outside" } else { "" }
            );
        }
    }
    for o in &solver.case().surface_outputs {
        say!(
            "surface map {:?}: phase {:?} on {} ({} triangles), every {} s, averaged over [{}, {}] s",
            o.name,
            solver.case().phases[o.phase].name,
            o.mesh.file.display(),
            o.mesh.triangles.len(),
            o.interval,
            o.average.0,
            o.average.1
        );
    }
    for t in &solver.case().temperature_regions {
        say!(
            "temperature region {:?}: {} at {} K ({:?})",
            t.name,
            solver.case().phases[t.phase].name,
            t.temperature,
            t.shape.name()
        );
    }
    let dim = sim.dimension;
    for (k, i) in solver.case().inlets.iter().enumerate() {
        let slots = i.slots(sim.dx, dim).len();
        let area = i.lattice_area(sim.dx, dim);
        let speed = sph_thermal::solver::feed_speed(solver.case(), k, i.mass_flow);
        say!(
            "inlet {:?}: {} at {} kg/s and {} K through {} particles across ({} {}), {} m/s; \
             buffer {} layers ({} particles)",
            i.name,
            solver.case().phases[i.phase].name,
            sph_thermal::Num(i.mass_flow),
            sph_thermal::Num(i.temperature),
            slots,
            sph_thermal::Num(area),
            if dim == 2 { "m" } else { "m^2" },
            sph_thermal::Num(speed),
            i.layers,
            solver
                .particles()
                .buffer
                .iter()
                .filter(|&&b| b as usize == k + 1)
                .count()
        );
    }
    for o in &solver.case().outlets {
        say!(
            "outlet {:?}: fluid leaves in the box from ({}) to ({})",
            o.name,
            o.lo[..dim]
                .iter()
                .map(|v| sph_thermal::Num(*v).to_string())
                .collect::<Vec<_>>()
                .join(", "),
            o.hi[..dim]
                .iter()
                .map(|v| sph_thermal::Num(*v).to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if !sim.energy_transport {
        say!("energy_transport = false: the energy equation is not solved");
    } else {
        say!(
            "pair interactions: {} ({:.1} per particle), laplacian correction {:.5}",
            info.pairs,
            info.pairs as f64 / total as f64,
            info.laplacian_scale
        );
        let duration = sim.end_time - sim.start_time;
        let steps = (duration / info.dt).ceil();
        let materials = sim.dt_factor * info.diffusion_time;
        let pos = solver.positivity_limit();
        let capped = if info.dt >= materials {
            ""
        } else if info.dt >= duration {
            ", capped by the case's duration"
        } else {
            ", capped by the maximum-principle limit"
        };
        let thermal = if solver.is_moving() { "thermal " } else { "" };
        say!(
            "{thermal}time step: {:.6e} s (dt_factor {} x min(rho cp h^2/k) = {materials:.6e} s{capped}); {steps} steps to the end time",
            info.dt, sim.dt_factor
        );
        say!(
            "  maximum-principle limit: {:.6e} s (dt_factor {:.3})",
            pos,
            pos / info.diffusion_time
        );
        let iterations =
            iterations.map_or(if solver.is_moving() { 0 } else { 200 }, |n| n as usize);
        if iterations == 0 && solver.is_moving() {
            say!(
                "  measured stability limit: not measured (a moving case keeps no pair list; \
                 building one for the power iteration takes {:.0} MiB): \
                 --stability-iterations 200 measures it at the starting positions",
                info.pairs as f64 * 12.0 / (1u64 << 20) as f64
            );
        }
        if iterations > 0 {
            let lim = solver.stability_limit(iterations);
            say!(
                "  measured stability limit (power iteration, {iterations} its): {:.6e} s (dt_factor {:.3})",
                lim,
                lim / info.diffusion_time
            );
        }
    }
    if solver.is_moving() {
        // The fluid's bounds (acoustic, viscous, body force) change with the flow; at the
        // start, at rest, this is the step the run begins with.
        let dt = solver.stable_step();
        say!(
            "moving fluid: first step {dt:.6e} s (acoustic, viscous, body-force and thermal bounds; c0 = {:.4} m/s), about {:.0} steps to the end time at that step",
            solver.sound_speed(),
            (sim.end_time - sim.start_time) / dt
        );
        if sim.energy_transport {
            let every = sim.fluid.as_ref().map_or(1, |f| f.energy_every);
            let auto = sim.fluid.as_ref().is_some_and(|f| f.energy_auto);
            let room = info.dt / dt;
            let spacing = if auto {
                format!(
                    "once the fastest fluid particle has moved {} dx (energy_every = \"auto\")",
                    sph_thermal::case::AUTO_ENERGY_TRAVEL
                )
            } else {
                format!("every {every} fluid step(s)")
            };
            say!(
                "  energy equation {spacing}; its own bound is {room:.0} first steps long{}",
                if every == 1 && room >= 20.0 {
                    " (energy_every = 10 or \"auto\" would save most of its cost)"
                } else {
                    ""
                }
            );
        }
        let (bounds, thermal) = solver.step_bounds();
        if let Some(b) = bounds {
            let s = |x: f64| {
                if x.is_finite() {
                    format!("{x:.6e} s")
                } else {
                    "none".to_string()
                }
            };
            say!(
                "  step bounds: acoustic {}, viscous {}, body force {}, energy equation {}{}",
                s(b.acoustic),
                s(b.viscous),
                s(b.body),
                s(thermal),
                if solver.wall_step().is_finite() {
                    format!(
                        " (the evolving walls' pairs among walls subcycled at {})",
                        s(solver.wall_step())
                    )
                } else {
                    String::new()
                }
            );
        }
    }
    if let Some(ts) = solver.time_scales() {
        let accel = solver.thermal_acceleration();
        say!(
            "thermal acceleration S = {} (simulation.thermal_acceleration; physics.md 7): the flow runs 1/S of each physical step, evolving walls carry cp / S",
            sph_thermal::Num(accel)
        );
        say!("  flow: {}", ts.basis.describe(ts.flow));
        for w in &ts.solids {
            say!(
                "  wall {:?}: tau_s = C / G = {:.4e} J/K / {:.4e} W/K = {:.4e} s (G: its {:.4e} {} boundary wetted at k_h / dx, or the pair terms now if larger, plus G_ext)",
                w.name,
                w.capacity,
                w.conductance,
                w.tau,
                w.area,
                if sim.dimension == 2 { "m" } else { "m^2" }
            );
        }
        say!(
            "  largest S with tau_s / S >= {} tau_f: {:.4}",
            sph_thermal::solver::QUASI_STEADY_MARGIN,
            ts.max_acceleration
        );
        let probed = match probe {
            Some(span) => {
                let mut probe = Solver::new(solver.case().clone())?;
                let ts = probe.probe_time_scales(span)?;
                for w in ts.solids.iter().filter(|w| w.probed) {
                    say!(
                        "  probe over {} s of the flow's time: wall {:?} gives G = {:.4e} W/K (its heat over its excess above the feed, second half), tau_s = {:.4e} s",
                        sph_thermal::Num(span),
                        w.name,
                        w.conductance,
                        w.tau
                    );
                }
                say!(
                    "  largest S with the probe's tau_s / S >= {} tau_f: {:.4}",
                    sph_thermal::solver::QUASI_STEADY_MARGIN,
                    ts.max_acceleration
                );
                Some(ts)
            }
            None => None,
        };
        if let Some(w) = probed.as_ref().unwrap_or(&ts).warning(accel) {
            say!("warning: {w}");
        }
    }
    say!(
        "memory: {:.1} MiB ({:.0} bytes per particle)",
        info.bytes as f64 / (1 << 20) as f64,
        info.bytes as f64 / total as f64
    );
    let limits = &solver.case().limits;
    say!(
        "budget: estimated {} particles and {} before building (limits: {} particles, {}, {} substeps a call)",
        sph_thermal::limits::count(estimate.particles),
        sph_thermal::limits::bytes(estimate.bytes()),
        sph_thermal::limits::count(limits.max_particles as f64),
        sph_thermal::limits::bytes(limits.max_bytes as f64),
        sph_thermal::limits::count(limits.max_substeps as f64)
    );
    Ok(())
}

fn run(path: &Path, output: Option<PathBuf>, quiet: bool) -> Result<()> {
    let setup = Instant::now();
    let case = Case::load(path)?;
    let out_dir = output.unwrap_or_else(|| case.output_dir());
    let (start, end) = (case.simulation.start_time, case.simulation.end_time);
    let mut solver = Solver::new(case)?;
    if let Some(w) = solver
        .time_scales()
        .and_then(|ts| ts.warning(solver.thermal_acceleration()))
    {
        eprintln!("warning: {w}");
    }
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(1000)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {percent:>3}% t = {msg} [{elapsed} < {eta}]")
            .expect("valid template"),
    );
    let setup = setup.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let sorts0 = solver.neighbour_sorts();
    let energy0 = solver.energy_steps();
    let summary = sph_thermal::run::run(&mut solver, &out_dir, |t| {
        bar.set_position(((t - start) / (end - start) * 1000.0) as u64);
        bar.set_message(format!("{t:.4e} s"));
    })?;
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let n = solver.particles().len();
    say!(
        "{} steps, {n} particles, {secs:.2} s ({:.3e} particle-steps/s); set-up {setup:.2} s \
         (case, fill, cells, pairs)",
        summary.steps,
        (summary.steps as f64 * n as f64) / secs
    );
    if solver.is_moving() {
        let sorts = solver.neighbour_sorts() - sorts0;
        say!(
            "particles re-sorted into cells {sorts} times ({:.1} steps a sort)",
            summary.steps as f64 / sorts.max(1) as f64
        );
        let energy = solver.energy_steps() - energy0;
        if energy > 0 && energy < summary.steps {
            say!(
                "energy equation advanced {energy} times ({:.1} fluid steps an energy step)",
                summary.steps as f64 / energy as f64
            );
        }
    }
    let m = &summary.final_monitors;
    say!(
        "t = {:.6e} s, thermal energy {:.6e} J",
        m.time,
        m.thermal_energy
    );
    for w in &m.walls {
        say!(
            "  wall {:<16} Q = {:+.4e} W  E = {:+.4e} J  T_mean = {:.4} K  A = {:.4e} m^2  q = {:+.4e} W/m^2  htc = {:.4e} W/m^2/K",
            w.name, w.heat_flow, w.energy, w.t_mean, w.area, w.heat_flux, w.htc
        );
    }
    for f in &m.fluids {
        say!(
            "  fluid {:<15} T_mean = {:.4} K  T_min = {:.4} K  T_max = {:.4} K",
            f.name,
            f.t_mean,
            f.t_min,
            f.t_max
        );
    }
    for (name, e) in &m.holds {
        say!("  region {name:<14} E = {e:+.4e} J (heat it has put into the fluid)");
    }
    say!(
        "wrote {}/monitors.csv and {} VTK files (particles.pvd)",
        out_dir.display(),
        summary.vtk_files
    );
    if summary.surface_files > 0 {
        say!(
            "wrote {} surface map files (surface_<name>_NNNNN.vtp and .csv, surface_<name>.pvd)",
            summary.surface_files
        );
    }
    Ok(())
}

fn fmu(
    case: &Path,
    output: &Path,
    binary: Option<PathBuf>,
    binary_win64: Option<PathBuf>,
    platforms: Option<Vec<sph_thermal::fmi2::package::Platform>>,
) -> Result<()> {
    use sph_thermal::fmi2::package::{write_fmu_with, Binaries, Platform};
    let paths = [(Platform::Linux64, binary), (Platform::Win64, binary_win64)]
        .into_iter()
        .filter_map(|(p, b)| Some((p, b?)))
        .collect();
    let packed = write_fmu_with(case, &Binaries { platforms, paths }, output)?;
    for (platform, why) in &packed.left_out {
        eprintln!("note: no {platform} binary in the FMU: {why}");
    }
    let names: Vec<&str> = packed.platforms.iter().map(|p| p.name()).collect();
    say!("wrote {} ({})", output.display(), names.join(", "));
    Ok(())
}

fn model_description(path: &Path, output: Option<PathBuf>) -> Result<()> {
    let case = Case::load(path)?;
    let text = std::fs::read_to_string(path)?;
    let name = path.file_stem().unwrap_or_default().to_string_lossy();
    let xml = sph_thermal::fmi2::model_description::model_description(&case, &text, &name);
    match output {
        Some(p) => std::fs::write(p, xml)?,
        None => write!(std::io::stdout(), "{xml}")?,
    }
    Ok(())
}

fn bench(
    mut cases: Vec<PathBuf>,
    steps: Option<u64>,
    after: Option<f64>,
    threads: Option<u16>,
) -> Result<()> {
    if cases.is_empty() {
        let dir = Path::new("benches/cases");
        let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| format!("cannot list {}: {e}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        found.sort();
        cases = found;
    }
    // One thread, then all cores or the number asked for (once, where that is one).
    let all = threads.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        |n| n as usize,
    );
    let counts: &[usize] = if all == 1 { &[1] } else { &[1, all] };
    say!(
        "{:<28} {:>8} {:>10} {:>6} {:>7} {:>9} {:>12} {:>12} {:>14} {:>14} {:>10} {:>10} {:>10}",
        "case",
        "threads",
        "particles",
        "steps",
        "sorts",
        "loop [s]",
        "wall/sim",
        "steps/sim s",
        "part-steps/s",
        "pairs/s",
        "peak B/p",
        "held B/p",
        "RSS B/p"
    );
    for path in &cases {
        let case = Case::load(path)?;
        // The timed loop is one call of `steps` steps: the case's substep budget bounds it
        // as it bounds any other call (a typo of 20 digits would never end).
        if let Some(n) = steps {
            let most = case.limits.max_substeps;
            if n > most {
                return Err(format!(
                    "--steps {n} is past {}'s limits.max_substeps = {most} (or the environment \
                     variable {}): time fewer steps, or raise the limit",
                    path.display(),
                    sph_thermal::limits::Limits::ENV_SUBSTEPS
                )
                .into());
            }
        }
        let name = path.file_stem().unwrap_or_default().to_string_lossy();
        for &threads in counts {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()?;
            pool.install(|| -> Result<()> {
                reset_peak();
                let base = CURRENT.load(Ordering::Relaxed);
                let mut solver = Solver::new(case.clone())?;
                if let Some(t) = after {
                    solver.advance_to(t)?;
                }
                let n = solver.particles().len();
                let pairs = solver.pairs();
                let steps = match steps {
                    Some(n) => n,
                    None => {
                        // Calibrate on a few steps (not reported) so the timed loop lasts ~1 s.
                        let t = Instant::now();
                        solver.advance_steps(3)?;
                        let per_step = t.elapsed().as_secs_f64() / 3.0;
                        ((1.0 / per_step.max(1e-9)) as u64).clamp(5, 100_000)
                    }
                };
                let sorts = solver.neighbour_sorts();
                let sim0 = solver.time();
                solver.reset_profile();
                let t0 = Instant::now();
                // As a run takes them (a case with energy_every > 1 spaces out its energy
                // steps as it would).
                solver.advance_steps(steps)?;
                let secs = t0.elapsed().as_secs_f64();
                let peak = PEAK.load(Ordering::Relaxed) - base;
                let held = CURRENT.load(Ordering::Relaxed) - base;
                let simulated = solver.time() - sim0;
                let rss = peak_resident().map_or("n/a".to_string(), |b| {
                    format!("{:.0}", b as f64 / n as f64)
                });
                say!(
                    "{:<28} {:>8} {:>10} {:>6} {:>7} {:>9.3} {:>12.4e} {:>12.4e} {:>14.4e} {:>14.4e} {:>10.0} {:>10.0} {:>10}",
                    name,
                    threads,
                    n,
                    steps,
                    solver.neighbour_sorts() - sorts,
                    secs,
                    secs / simulated,
                    steps as f64 / simulated,
                    (n as f64 * steps as f64) / secs,
                    (pairs as f64 * steps as f64) / secs,
                    peak as f64 / n as f64,
                    held as f64 / n as f64,
                    rss
                );
                let profile = solver.profile();
                if profile.total() > std::time::Duration::ZERO {
                    let shares: Vec<String> = Pass::ALL
                        .iter()
                        .map(|&p| (p, profile.spent(p).as_secs_f64() / secs))
                        .filter(|&(_, share)| share >= 0.0005)
                        .map(|(p, share)| format!("{} {:.1} %", p.name(), 100.0 * share))
                        .collect();
                    say!("{:<28} share of the loop: {}", "", shares.join(", "));
                }
                drop(solver);
                Ok(())
            })?;
        }
    }
    Ok(())
}
