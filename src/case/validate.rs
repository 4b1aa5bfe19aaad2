//! Checks a parsed case file against the rules of the seed and of physics, and builds the
//! validated [`Case`]. Every error names the key, the value and what was expected.

use std::path::Path;

use toml::Spanned;

use super::error::{CaseError, Reporter};
use super::file::{AxisName, CaseFile, RegionFile, ShapeKind};
use super::{Axis, Case, Domain, Expr, Field, Output, Phase, PhaseKind, Region, Shape, Simulation};
use crate::limits::{self, Limits, Range};
use crate::Num;

mod hold;
mod open;
mod stl;
use stl::stl_region;

type Result<T> = std::result::Result<T, CaseError>;

fn span<T>(s: &Spanned<T>) -> Option<std::ops::Range<usize>> {
    Some(s.span())
}

impl Reporter<'_> {
    fn positive(&self, v: &Spanned<f64>, key: &str, unit: &str) -> Result<f64> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.at(
                span(v),
                key,
                format!(
                    "{} is not allowed: expected a finite value > 0 {unit}",
                    Num(x)
                ),
            ))
        }
    }

    /// A value within a stated physical range (`crate::limits`).
    fn ranged(&self, v: &Spanned<f64>, key: &str, range: Range) -> Result<f64> {
        range
            .check(*v.get_ref())
            .map_err(|msg| self.at(span(v), key, msg))
    }

    fn finite(&self, v: &Spanned<f64>, key: &str) -> Result<f64> {
        let x = *v.get_ref();
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.at(span(v), key, format!("{} is not a finite number", Num(x))))
        }
    }

    /// The index of the phase a key names, or an error that lists the defined ones.
    fn phase(&self, name: &Spanned<String>, key: &str, phases: &[Phase]) -> Result<usize> {
        phases
            .iter()
            .position(|p| p.name == *name.get_ref())
            .ok_or_else(|| {
                self.at(
                    span(name),
                    key,
                    format!(
                        "names unknown phase {:?}; defined phases: {}",
                        name.get_ref(),
                        phases
                            .iter()
                            .map(|q| q.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })
    }

    /// The index of the FLUID phase a key names; a wall is refused with `why` (what the
    /// table does with the fluid).
    fn fluid_phase(
        &self,
        name: &Spanned<String>,
        key: &str,
        phases: &[Phase],
        why: &str,
    ) -> Result<usize> {
        let phase = self.phase(name, key, phases)?;
        if phases[phase].kind != PhaseKind::Fluid {
            return Err(self.at(
                span(name),
                key,
                format!("{:?} is a wall: {why}", name.get_ref()),
            ));
        }
        Ok(phase)
    }

    /// A coordinate vector with exactly `dim` entries, padded with 0 to three.
    fn vector(&self, v: &Spanned<Vec<f64>>, key: &str, dim: usize) -> Result<[f64; 3]> {
        let xs = v.get_ref();
        if xs.len() != dim {
            return Err(self.at(
                span(v),
                key,
                format!(
                    "has {} components, expected {dim} (simulation.dimension = {dim})",
                    xs.len()
                ),
            ));
        }
        if let Some(bad) = xs.iter().find(|x| !x.is_finite()) {
            return Err(self.at(
                span(v),
                key,
                format!("component {} is not finite", Num(*bad)),
            ));
        }
        let mut out = [0.0; 3];
        out[..dim].copy_from_slice(xs);
        Ok(out)
    }
}

/// Why a relative path does not stay below the folder it is resolved from (`Err`), if so.
fn inside(path: &Path) -> std::result::Result<(), &'static str> {
    use std::path::Component;
    for c in path.components() {
        match c {
            Component::Normal(_) | Component::CurDir => {}
            Component::ParentDir => return Err("climbs out of its folder with '..'"),
            Component::RootDir | Component::Prefix(_) => return Err("is an absolute path"),
        }
    }
    Ok(())
}

/// Resolves a file the case refers to against `base_dir`, records it (for packaging) and
/// checks it exists. A confined case (an FMU's resources) may only name files below its own
/// folder.
fn referenced_file(
    r: &Reporter,
    ctx: &mut Context,
    file: &Spanned<String>,
    key: String,
) -> Result<std::path::PathBuf> {
    let rel = Path::new(file.get_ref());
    if file.get_ref().trim().is_empty() {
        return Err(r.at(span(file), key, "is empty: expected a file path"));
    }
    if ctx.confined {
        if let Err(why) = inside(rel) {
            return Err(r.at(
                span(file),
                key,
                format!(
                    "{:?} {why}: a packed case may only refer to files in its own resources \
                     folder",
                    file.get_ref()
                ),
            ));
        }
    }
    let path = ctx.base_dir.join(rel);
    if !path.is_file() {
        return Err(r.at(
            span(file),
            key,
            format!("{} does not exist or is not a file", path.display()),
        ));
    }
    if ctx.confined {
        // By what the path resolves to, not its text: a symbolic link inside the folder
        // may point out of it.
        let real = path.canonicalize().ok();
        let root = ctx.base_dir.canonicalize().ok();
        let within = matches!((&real, &root), (Some(p), Some(b)) if p.starts_with(b));
        if !within {
            return Err(r.at(
                span(file),
                key,
                format!(
                    "{:?} resolves to {}, outside the resources folder {} (a symbolic link out \
                     of it): a packed case may only refer to files in its own resources folder",
                    file.get_ref(),
                    real.map_or("an unknown place".into(), |p| p.display().to_string()),
                    root.map_or_else(
                        || ctx.base_dir.display().to_string(),
                        |p| p.display().to_string()
                    )
                ),
            ));
        }
    }
    ctx.locate(key.clone(), file.span());
    ctx.files.push(super::FileRef {
        key,
        span: file.span(),
        path: path.clone(),
    });
    Ok(path)
}

/// What validation carries from key to key: where files resolve, whether they must stay
/// there, and the files found so far.
struct Context<'a> {
    base_dir: &'a Path,
    confined: bool,
    files: Vec<super::FileRef>,
    locations: Vec<(String, super::Location)>,
    src: &'a str,
    /// The case's budgets (what loading a mesh may allocate).
    limits: Limits,
}

impl Context<'_> {
    /// Remembers where `key` sits, for errors found after validation (`Case::invalid`).
    fn locate(&mut self, key: impl Into<String>, at: std::ops::Range<usize>) {
        let l = super::Location::from_offset(self.src, at.start);
        self.locations.push((key.into(), l));
    }
}

/// The case's `[limits]`, each overridden by its environment variable when that is set.
fn validate_limits(r: &Reporter, l: Option<&super::file::LimitsFile>) -> Result<Limits> {
    let mut out = Limits::default();
    let fields: [(&str, &str, Option<&Spanned<i64>>, &mut u64); 3] = [
        (
            "limits.max_particles",
            Limits::ENV_PARTICLES,
            l.and_then(|l| l.max_particles.as_ref()),
            &mut out.max_particles,
        ),
        (
            "limits.max_bytes",
            Limits::ENV_BYTES,
            l.and_then(|l| l.max_bytes.as_ref()),
            &mut out.max_bytes,
        ),
        (
            "limits.max_substeps",
            Limits::ENV_SUBSTEPS,
            l.and_then(|l| l.max_substeps.as_ref()),
            &mut out.max_substeps,
        ),
    ];
    for (key, env, value, slot) in fields {
        if let Some(v) = value {
            let n = *v.get_ref();
            if n <= 0 {
                return Err(r.at(
                    span(v),
                    key,
                    format!("{n} is not allowed: expected a whole number > 0"),
                ));
            }
            *slot = n as u64;
        }
        if let Ok(text) = std::env::var(env) {
            *slot = text
                .trim()
                .parse::<u64>()
                .ok()
                .filter(|&n| n > 0)
                .ok_or_else(|| {
                    r.at(
                        None,
                        key,
                        format!("environment variable {env} = {text:?} is not a whole number > 0"),
                    )
                })?;
        }
    }
    Ok(out)
}

/// `text` quoted for a message, cut to its first `max` characters ("(((((...") so a huge
/// value does not become a huge message.
fn quoted_start(text: &str, max: usize) -> String {
    if text.chars().count() <= max {
        format!("{text:?}")
    } else {
        let start: String = text.chars().take(max).collect();
        format!("{start:?}... ({} bytes)", text.len())
    }
}

/// Most phases a case may define (particles store their phase in 16 bits; an FMU has about
/// ten variables a phase).
const MAX_PHASES: usize = 1024;

/// Longest phase name (FMI variable names are built from it).
const MAX_NAME: usize = 64;

/// Phase names become FMI variable names (`oil.T_mean`): identifiers only.
fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

pub(super) fn validate(
    raw: CaseFile,
    src: &str,
    origin: &str,
    base_dir: &Path,
    confined: bool,
) -> Result<Case> {
    let r = Reporter {
        origin: origin.to_string(),
        src,
    };
    let mut ctx = Context {
        base_dir,
        confined,
        files: Vec::new(),
        locations: Vec::new(),
        src,
        limits: Limits::default(),
    };
    let s = &raw.simulation;
    ctx.locate("simulation.dx", s.dx.span());
    // The speed of sound, where it is set (or derived from ref_velocity).
    if let Some(v) = s.sound_speed.as_ref().or(s.ref_velocity.as_ref()) {
        ctx.locate("simulation.sound_speed", v.span());
    }
    let limits = validate_limits(&r, raw.limits.as_ref())?;
    ctx.limits = limits;
    let s = &raw.simulation;

    let dimension = match *s.dimension.get_ref() {
        d @ (2 | 3) => d as usize,
        d => {
            return Err(r.at(
                span(&s.dimension),
                "simulation.dimension",
                format!("{d} is not allowed: expected 2 or 3"),
            ))
        }
    };
    let dx = r.positive(&s.dx, "simulation.dx", "m")?;
    let start_time = match &s.start_time {
        Some(t) => r.finite(t, "simulation.start_time")?,
        None => 0.0,
    };
    let end_time = r.finite(&s.end_time, "simulation.end_time")?;
    if end_time <= start_time {
        return Err(r.at(
            span(&s.end_time),
            "simulation.end_time",
            format!(
                "{} s is not after simulation.start_time = {} s",
                Num(end_time),
                Num(start_time)
            ),
        ));
    }
    if !limits::resolves(start_time, end_time - start_time) {
        return Err(r.at(
            span(&s.end_time),
            "simulation.end_time",
            format!(
                "the run from {} s to {} s cannot be resolved in double precision: at that \
                 start time the duration is off by more than {} of itself (keep times closer \
                 to 0, e.g. start at 0)",
                Num(start_time),
                Num(end_time),
                Num(limits::TIME_RESOLUTION)
            ),
        ));
    }
    let h_factor = match &s.h_factor {
        Some(v) => {
            let h = r.positive(v, "simulation.h_factor", "")?;
            if !(1.0..=3.0).contains(&h) {
                return Err(r.at(
                    span(v),
                    "simulation.h_factor",
                    format!(
                        "{} is outside the supported range 1.0 ..= 3.0 (h / dx)",
                        Num(h)
                    ),
                ));
            }
            h
        }
        None => 1.5,
    };
    let dt_factor = match &s.dt_factor {
        Some(v) => {
            let f = r.positive(v, "simulation.dt_factor", "")?;
            if f > 1.0 {
                return Err(r.at(
                    span(v),
                    "simulation.dt_factor",
                    format!("{} is above 1.0; explicit conduction is unstable well before that (see README)", Num(f)),
                ));
            }
            f
        }
        None => 0.1,
    };
    let eta_factor = match &s.eta_factor {
        Some(v) => {
            let e = r.positive(v, "simulation.eta_factor", "")?;
            if e > 0.5 {
                return Err(r.at(
                    span(v),
                    "simulation.eta_factor",
                    format!(
                        "{} is above 0.5: eta should be a small fraction of h",
                        Num(e)
                    ),
                ));
            }
            e
        }
        None => 0.1,
    };
    let fluid = if s.fluid_dynamics.unwrap_or(false) {
        let gravity = match &s.gravity {
            Some(g) => {
                let v = r.vector(g, "simulation.gravity", dimension)?;
                if let Some(bad) = v.iter().find(|x| !limits::GRAVITY.contains(**x)) {
                    return Err(r.at(
                        span(g),
                        "simulation.gravity",
                        format!(
                            "component {} is not allowed: expected {}",
                            Num(*bad),
                            limits::GRAVITY.describe()
                        ),
                    ));
                }
                v
            }
            None => [0.0; 3],
        };
        let sound_speed = match (&s.sound_speed, &s.ref_velocity) {
            (Some(c), _) => r.ranged(c, "simulation.sound_speed", limits::SOUND_SPEED)?,
            (None, Some(v)) => {
                10.0 * r.ranged(v, "simulation.ref_velocity", limits::SOUND_SPEED)?
            }
            (None, None) => {
                return Err(r.at(
                    None,
                    "simulation.sound_speed",
                    "missing: fluid_dynamics = true needs sound_speed [m/s] or ref_velocity [m/s] (the largest expected speed; c0 = 10 ref_velocity)",
                ))
            }
        };
        let within = |v: &Option<Spanned<f64>>, key: &str, hi: f64, hint: &str, default: f64| {
            let Some(d) = v else { return Ok(default) };
            let x = *d.get_ref();
            if (0.0..=hi).contains(&x) {
                Ok(x)
            } else {
                Err(r.at(
                    span(d),
                    key,
                    format!("{} is outside 0 ..= {hi} ({hint})", Num(x)),
                ))
            }
        };
        Some(super::FluidParams {
            gravity,
            sound_speed,
            density_diffusion: within(
                &s.density_diffusion,
                "simulation.density_diffusion",
                1.0,
                "delta-SPH uses about 0.1",
                0.1,
            )?,
            artificial_viscosity: within(
                &s.artificial_viscosity,
                "simulation.artificial_viscosity",
                1.0,
                "Monaghan's alpha; free-surface flows use 0.01 to 0.1",
                0.0,
            )?,
            particle_shifting: within(
                &s.particle_shifting,
                "simulation.particle_shifting",
                10.0,
                "A of dr = -A h |v| dt grad C; about 2 is usual",
                0.0,
            )?,
            negative_pressure: s.negative_pressure.as_ref().is_none_or(|b| *b.get_ref()),
            thermal_acceleration: match &s.thermal_acceleration {
                None => 1.0,
                Some(v) => {
                    let x = r.ranged(
                        v,
                        "simulation.thermal_acceleration",
                        limits::THERMAL_ACCELERATION,
                    )?;
                    if x != 1.0 && !s.energy_transport {
                        return Err(r.at(
                            span(v),
                            "simulation.thermal_acceleration",
                            "is set but simulation.energy_transport is false: there is no heat to accelerate",
                        ));
                    }
                    x
                }
            },
            energy_auto: matches!(
                s.energy_every.as_ref().map(|e| e.get_ref()),
                Some(super::file::EnergyEveryFile::Word(w)) if w == "auto"
            ),
            energy_every: match &s.energy_every {
                None => 1,
                Some(n) => {
                    use super::file::EnergyEveryFile;
                    let v = match n.get_ref() {
                        EnergyEveryFile::Steps(v) => *v,
                        EnergyEveryFile::Word(w) if w == "auto" => 1000,
                        EnergyEveryFile::Other(x) => {
                            return Err(r.at(
                                span(n),
                                "simulation.energy_every",
                                format!("{} is not a whole number of fluid steps: expected 1 ..= 1000, or \"auto\"", Num(*x)),
                            ))
                        }
                        EnergyEveryFile::Word(w) => {
                            return Err(r.at(
                                span(n),
                                "simulation.energy_every",
                                format!("{} is not allowed: expected a number of fluid steps 1 ..= 1000, or \"auto\"", quoted_start(w, 20)),
                            ))
                        }
                    };
                    if !(1..=1000).contains(&v) {
                        return Err(r.at(
                            span(n),
                            "simulation.energy_every",
                            format!("{v} is outside 1 ..= 1000 (fluid steps per energy step)"),
                        ));
                    }
                    if v > 1 && !s.energy_transport {
                        return Err(r.at(
                            span(n),
                            "simulation.energy_every",
                            "is set but simulation.energy_transport is false: there is no energy equation to space out",
                        ));
                    }
                    v as u32
                }
            },
        })
    } else {
        for (key, present) in [
            ("simulation.gravity", s.gravity.as_ref().map(|g| g.span())),
            (
                "simulation.sound_speed",
                s.sound_speed.as_ref().map(|g| g.span()),
            ),
            (
                "simulation.ref_velocity",
                s.ref_velocity.as_ref().map(|g| g.span()),
            ),
            (
                "simulation.density_diffusion",
                s.density_diffusion.as_ref().map(|g| g.span()),
            ),
            (
                "simulation.artificial_viscosity",
                s.artificial_viscosity.as_ref().map(|g| g.span()),
            ),
            (
                "simulation.particle_shifting",
                s.particle_shifting.as_ref().map(|g| g.span()),
            ),
            (
                "simulation.negative_pressure",
                s.negative_pressure.as_ref().map(|g| g.span()),
            ),
            (
                "simulation.energy_every",
                s.energy_every.as_ref().map(|g| g.span()),
            ),
            (
                "simulation.thermal_acceleration",
                s.thermal_acceleration.as_ref().map(|g| g.span()),
            ),
        ] {
            if present.is_some() {
                return Err(r.at(
                    present,
                    key,
                    "is set but simulation.fluid_dynamics is false: the fluid is at rest (set fluid_dynamics = true)",
                ));
            }
        }
        None
    };
    let simulation = Simulation {
        dimension,
        dx,
        start_time,
        end_time,
        energy_transport: s.energy_transport,
        kernel: s.kernel,
        h_factor,
        dt_factor,
        eta_factor,
        laplacian_correction: s.laplacian_correction.unwrap_or(true),
        fluid,
        enthalpy_reference: match &s.enthalpy_reference {
            None => 0.0,
            Some(t) => {
                let t0 = *t.get_ref();
                if !(t0.is_finite() && (0.0..=limits::TEMPERATURE.hi).contains(&t0)) {
                    return Err(r.at(
                        span(t),
                        "simulation.enthalpy_reference",
                        format!(
                            "{} K is not allowed: expected a temperature from 0 to {} K (the \
                             temperature at which enthalpy flows and stored energy count 0)",
                            Num(t0),
                            Num(limits::TEMPERATURE.hi)
                        ),
                    ));
                }
                t0
            }
        },
    };

    let output = validate_output(&r, raw.output.as_ref(), &simulation)?;
    let domain = validate_domain(&r, &raw, &simulation)?;

    if raw.phases.is_empty() {
        return Err(r.at(None, "phase", "the case defines no [[phase]] table"));
    }
    if raw.phases.len() > MAX_PHASES {
        return Err(r.at(
            None,
            "phase",
            format!(
                "the case defines {} phases: at most {MAX_PHASES} are supported",
                raw.phases.len()
            ),
        ));
    }
    let mut phases: Vec<Phase> = Vec::with_capacity(raw.phases.len());
    for (i, p) in raw.phases.iter().enumerate() {
        ctx.locate(format!("phase[{i}]"), p.span());
        let p = p.get_ref();
        let key = |k: &str| format!("phase[{i}].{k}");
        let name = p.name.get_ref();
        if name.len() > MAX_NAME {
            return Err(r.at(
                span(&p.name),
                key("name"),
                format!(
                    "{} is too long: at most {MAX_NAME} characters (it becomes an FMI variable name)",
                    quoted_start(name, 20)
                ),
            ));
        }
        if !is_identifier(name) {
            return Err(r.at(
                span(&p.name),
                key("name"),
                format!("{name:?} is not an identifier: use letters, digits and '_', starting with a letter or '_' (it becomes an FMI variable name)"),
            ));
        }
        if phases.iter().any(|q| &q.name == name) {
            return Err(r.at(
                span(&p.name),
                key("name"),
                format!("{name:?} is defined twice: phase names must be unique"),
            ));
        }
        let evolve_temp = match (&p.evolve_temp, p.kind) {
            (Some(flag), PhaseKind::Fluid) => {
                return Err(r.at(
                    span(flag),
                    key("evolve_temp"),
                    format!("is set on FLUID phase {name:?}: evolve_temp applies to WALL and MOVINGWALL phases only (a FLUID always evolves)"),
                ))
            }
            (Some(flag), _) => *flag.get_ref(),
            (None, PhaseKind::Fluid) => true,
            (None, _) => false,
        };
        let temp_0 = r.ranged(&p.temp_0, &key("temp_0"), limits::TEMPERATURE)?;
        let dyn_visc = match (&p.dyn_visc, p.kind) {
            (Some(v), PhaseKind::Fluid) => {
                use super::file::{ViscosityFile, ViscosityLawFile};
                let bad = |msg: String| r.at(span(v), key("dyn_visc"), msg);
                let law = match v.get_ref() {
                    ViscosityFile::Constant(mu) => super::Viscosity::Constant(*mu),
                    ViscosityFile::Law(ViscosityLawFile {
                        polynomial: Some(a),
                        sutherland: None,
                    }) if !a.is_empty() && a.iter().all(|c| c.is_finite()) => {
                        super::Viscosity::Polynomial(a.clone())
                    }
                    ViscosityFile::Law(ViscosityLawFile {
                        polynomial: None,
                        sutherland: Some(su),
                    }) => {
                        if !(su.mu_ref > 0.0 && su.t_ref > 0.0 && su.s >= 0.0) {
                            return Err(bad(format!(
                                "sutherland needs mu_ref > 0 Pa s, t_ref > 0 K and s >= 0 K (got {}, {}, {})",
                                su.mu_ref, su.t_ref, su.s
                            )));
                        }
                        super::Viscosity::Sutherland {
                            mu_ref: su.mu_ref,
                            t_ref: su.t_ref,
                            s: su.s,
                        }
                    }
                    ViscosityFile::Law(_) => {
                        return Err(bad("expected a number [Pa s], { polynomial = [a0, a1, ...] } (finite coefficients, T in K) or { sutherland = { mu_ref, t_ref, s } }, one of them".into()))
                    }
                };
                let raw = match &law {
                    super::Viscosity::Constant(mu) => *mu,
                    super::Viscosity::Polynomial(a) => {
                        a.iter().rev().fold(0.0, |acc, c| acc * temp_0 + c)
                    }
                    l => l.at(temp_0),
                };
                if !limits::VISCOSITY.contains(raw) {
                    return Err(bad(format!(
                        "gives {} Pa s at temp_0 = {} K: expected a dynamic viscosity, {}",
                        Num(raw),
                        Num(temp_0),
                        limits::VISCOSITY.describe()
                    )));
                }
                law
            }
            (Some(v), _) => {
                return Err(r.at(
                    span(v),
                    key("dyn_visc"),
                    format!("is set on wall phase {name:?}: dyn_visc applies to FLUID phases"),
                ))
            }
            (None, _) => super::Viscosity::Constant(0.0),
        };
        let motion = match (&p.motion, p.kind) {
            (None, _) => None,
            (Some(m), PhaseKind::MovingWall) => Some(motion(
                &r,
                m,
                &key("motion"),
                dimension,
                simulation.start_time,
                &mut ctx,
            )?),
            (Some(m), kind) => {
                return Err(r.at(
                    span(m),
                    key("motion"),
                    format!(
                        "is set on {} phase {name:?}: only MOVINGWALL phases move",
                        kind.as_str()
                    ),
                ))
            }
        };
        if motion.is_some() && simulation.fluid.is_none() {
            return Err(r.at(
                p.motion.as_ref().map(|m| m.span()),
                key("motion"),
                "needs simulation.fluid_dynamics = true (walls move with the fluid solver)",
            ));
        }
        let robin =
            match &p.robin {
                Some(flag) if *flag.get_ref() && !(p.kind.is_wall() && evolve_temp) => {
                    return Err(r.at(
                        span(flag),
                        key("robin"),
                        format!(
                        "is set on {} phase {name:?}: a Robin interface belongs to a wall with \
                         evolve_temp = true (its outer surface exchanges G_ext (T_ext - \
                         T_surface) with the outside)",
                        if p.kind.is_wall() { "a fixed-temperature" } else { "FLUID" }
                    ),
                    ))
                }
                Some(flag) => *flag.get_ref(),
                None => false,
            };
        phases.push(Phase {
            robin,
            motion,
            dyn_visc,
            name: name.clone(),
            kind: p.kind,
            rho_0: r.ranged(&p.rho_0, &key("rho_0"), limits::DENSITY)?,
            temp_0,
            heat_cap: r.ranged(&p.heat_cap, &key("heat_cap"), limits::HEAT_CAP)?,
            heat_cond: r.ranged(&p.heat_cond, &key("heat_cond"), limits::HEAT_COND)?,
            evolve_temp,
        });
    }

    if raw.regions.is_empty() {
        return Err(r.at(
            None,
            "region",
            "the case defines no [[region]] table, so it has no particles",
        ));
    }
    let mut regions = Vec::with_capacity(raw.regions.len());
    for (i, reg) in raw.regions.iter().enumerate() {
        regions.push(validate_region(
            &r,
            i,
            reg,
            &phases,
            &simulation,
            &domain,
            &mut ctx,
        )?);
    }

    let mut surface_outputs = Vec::with_capacity(raw.surface_outputs.len());
    for (i, o) in raw.surface_outputs.iter().enumerate() {
        surface_outputs.push(stl::surface_output(
            &r,
            &mut ctx,
            i,
            o,
            &phases,
            &regions,
            &simulation,
            &surface_outputs,
        )?);
    }

    let mut temperature_regions = Vec::with_capacity(raw.temperature_regions.len());
    for (i, t) in raw.temperature_regions.iter().enumerate() {
        let held = hold::temperature_region(&r, &mut ctx, i, t, &phases, &simulation, &domain)?;
        if temperature_regions
            .iter()
            .any(|h: &super::TemperatureRegion| h.name == held.name)
        {
            return Err(r.at(
                span(&t.get_ref().name),
                format!("temperature_region[{i}].name"),
                format!(
                    "{:?} is already used by another temperature region",
                    held.name
                ),
            ));
        }
        temperature_regions.push(held);
    }

    // Inlets and outlets name FMI variables beside the temperature regions and each other.
    let mut taken: Vec<String> = temperature_regions.iter().map(|t| t.name.clone()).collect();
    let known = open::Known {
        phases: &phases,
        sim: &simulation,
        domain: &domain,
        max_particles: limits.max_particles,
    };
    let mut inlets = Vec::with_capacity(raw.inlets.len());
    for (i, t) in raw.inlets.iter().enumerate() {
        let inlet = open::inlet(&r, &mut ctx, i, t, &known, &taken)?;
        taken.push(inlet.name.clone());
        inlets.push(inlet);
    }
    let mut outlets = Vec::with_capacity(raw.outlets.len());
    for (i, t) in raw.outlets.iter().enumerate() {
        let outlet = open::outlet(&r, &mut ctx, i, t, &known, &taken)?;
        taken.push(outlet.name.clone());
        outlets.push(outlet);
    }

    Ok(Case {
        simulation,
        output,
        domain,
        phases,
        regions,
        limits,
        surface_outputs,
        temperature_regions,
        inlets,
        outlets,
        files: ctx.files,
        locations: ctx.locations,
        base_dir: base_dir.to_path_buf(),
        origin: origin.to_string(),
    })
}

/// An output interval must be resolvable at the run's end time (from a start of 1e16 s no
/// interval below a few seconds is).
fn resolvable(
    r: &Reporter,
    at: Option<std::ops::Range<usize>>,
    key: &str,
    dt: f64,
    sim: &Simulation,
) -> Result<()> {
    if limits::resolves(sim.end_time, dt) {
        return Ok(());
    }
    Err(r.at(
        at,
        key,
        format!(
            "an interval of {} s cannot be resolved in double precision at t = {} s (it would \
             be off by more than {} of itself): keep times closer to 0, e.g. start at 0",
            Num(dt),
            Num(sim.end_time),
            Num(limits::TIME_RESOLUTION)
        ),
    ))
}

fn validate_output(
    r: &Reporter,
    o: Option<&super::file::OutputFile>,
    sim: &Simulation,
) -> Result<Output> {
    let duration = sim.end_time - sim.start_time;
    let Some(o) = o else {
        return Ok(Output {
            directory: "output".into(),
            fields: if sim.energy_transport {
                vec![Field::Temperature]
            } else {
                vec![]
            },
            vtk_interval: None,
            monitor_interval: duration / 100.0,
        });
    };
    let fields = match &o.fields {
        Some(f) => {
            // Fields that need a solver part the case switches off.
            let needs = [
                (
                    Field::is_thermal as fn(Field) -> bool,
                    sim.energy_transport,
                    "simulation.energy_transport = false: set energy_transport = true to solve the energy equation, or remove the field",
                ),
                (
                    Field::is_dynamic,
                    sim.fluid.is_some(),
                    "simulation.fluid_dynamics = false: the fluid is at rest (set fluid_dynamics = true, or remove the field)",
                ),
            ];
            for (needs_it, on, why) in needs {
                if on {
                    continue;
                }
                if let Some(bad) = f.get_ref().iter().find(|f| needs_it(**f)) {
                    return Err(r.at(
                        span(f),
                        "output.fields",
                        format!("asks for \"{}\" but {why}", bad.name()),
                    ));
                }
            }
            let mut fields: Vec<Field> = Vec::new();
            for x in f.get_ref() {
                if !fields.contains(x) {
                    fields.push(*x);
                }
            }
            fields
        }
        None if sim.energy_transport => vec![Field::Temperature],
        None => vec![],
    };
    // Output a run would write: bounded, with the count in the refusal.
    let bounded = |v: &Spanned<f64>, key: &str, max: f64, what: &str| -> Result<f64> {
        let dt = r.positive(v, key, "s")?;
        resolvable(r, span(v), key, dt, sim)?;
        let n = duration / dt;
        if n > max {
            return Err(r.at(
                span(v),
                key,
                format!(
                    "{} s over the {} s run gives {} {what}: at most {} are allowed (choose a \
                     longer interval)",
                    Num(dt),
                    Num(duration),
                    limits::count(n.ceil()),
                    limits::count(max)
                ),
            ));
        }
        Ok(dt)
    };
    let vtk_interval = match &o.vtk_interval {
        Some(v) => Some(bounded(
            v,
            "output.vtk_interval",
            limits::MAX_VTK_FILES,
            "VTK files",
        )?),
        None => None,
    };
    let monitor_interval = match &o.monitor_interval {
        Some(v) => bounded(
            v,
            "output.monitor_interval",
            limits::MAX_MONITOR_ROWS,
            "monitor rows",
        )?,
        None => {
            resolvable(r, None, "output.monitor_interval", duration / 100.0, sim)?;
            duration / 100.0
        }
    };
    let directory = o.directory.clone().unwrap_or_else(|| "output".into());
    if directory.trim().is_empty() {
        return Err(r.at(
            None,
            "output.directory",
            "is empty: expected a directory path",
        ));
    }
    if let Err(why) = inside(Path::new(&directory)) {
        return Err(r.at(
            None,
            "output.directory",
            format!(
                "{directory:?} {why}: output goes to a folder below the case file's (use the \
                 command line's -o to write elsewhere)"
            ),
        ));
    }
    Ok(Output {
        directory: directory.into(),
        fields,
        vtk_interval,
        monitor_interval,
    })
}

fn validate_domain(r: &Reporter, raw: &CaseFile, sim: &Simulation) -> Result<Domain> {
    let d = &raw.domain;
    let dim = sim.dimension;
    let lo = r.vector(&d.lo, "domain.lo", dim)?;
    let hi = r.vector(&d.hi, "domain.hi", dim)?;
    for a in 0..dim {
        if hi[a] <= lo[a] {
            return Err(r.at(
                span(&d.hi),
                "domain.hi",
                format!(
                    "component {a} ({}) is not above domain.lo ({})",
                    Num(hi[a]),
                    Num(lo[a])
                ),
            ));
        }
        let spacings = (hi[a] - lo[a]) / sim.dx;
        if spacings.is_nan() || spacings > limits::MAX_SPACINGS_PER_AXIS {
            return Err(r.at(
                span(&d.hi),
                "domain.hi",
                format!(
                    "the domain spans {} particle spacings along axis {a} ({} m at dx = {} m): \
                     at most {} are supported. Fit the domain to the geometry, or check the \
                     units of dx and the domain",
                    limits::count(spacings),
                    Num(hi[a] - lo[a]),
                    Num(sim.dx),
                    limits::count(limits::MAX_SPACINGS_PER_AXIS)
                ),
            ));
        }
    }
    let mut periodic = [false; 3];
    if let Some(p) = &d.periodic {
        if p.get_ref().len() != dim {
            return Err(r.at(
                span(p),
                "domain.periodic",
                format!(
                    "has {} entries, expected {dim} (one per axis)",
                    p.get_ref().len()
                ),
            ));
        }
        periodic[..dim].copy_from_slice(p.get_ref());
        let support = 2.0 * sim.h();
        for a in (0..dim).filter(|&a| periodic[a]) {
            let len = hi[a] - lo[a];
            let cells = len / sim.dx;
            if (cells - cells.round()).abs() > 1e-6 * cells.max(1.0) {
                return Err(r.at(
                    span(p),
                    "domain.periodic",
                    format!("axis {a} is periodic but its length {} m is not a whole number of particle spacings (dx = {})", Num(len), Num(sim.dx)),
                ));
            }
            if len < 2.0 * support {
                return Err(r.at(
                    span(p),
                    "domain.periodic",
                    format!("axis {a} is periodic but its length {} m is shorter than twice the kernel support ({} m)", Num(len), Num(support)),
                ));
            }
        }
    }
    Ok(Domain { lo, hi, periodic })
}

/// The keys of the built-in shapes of a region or a temperature region table (two serde
/// structs with the same fields).
macro_rules! shape_keys {
    ($g:expr) => {
        ShapeKeys {
            lo: $g.lo.as_ref(),
            hi: $g.hi.as_ref(),
            center: $g.center.as_ref(),
            radius: $g.radius.as_ref(),
            axis: $g.axis.as_ref(),
            length: $g.length.as_ref(),
        }
    };
}
use shape_keys;

/// The keys of the built-in shapes, from a region or a temperature region.
struct ShapeKeys<'a> {
    lo: Option<&'a Spanned<Vec<f64>>>,
    hi: Option<&'a Spanned<Vec<f64>>>,
    center: Option<&'a Spanned<Vec<f64>>>,
    radius: Option<&'a Spanned<f64>>,
    axis: Option<&'a Spanned<AxisName>>,
    length: Option<&'a Spanned<f64>>,
}

/// A box, cylinder or sphere from its keys (`key(k)` names them in errors, `need(k)` is the
/// error for a missing one). Other kinds are the caller's.
fn builtin_shape(
    r: &Reporter,
    kind: ShapeKind,
    g: &ShapeKeys,
    key: &dyn Fn(&str) -> String,
    need: &dyn Fn(&str) -> CaseError,
    dim: usize,
) -> Result<Shape> {
    Ok(match kind {
        ShapeKind::Box => {
            let lo = r.vector(g.lo.ok_or_else(|| need("lo"))?, &key("lo"), dim)?;
            let hi_s = g.hi.ok_or_else(|| need("hi"))?;
            let hi = r.vector(hi_s, &key("hi"), dim)?;
            if let Some(a) = (0..dim).find(|&a| hi[a] <= lo[a]) {
                return Err(r.at(
                    span(hi_s),
                    key("hi"),
                    format!(
                        "component {a} ({}) is not above lo ({})",
                        Num(hi[a]),
                        Num(lo[a])
                    ),
                ));
            }
            Shape::Box { lo, hi }
        }
        ShapeKind::Cylinder => {
            let center = r.vector(g.center.ok_or_else(|| need("center"))?, &key("center"), dim)?;
            let radius =
                r.positive(g.radius.ok_or_else(|| need("radius"))?, &key("radius"), "m")?;
            let (axis, length) = if dim == 3 {
                let axis = match g.axis.map(|a| *a.get_ref()) {
                    Some(AxisName::X) => Axis::X,
                    Some(AxisName::Y) => Axis::Y,
                    Some(AxisName::Z) | None => Axis::Z,
                };
                let len = g.length.ok_or_else(|| need("length"))?;
                (axis, r.positive(len, &key("length"), "m")?)
            } else {
                (Axis::Z, f64::INFINITY)
            };
            Shape::Cylinder {
                center,
                radius,
                axis,
                length,
            }
        }
        ShapeKind::Sphere => Shape::Sphere {
            center: r.vector(g.center.ok_or_else(|| need("center"))?, &key("center"), dim)?,
            radius: r.positive(g.radius.ok_or_else(|| need("radius"))?, &key("radius"), "m")?,
        },
        ShapeKind::Csv | ShapeKind::Stl => unreachable!("the caller's shapes"),
    })
}

/// A table's shape must reach into the domain (`here` names the table).
fn touches_domain(
    r: &Reporter,
    at: std::ops::Range<usize>,
    here: &str,
    shape: &Shape,
    dim: usize,
    domain: &Domain,
) -> Result<()> {
    let (lo, hi) = crate::geometry::shape_bounds(shape, dim);
    if (0..dim).any(|a| hi[a] <= domain.lo[a] || lo[a] >= domain.hi[a]) {
        return Err(r.at(Some(at), here, "lies entirely outside the domain"));
    }
    Ok(())
}

/// Whether `name` can stand in a file name or an FMI variable name: non-empty, of ASCII
/// letters, digits, '_' and '-'.
fn plain_name(name: &str) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

fn validate_region(
    r: &Reporter,
    i: usize,
    reg: &Spanned<RegionFile>,
    phases: &[Phase],
    sim: &Simulation,
    domain: &Domain,
    ctx: &mut Context,
) -> Result<Region> {
    let g = reg.get_ref();
    let key = |k: &str| format!("region[{i}].{k}");
    ctx.locate(format!("region[{i}]"), reg.span());
    if let Some(e) = &g.temp_init {
        ctx.locate(key("temp_init"), e.span());
    }
    let dim = sim.dimension;
    let shape_name = match g.shape {
        ShapeKind::Box => "box",
        ShapeKind::Cylinder => "cylinder",
        ShapeKind::Sphere => "sphere",
        ShapeKind::Csv => "csv",
        ShapeKind::Stl => "stl",
    };
    if g.shape == ShapeKind::Stl && dim == 2 {
        return Err(r.at(
            Some(reg.span()),
            key("shape"),
            "\"stl\" is a closed surface in 3D: a 2D case cannot use it (use box, cylinder, \
             sphere or csv)",
        ));
    }

    // Which keys each shape takes; any other present key is an error that says so.
    let allowed: &[&str] = match g.shape {
        ShapeKind::Box => &["lo", "hi", "shell"],
        ShapeKind::Cylinder if dim == 3 => &["center", "radius", "axis", "length", "shell"],
        ShapeKind::Cylinder => &["center", "radius", "shell"],
        ShapeKind::Sphere => &["center", "radius", "shell"],
        ShapeKind::Csv => &["file"],
        ShapeKind::Stl => &[
            "file",
            "units",
            "translate",
            "rotate",
            "fill",
            "layers",
            "side",
        ],
    };
    let present: [(&str, Option<std::ops::Range<usize>>); 14] = [
        ("lo", g.lo.as_ref().map(|v| v.span())),
        ("hi", g.hi.as_ref().map(|v| v.span())),
        ("center", g.center.as_ref().map(|v| v.span())),
        ("radius", g.radius.as_ref().map(|v| v.span())),
        ("axis", g.axis.as_ref().map(|v| v.span())),
        ("length", g.length.as_ref().map(|v| v.span())),
        ("file", g.file.as_ref().map(|v| v.span())),
        ("units", g.units.as_ref().map(|v| v.span())),
        ("translate", g.translate.as_ref().map(|v| v.span())),
        ("rotate", g.rotate.as_ref().map(|v| v.span())),
        ("fill", g.fill.as_ref().map(|v| v.span())),
        ("layers", g.layers.as_ref().map(|v| v.span())),
        ("side", g.side.as_ref().map(|v| v.span())),
        ("shell", g.shell.as_ref().map(|v| v.span())),
    ];
    for (k, sp) in &present {
        if sp.is_some() && !allowed.contains(k) {
            return Err(r.at(
                sp.clone(),
                key(k),
                format!(
                    "is not a key of shape \"{shape_name}\" in {dim}D (it takes: {})",
                    allowed.join(", ")
                ),
            ));
        }
    }
    let region_span = Some(reg.span());
    let need = |k: &str| -> CaseError {
        r.at(
            region_span.clone(),
            key(k),
            format!("missing: shape \"{shape_name}\" needs `{k}`"),
        )
    };

    let phase = match (&g.phase, g.shape) {
        (Some(p), ShapeKind::Csv) => return Err(r.at(
            span(p),
            key("phase"),
            "is not used with shape \"csv\": the file's phase column names each particle's phase",
        )),
        (None, ShapeKind::Csv) => None,
        (Some(p), _) => Some(r.phase(p, &key("phase"), phases)?),
        (None, _) => return Err(need("phase")),
    };

    let mut stl_layers = None;
    let shape = match g.shape {
        ShapeKind::Stl => {
            let (shape, layers) = stl_region(r, ctx, g, i)?;
            stl_layers = layers;
            shape
        }
        kind @ (ShapeKind::Box | ShapeKind::Cylinder | ShapeKind::Sphere) => {
            builtin_shape(r, kind, &shape_keys!(g), &key, &need, dim)?
        }
        ShapeKind::Csv => {
            let f = g.file.as_ref().ok_or_else(|| need("file"))?;
            let path = referenced_file(r, ctx, f, key("file"))?;
            Shape::Csv { path }
        }
    };

    let shell = match &g.shell {
        None if g.shape == ShapeKind::Stl => stl_layers,
        Some(n) => {
            let layers = *n.get_ref();
            if !(1..=64).contains(&layers) {
                return Err(r.at(
                    span(n),
                    key("shell"),
                    format!("{layers} is not allowed: expected a number of particle layers from 1 to 64"),
                ));
            }
            Some(layers as u32)
        }
        None => None,
    };

    let temp_init = match &g.temp_init {
        Some(e) => {
            let expr = Expr::parse(e.get_ref()).map_err(|msg| {
                r.at(
                    span(e),
                    key("temp_init"),
                    format!(
                        "{} is not a valid expression of x, y, z: {msg}",
                        quoted_start(e.get_ref(), 60)
                    ),
                )
            })?;
            if !sim.energy_transport {
                return Err(r.at(
                    span(e),
                    key("temp_init"),
                    "sets an initial temperature but simulation.energy_transport = false",
                ));
            }
            Some(expr)
        }
        None => None,
    };

    if let Shape::Stl { mesh, outside } = &shape {
        // A surface beyond the domain loses particles silently: a unit or placement mistake.
        // Within half a spacing no lattice point is lost (and a file's single-precision
        // corners on the domain's faces pass).
        let tol = 0.5 * sim.dx;
        if (0..3).any(|a| mesh.lo[a] < domain.lo[a] - tol || mesh.hi[a] > domain.hi[a] + tol) {
            return Err(r.at(
                span(g.file.as_ref().expect("stl regions have a file")),
                key("file"),
                format!(
                    "{}: the placed mesh spans {} to {}, outside the domain {} to {} by more \
                     than half a particle spacing (check `units`, `translate` and `rotate`)",
                    mesh.file.display(),
                    crate::geometry::stl::point(mesh.lo),
                    crate::geometry::stl::point(mesh.hi),
                    crate::geometry::stl::point(domain.lo),
                    crate::geometry::stl::point(domain.hi)
                ),
            ));
        }
        let _ = outside;
    }

    // A region entirely outside the domain is always a mistake.
    if let Shape::Box { lo, hi } = &shape {
        if (0..dim).any(|a| hi[a] <= domain.lo[a] || lo[a] >= domain.hi[a]) {
            return Err(r.at(
                region_span,
                key("lo"),
                "the box lies entirely outside the domain",
            ));
        }
    }

    Ok(Region {
        phase,
        shape,
        shell,
        temp_init,
    })
}

/// The axis of a rotation: z in 2D (the only one), z by default in 3D.
fn rotation_axis(
    r: &Reporter,
    at: Option<std::ops::Range<usize>>,
    key: &str,
    dimension: usize,
    axis: &Option<AxisName>,
) -> Result<Axis> {
    Ok(match (dimension, axis) {
        (2, None | Some(AxisName::Z)) => Axis::Z,
        (2, Some(_)) => {
            return Err(r.at(at, format!("{key}.axis"), "in 2D a rotation is about z"));
        }
        (_, Some(AxisName::X)) => Axis::X,
        (_, Some(AxisName::Y)) => Axis::Y,
        (_, _) => Axis::Z,
    })
}

/// A MOVINGWALL's motion: translation, rotation, or a table of poses.
fn motion(
    r: &Reporter,
    m: &Spanned<super::file::MotionFile>,
    key: &str,
    dimension: usize,
    start: f64,
    ctx: &mut Context,
) -> Result<super::Motion> {
    use super::file::MotionFile;
    use super::Motion;
    let at = span(m);
    let vector = |v: &[f64], k: &str| r.vector(&Spanned::new(m.span(), v.to_vec()), k, dimension);
    Ok(match m.get_ref() {
        MotionFile::Translation { velocity } => {
            let k = format!("{key}.translation.velocity");
            let velocity = vector(velocity, &k)?;
            if let Some(bad) = velocity.iter().find(|v| !limits::VELOCITY.contains(**v)) {
                return Err(r.at(
                    at,
                    k,
                    format!(
                        "component {} is not allowed: expected {}",
                        Num(*bad),
                        limits::VELOCITY.describe()
                    ),
                ));
            }
            Motion::Translation { velocity, start }
        }
        MotionFile::Rotation {
            center,
            rpm,
            axis,
            max_rpm_step,
        } => {
            if let Err(msg) = limits::RPM.check(*rpm) {
                return Err(r.at(at, format!("{key}.rotation.rpm"), msg));
            }
            let max_rpm_step = match max_rpm_step {
                None => super::DEFAULT_MAX_RPM_STEP,
                Some(x) if x.is_finite() && *x > 0.0 => *x,
                Some(x) => {
                    return Err(r.at(
                        at,
                        format!("{key}.rotation.max_rpm_step"),
                        format!(
                            "{} is not allowed: expected a positive number of rpm",
                            Num(*x)
                        ),
                    ))
                }
            };
            Motion::Rotation {
                center: vector(center, &format!("{key}.rotation.center"))?,
                omega: rpm * 2.0 * std::f64::consts::PI / 60.0,
                axis: rotation_axis(r, at.clone(), &format!("{key}.rotation"), dimension, axis)?,
                start,
                max_rpm_step,
            }
        }
        MotionFile::Table {
            center,
            axis,
            rows,
            file,
        } => {
            let k = format!("{key}.table");
            let width = dimension + 2;
            let columns = if dimension == 3 {
                "t, dx, dy, dz, angle"
            } else {
                "t, dx, dy, angle"
            };
            let rows: Vec<Vec<f64>> = match (rows, file) {
                (Some(rows), None) => rows.clone(),
                (None, Some(f)) => {
                    let path = referenced_file(r, ctx, f, format!("{k}.file"))?;
                    read_pose_table(r, at.clone(), &k, &path, dimension)?
                }
                _ => {
                    return Err(r.at(
                        at,
                        k,
                        format!(
                            "needs exactly one of rows = [[{columns}], ..] or file = \"poses.csv\""
                        ),
                    ))
                }
            };
            if rows.is_empty() {
                return Err(r.at(
                    at,
                    format!("{k}.rows"),
                    "is empty: expected at least one pose",
                ));
            }
            let (mut time, mut offset, mut angle) = (Vec::new(), Vec::new(), Vec::new());
            for (n, row) in rows.iter().enumerate() {
                if row.len() != width {
                    return Err(r.at(
                        at,
                        format!("{k}.rows[{n}]"),
                        format!("has {} numbers, expected {width}: [{columns}] (time [s], offset of the pivot [m], angle [deg])", row.len()),
                    ));
                }
                if let Some(bad) = row.iter().find(|x| !x.is_finite()) {
                    return Err(r.at(
                        at,
                        format!("{k}.rows[{n}]"),
                        format!("{} is not finite", Num(*bad)),
                    ));
                }
                if let Some(&prev) = time.last() {
                    if row[0] <= prev {
                        return Err(r.at(
                            at,
                            format!("{k}.rows[{n}]"),
                            format!("time {} s is not after the previous row's {} s: times must increase", Num(row[0]), Num(prev)),
                        ));
                    }
                }
                time.push(row[0]);
                let mut d = [0.0; 3];
                d[..dimension].copy_from_slice(&row[1..=dimension]);
                offset.push(d);
                angle.push(row[width - 1].to_radians());
            }
            let center = match center {
                Some(c) => vector(c, &format!("{k}.center"))?,
                None => [0.0; 3],
            };
            Motion::Table {
                center,
                axis: rotation_axis(r, at, &k, dimension, axis)?,
                time,
                offset,
                angle,
            }
        }
    })
}

/// A pose table from CSV: header `t,dx,dy[,dz],angle`, one pose a row.
fn read_pose_table(
    r: &Reporter,
    at: Option<std::ops::Range<usize>>,
    key: &str,
    path: &Path,
    dimension: usize,
) -> Result<Vec<Vec<f64>>> {
    let err = |message: String| {
        r.at(
            at.clone(),
            format!("{key}.file"),
            format!("{}: {message}", path.display()),
        )
    };
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| err(e.to_string()))?;
    let names: &[&str] = if dimension == 3 {
        &["t", "dx", "dy", "dz", "angle"]
    } else {
        &["t", "dx", "dy", "angle"]
    };
    let headers = reader.headers().map_err(|e| err(e.to_string()))?.clone();
    let cols = names
        .iter()
        .map(|n| {
            headers.iter().position(|h| h == *n).ok_or_else(|| {
                err(format!(
                    "has no column {n:?}; expected the header {}",
                    names.join(",")
                ))
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let mut rows = Vec::new();
    for (n, record) in reader.records().enumerate() {
        let record = record.map_err(|e| err(e.to_string()))?;
        let row = cols
            .iter()
            .map(|&c| {
                let s = record.get(c).unwrap_or("");
                s.parse::<f64>().map_err(|_| {
                    err(format!(
                        "line {}: {s:?} in column {:?} is not a number",
                        n + 2,
                        &headers[c]
                    ))
                })
            })
            .collect::<Result<Vec<_>>>()?;
        rows.push(row);
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::is_identifier;

    #[test]
    fn identifiers() {
        assert!(is_identifier("oil"));
        assert!(is_identifier("_wall2"));
        assert!(!is_identifier("2wall"));
        assert!(!is_identifier("oil.T"));
        assert!(!is_identifier("oil tank"));
        assert!(!is_identifier(""));
    }
}
