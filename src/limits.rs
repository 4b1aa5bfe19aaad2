//! What a case may ask of the process it runs in, and which values count as physical.
//!
//! An FMU runs inside someone else's simulator: a case that would allocate more than the
//! machine has, or a call that would never return, takes the host down with it. So the work
//! and memory a case needs are estimated from the case before anything is built, and refused
//! past a budget with the estimate and the limit in the message; every value that comes in
//! (case file, FMI setter, restored state) is checked against a stated physical range.
//!
//! The budgets have defaults that fit a 24 GiB workstation; a case raises (or lowers) them in
//! its `[limits]` table, and an environment variable overrides both (for a host that knows
//! its own machine): `SPH_THERMAL_MAX_PARTICLES`, `SPH_THERMAL_MAX_BYTES`,
//! `SPH_THERMAL_MAX_SUBSTEPS`.

/// Resource budgets of one case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Particles a case may generate.
    pub max_particles: u64,
    /// Bytes the solver may hold (estimated before it is built).
    pub max_bytes: u64,
    /// Substeps one call (an FMI communication step, an output interval of a run) may take.
    pub max_substeps: u64,
}

impl Limits {
    pub const DEFAULT_MAX_PARTICLES: u64 = 20_000_000;
    pub const DEFAULT_MAX_BYTES: u64 = 16 << 30;
    pub const DEFAULT_MAX_SUBSTEPS: u64 = 10_000_000;

    /// Environment variables that override the case's limits.
    pub const ENV_PARTICLES: &'static str = "SPH_THERMAL_MAX_PARTICLES";
    pub const ENV_BYTES: &'static str = "SPH_THERMAL_MAX_BYTES";
    pub const ENV_SUBSTEPS: &'static str = "SPH_THERMAL_MAX_SUBSTEPS";
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_particles: Self::DEFAULT_MAX_PARTICLES,
            max_bytes: Self::DEFAULT_MAX_BYTES,
            max_substeps: Self::DEFAULT_MAX_SUBSTEPS,
        }
    }
}

/// Lattice spacings a domain may span along one axis. Cell and lattice indices stay within
/// 64 bits below it (2e6 spacings: 2 km at dx = 1 mm); a wider domain is a unit mistake.
pub const MAX_SPACINGS_PER_AXIS: f64 = 2e6;

/// Rows of the monitor CSV a run may write (at about 200 bytes a row, 200 MB).
pub const MAX_MONITOR_ROWS: f64 = 1e6;

/// VTK files a run may write.
pub const MAX_VTK_FILES: f64 = 1e4;

/// A closed range of accepted values with its unit, for messages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    /// Whether `lo` itself is excluded (temperatures must be above 0 K).
    pub lo_open: bool,
    pub unit: &'static str,
}

impl Range {
    const fn closed(lo: f64, hi: f64, unit: &'static str) -> Self {
        Range {
            lo,
            hi,
            lo_open: false,
            unit,
        }
    }

    pub fn contains(&self, x: f64) -> bool {
        x.is_finite()
            && (if self.lo_open {
                x > self.lo
            } else {
                x >= self.lo
            })
            && x <= self.hi
    }

    /// "a value in (0, 1e5] K", for messages.
    pub fn describe(&self) -> String {
        let open = if self.lo_open { "(" } else { "[" };
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        format!(
            "a value in {open}{}, {}]{unit}",
            crate::Num(self.lo),
            crate::Num(self.hi)
        )
    }

    /// `x` for a message about this range: short, unless that would print a value just
    /// past a bound as the bound itself (then every digit: `1.0000000000000002e9`).
    pub fn show(&self, x: f64) -> String {
        let short = crate::Num(x).to_string();
        let blurred = [self.lo, self.hi]
            .iter()
            .any(|&b| b != x && crate::Num(b).to_string() == short);
        if blurred {
            format!("{x:e}")
        } else {
            short
        }
    }

    /// `Ok(x)` inside the range, otherwise the message "`x` is outside ...".
    pub fn check(&self, x: f64) -> Result<f64, String> {
        if self.contains(x) {
            Ok(x)
        } else {
            Err(format!(
                "{} is not allowed: expected {}",
                self.show(x),
                self.describe()
            ))
        }
    }
}

/// Absolute temperature: above 0 K, at most 10^5 K (far past any material's melting point;
/// a value beyond is a unit or sign mistake, not a case).
pub const TEMPERATURE: Range = Range {
    lo: 0.0,
    hi: 1e5,
    lo_open: true,
    unit: "K",
};
/// Reference density: aerogels and low-pressure gases to osmium, with margin.
pub const DENSITY: Range = Range::closed(1e-3, 1e5, "kg/m^3");
/// Specific heat capacity (hydrogen has 1.4e4).
pub const HEAT_CAP: Range = Range::closed(1e-2, 1e6, "J/kg/K");
/// Thermal conductivity: from insulating foams to far past diamond (2.2e3): an "ideal"
/// isothermal wall is modelled with a conductivity thousands of times the fluid's.
pub const HEAT_COND: Range = Range::closed(1e-6, 1e9, "W/m/K");
/// Heat generated inside a wall, either sign [W].
pub const HEAT_SOURCE: Range = Range::closed(-1e12, 1e12, "W");
/// Conductance of a Robin interface to the outside (`P.G_ext`): 0 is adiabatic; 1e9 W/K
/// holds the surface at `T_ext` for any wall a case can hold.
pub const CONDUCTANCE: Range = Range::closed(0.0, 1e9, "W/K");
/// Dynamic viscosity (pitch is about 1e8; oils are 1e-3 .. 1).
pub const VISCOSITY: Range = Range::closed(0.0, 1e8, "Pa s");
/// Speed of sound of the weakly-compressible fluid.
pub const SOUND_SPEED: Range = Range::closed(1e-6, 1e5, "m/s");
/// Each component of the body force.
pub const GRAVITY: Range = Range::closed(-1e6, 1e6, "m/s^2");
/// Speed of a moving wall (rotation in rpm is checked as its rim speed would be absurd
/// well before this).
pub const RPM: Range = Range::closed(-1e7, 1e7, "rpm");
/// Mass flow through an inlet.
/// Thermal acceleration `S` of a moving-fluid case (physics.md §7): the flow runs `h / S` of
/// its own time per physical step `h`. Past 1e4 the solids' scaled steps are shorter than any
/// acoustic step and the quasi-steady flow is out of reach of every real machine's `τ_s`.
pub const THERMAL_ACCELERATION: Range = Range::closed(1.0, 1e4, "");
pub const MASS_FLOW: Range = Range::closed(0.0, 1e6, "kg/s");
/// Translation speed of a moving wall.
pub const VELOCITY: Range = Range::closed(-1e5, 1e5, "m/s");

/// Relative resolution a time grid must keep: a step `h` at time `t` is refused when
/// `t + h` cannot be told from `t` to better than this fraction of `h`.
pub const TIME_RESOLUTION: f64 = 1e-6;

/// Whether stepping from `t` by `h` lands within [`TIME_RESOLUTION`] of `h` (at large `t`,
/// `t + h` rounds: from t = 1e16 s a step of 1 s cannot be represented at all).
pub fn resolves(t: f64, h: f64) -> bool {
    let end = t + h;
    end.is_finite() && ((end - t) - h).abs() <= TIME_RESOLUTION * h.abs()
}

/// A count as a short number for messages (1.2e7, 350).
pub fn count(n: f64) -> String {
    if n.is_infinite() {
        "more than 1e308".into()
    } else if n < 1e6 {
        format!("{n:.0}")
    } else {
        format!("{n:.3e}")
    }
}

/// Bytes as a short number for messages.
pub fn bytes(n: f64) -> String {
    const GIB: f64 = (1u64 << 30) as f64;
    const MIB: f64 = (1u64 << 20) as f64;
    if n >= GIB {
        format!("{:.2} GiB", n / GIB)
    } else {
        format!("{:.1} MiB", n / MIB)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_refuse_non_finite_and_out_of_range_values() {
        assert!(TEMPERATURE.contains(300.0));
        assert!(!TEMPERATURE.contains(0.0));
        assert!(!TEMPERATURE.contains(1e308));
        assert!(!TEMPERATURE.contains(f64::NAN));
        assert!(!HEAT_COND.contains(f64::INFINITY));
        assert!(HEAT_SOURCE.contains(-5.0));
        let msg = HEAT_COND.check(1e308).unwrap_err();
        assert!(msg.contains("1e308") && msg.contains("W/m/K"), "{msg}");
        assert_eq!(TEMPERATURE.describe(), "a value in (0, 100000] K");
        // Just past a bound: not printed as the bound.
        let past = f64::from_bits(1e9f64.to_bits() + 1);
        let r = Range::closed(0.0, 1e9, "");
        let msg = r.check(past).unwrap_err();
        assert!(
            msg.starts_with("1.0000000000000001e9 is not allowed"),
            "{msg}"
        );
        assert_eq!(r.show(5e8), "500000000");
    }

    #[test]
    fn time_resolution() {
        assert!(resolves(0.0, 1e-6));
        assert!(resolves(3600.0, 1e-3));
        assert!(!resolves(1e16, 1.0));
        assert!(!resolves(1e19, 1.0));
        assert!(!resolves(1.0, f64::INFINITY));
    }
}
