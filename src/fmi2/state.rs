//! The FMI 2.0 Co-Simulation state machine: which calls each state allows, in one table,
//! the way the standard's reference FMUs check it before any work is done.

/// Instance states (FMI 2.0 §4.2.4, co-simulation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
    Fatal,
}

impl State {
    const fn bit(self) -> u16 {
        1 << self as u16
    }
}

/// A set of states, as a bit mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mask(u16);

const fn mask(states: &[State]) -> Mask {
    let mut m = 0;
    let mut i = 0;
    while i < states.len() {
        m |= states[i].bit();
        i += 1;
    }
    Mask(m)
}

use State::*;

impl Mask {
    pub const fn contains(self, s: State) -> bool {
        self.0 & s.bit() != 0
    }

    /// Every state in which an instance exists and is not fatally broken.
    pub const ALIVE: Mask = mask(&[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
    ]);
    pub const SET_DEBUG_LOGGING: Mask = Self::ALIVE;
    pub const FREE_INSTANCE: Mask = mask(&[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
        Fatal,
    ]);
    pub const SETUP_EXPERIMENT: Mask = mask(&[Instantiated]);
    pub const ENTER_INITIALIZATION_MODE: Mask = mask(&[Instantiated]);
    pub const EXIT_INITIALIZATION_MODE: Mask = mask(&[InitializationMode]);
    pub const TERMINATE: Mask = mask(&[StepComplete, StepFailed]);
    pub const RESET: Mask = Self::ALIVE;
    pub const GET: Mask = mask(&[
        InitializationMode,
        StepComplete,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
    ]);
    pub const SET: Mask = mask(&[Instantiated, InitializationMode, StepComplete]);
    pub const FMU_STATE: Mask = Self::ALIVE;
    pub const DIRECTIONAL_DERIVATIVE: Mask = Self::GET;
    pub const SET_INPUT_DERIVATIVES: Mask = mask(&[Instantiated, InitializationMode, StepComplete]);
    pub const GET_OUTPUT_DERIVATIVES: Mask =
        mask(&[StepComplete, StepFailed, StepCanceled, Terminated, Error]);
    pub const DO_STEP: Mask = mask(&[StepComplete]);
    /// Steps never run asynchronously, so there is never a step to cancel.
    pub const CANCEL_STEP: Mask = mask(&[]);
    pub const GET_STATUS: Mask = mask(&[StepComplete, StepFailed, Terminated]);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_follows_the_standard() {
        assert!(Mask::DO_STEP.contains(StepComplete));
        assert!(!Mask::DO_STEP.contains(InitializationMode));
        assert!(!Mask::DO_STEP.contains(Terminated));
        assert!(Mask::SETUP_EXPERIMENT.contains(Instantiated));
        assert!(!Mask::SETUP_EXPERIMENT.contains(StepComplete));
        assert!(!Mask::GET.contains(Instantiated));
        assert!(Mask::GET.contains(Error));
        assert!(!Mask::SET.contains(Terminated));
        assert!(Mask::TERMINATE.contains(StepFailed));
        assert!(!Mask::EXIT_INITIALIZATION_MODE.contains(Instantiated));
        // After fmi2Fatal only fmi2FreeInstance is allowed.
        for m in [
            Mask::RESET,
            Mask::GET,
            Mask::SET,
            Mask::FMU_STATE,
            Mask::DO_STEP,
        ] {
            assert!(!m.contains(Fatal));
        }
        assert!(Mask::FREE_INSTANCE.contains(Fatal));
        assert!(!Mask::CANCEL_STEP.contains(StepComplete));
    }
}
