//! Where a step's time goes, pass by pass: the benchmark prints each pass's share, so a
//! regression points at its pass (as splashsurf's per-stage benchmarks do).

use std::time::{Duration, Instant};

/// The passes of a step, in the order a moving step runs them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pass {
    /// Moving fluid: half kicks, drift, walls to their poses.
    Integrate,
    /// Density rates at the half-step velocities.
    Continuity,
    /// Re-sorting particles into cells (and the check whether that is due).
    Sort,
    /// Wall pressures and no-slip velocities from the fluid around them.
    WallState,
    /// Fluid accelerations and density rates.
    FluidRates,
    /// Particle shifting directions.
    Shifting,
    /// The energy equation (conduction sweep, wall energy, Robin exchange).
    Energy,
    /// The stable step from the current velocities and accelerations.
    StepBound,
    /// Health checks of every particle.
    Checks,
}

impl Pass {
    pub const ALL: [Pass; 9] = [
        Pass::Integrate,
        Pass::Continuity,
        Pass::Sort,
        Pass::WallState,
        Pass::FluidRates,
        Pass::Shifting,
        Pass::Energy,
        Pass::StepBound,
        Pass::Checks,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Pass::Integrate => "integrate",
            Pass::Continuity => "continuity",
            Pass::Sort => "sort",
            Pass::WallState => "wall state",
            Pass::FluidRates => "fluid rates",
            Pass::Shifting => "shifting",
            Pass::Energy => "energy",
            Pass::StepBound => "step bound",
            Pass::Checks => "checks",
        }
    }
}

/// Time spent in each pass since the solver was made or the profile reset.
#[derive(Debug, Clone, Default)]
pub struct Profile {
    spent: [Duration; Pass::ALL.len()],
}

impl Profile {
    pub fn add(&mut self, pass: Pass, since: Instant) {
        self.spent[pass as usize] += since.elapsed();
    }

    pub fn spent(&self, pass: Pass) -> Duration {
        self.spent[pass as usize]
    }

    pub fn total(&self) -> Duration {
        self.spent.iter().sum()
    }
}
