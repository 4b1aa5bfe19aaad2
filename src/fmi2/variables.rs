//! The FMI variables of a case and their value references, generated from its phases.
//!
//! Per wall phase `P`: `P.T` (input when the wall holds its temperature, output when it
//! evolves), outputs `P.Q`, `P.E`, `P.q`, `P.htc`, `P.T_ref`, and for evolving walls the input
//! `P.Q_in`. Per fluid `F`: outputs `F.T_mean`, `F.T_min`, `F.T_max`. Per phase: parameters
//! `P.temp_0`, `P.heat_cap`, `P.heat_cond`; and the output `stored_energy`. Value references
//! count from 0 in the order outputs and inputs by phase, `stored_energy`, parameters.

use crate::case::{Case, PhaseKind};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    Input,
    Output,
}

impl Causality {
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
        }
    }
}

/// A phase property that is an FMI parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Property {
    Temp0,
    HeatCap,
    HeatCond,
}

/// What a variable stands for, by phase index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Wall temperature: the prescribed value (input) or the mean (output).
    WallT(usize),
    WallHeatFlow(usize),
    WallEnergy(usize),
    WallHeatFlux(usize),
    WallHtc(usize),
    WallTRef(usize),
    WallHeatIn(usize),
    /// Robin interface: outside temperature and conductance (inputs), heat taken in (output).
    WallTExt(usize),
    WallGExt(usize),
    WallQExt(usize),
    FluidTMean(usize),
    FluidTMin(usize),
    FluidTMax(usize),
    StoredEnergy,
    Param(usize, Property),
    /// Speed of a rotating wall (input).
    WallRpm(usize),
    /// Body force on the fluid along one axis (input).
    Gravity(usize),
    /// A temperature region's temperature (input) and heat into the fluid (output).
    HoldT(usize),
    HoldQ(usize),
    /// An inlet's mass flow and temperature (inputs), the mass flow it delivered and its
    /// enthalpy flow (outputs).
    InletMdot(usize),
    InletT(usize),
    InletDelivered(usize),
    InletH(usize),
    /// What left through an outlet: mass flow, mass-weighted temperature, enthalpy flow.
    OutletMdot(usize),
    OutletT(usize),
    OutletH(usize),
    /// Mass of a fluid phase in the simulation (cases with inlets or outlets).
    FluidMass(usize),
    /// The thermal acceleration `S` of a moving-fluid case (a parameter).
    ThermalAcceleration,
}

impl Role {
    /// Whether this is an input of a Robin interface.
    pub fn is_external(self) -> bool {
        matches!(self, Role::WallTExt(_) | Role::WallGExt(_))
    }

    /// The values a settable variable (input or parameter) accepts: the case file's ranges
    /// (`crate::limits`), so a value the case file would refuse is refused through FMI too.
    pub fn accepted(self) -> crate::limits::Range {
        use crate::limits;
        match self {
            Role::WallHeatIn(_) => limits::HEAT_SOURCE,
            Role::WallGExt(_) => limits::CONDUCTANCE,
            Role::WallRpm(_) => limits::RPM,
            Role::Gravity(_) => limits::GRAVITY,
            Role::HoldT(_) | Role::InletT(_) => limits::TEMPERATURE,
            Role::InletMdot(_) => limits::MASS_FLOW,
            Role::ThermalAcceleration => limits::THERMAL_ACCELERATION,
            Role::Param(_, Property::HeatCap) => limits::HEAT_CAP,
            Role::Param(_, Property::HeatCond) => limits::HEAT_COND,
            _ => limits::TEMPERATURE,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub vr: u32,
    pub name: String,
    pub description: String,
    pub causality: Causality,
    pub unit: &'static str,
    /// Start value (inputs and parameters); outputs are calculated.
    pub start: Option<f64>,
    pub role: Role,
}

impl Variable {
    pub fn variability(&self) -> &'static str {
        match self.causality {
            Causality::Parameter => "fixed",
            _ => "continuous",
        }
    }

    /// The `initial` attribute: parameters are exact, outputs calculated, inputs have none.
    pub fn initial(&self) -> Option<&'static str> {
        match self.causality {
            Causality::Parameter => Some("exact"),
            Causality::Output => Some("calculated"),
            Causality::Input => None,
        }
    }
}

/// Every variable of the case, in value-reference order.
pub fn variables(case: &Case) -> Vec<Variable> {
    let mut vars: Vec<Variable> = Vec::new();
    let mut add = |name: String,
                   description: String,
                   causality: Causality,
                   unit: &'static str,
                   start: Option<f64>,
                   role: Role| {
        vars.push(Variable {
            vr: vars.len() as u32,
            name,
            description,
            causality,
            unit,
            start,
            role,
        })
    };
    use Causality::*;
    for (pi, p) in case.phases.iter().enumerate() {
        let n = &p.name;
        if p.kind.is_wall() {
            if p.evolve_temp {
                add(
                    format!("{n}.T"),
                    format!("Mean temperature of wall {n}"),
                    Output,
                    "K",
                    None,
                    Role::WallT(pi),
                );
            } else {
                add(
                    format!("{n}.T"),
                    format!("Prescribed temperature of wall {n}"),
                    Input,
                    "K",
                    Some(p.temp_0),
                    Role::WallT(pi),
                );
            }
            add(format!("{n}.Q"), format!("Heat flow from wall {n} into its surroundings, averaged over the last communication step"), Output, "W", None, Role::WallHeatFlow(pi));
            add(
                format!("{n}.E"),
                format!("Energy that has left wall {n} since the start"),
                Output,
                "J",
                None,
                Role::WallEnergy(pi),
            );
            add(
                format!("{n}.q"),
                format!("Mean heat flux Q / A over the wetted area of wall {n}"),
                Output,
                "W/m2",
                None,
                Role::WallHeatFlux(pi),
            );
            add(
                format!("{n}.htc"),
                format!("Heat transfer coefficient q / (T_surface - T_ref) of wall {n}"),
                Output,
                "W/(m2.K)",
                None,
                Role::WallHtc(pi),
            );
            add(
                format!("{n}.T_ref"),
                format!("Near-wall reference temperature of the surroundings of wall {n}"),
                Output,
                "K",
                None,
                Role::WallTRef(pi),
            );
            if p.evolve_temp {
                add(
                    format!("{n}.Q_in"),
                    format!("Heat generated inside wall {n}, spread over its particles"),
                    Input,
                    "W",
                    Some(0.0),
                    Role::WallHeatIn(pi),
                );
            }
            if p.robin {
                add(
                    format!("{n}.T_ext"),
                    format!("Outside temperature of the Robin interface of wall {n}"),
                    Input,
                    "K",
                    Some(p.temp_0),
                    Role::WallTExt(pi),
                );
                add(
                    format!("{n}.G_ext"),
                    format!("Conductance of the Robin interface of wall {n} to the outside (0: adiabatic)"),
                    Input,
                    "W/K",
                    Some(0.0),
                    Role::WallGExt(pi),
                );
                add(
                    format!("{n}.Q_ext"),
                    format!("Heat into wall {n} from the outside through its Robin interface, G_ext (T_ext - T_surface), averaged over the last communication step"),
                    Output,
                    "W",
                    None,
                    Role::WallQExt(pi),
                );
            }
        } else if p.kind == PhaseKind::Fluid {
            add(
                format!("{n}.T_mean"),
                format!("Mass-weighted mean temperature of fluid {n}"),
                Output,
                "K",
                None,
                Role::FluidTMean(pi),
            );
            add(
                format!("{n}.T_min"),
                format!("Lowest particle temperature of fluid {n}"),
                Output,
                "K",
                None,
                Role::FluidTMin(pi),
            );
            add(
                format!("{n}.T_max"),
                format!("Highest particle temperature of fluid {n}"),
                Output,
                "K",
                None,
                Role::FluidTMax(pi),
            );
        }
    }
    let reference = case.simulation.enthalpy_reference;
    add(
        "stored_energy".into(),
        if reference == 0.0 {
            "Heat stored in the evolving particles, sum of m cp T over fluids and evolving walls"
                .into()
        } else {
            format!(
                "Heat stored in the evolving particles, sum of m cp (T - {} K) over fluids and \
                 evolving walls",
                crate::Num(reference)
            )
        },
        Output,
        "J",
        None,
        Role::StoredEnergy,
    );
    for (pi, p) in case.phases.iter().enumerate() {
        let n = &p.name;
        add(
            format!("{n}.temp_0"),
            format!("Initial temperature of phase {n}"),
            Parameter,
            "K",
            Some(p.temp_0),
            Role::Param(pi, Property::Temp0),
        );
        add(
            format!("{n}.heat_cap"),
            format!("Specific heat capacity of phase {n}"),
            Parameter,
            "J/(kg.K)",
            Some(p.heat_cap),
            Role::Param(pi, Property::HeatCap),
        );
        add(
            format!("{n}.heat_cond"),
            format!("Thermal conductivity of phase {n}"),
            Parameter,
            "W/(m.K)",
            Some(p.heat_cond),
            Role::Param(pi, Property::HeatCond),
        );
    }
    // The operating point, after everything else (so the value references of cases without
    // it are as they were): each rotating wall's speed, and the body force on a moving fluid.
    for (pi, p) in case.phases.iter().enumerate() {
        if let Some(crate::case::Motion::Rotation {
            omega,
            max_rpm_step,
            ..
        }) = &p.motion
        {
            let n = &p.name;
            add(
                format!("{n}.rpm"),
                format!(
                    "Speed of wall {n} about its axis (a change is reached at a constant \
                     acceleration over the next communication step; at most {} rpm a step)",
                    crate::Num(*max_rpm_step)
                ),
                Input,
                "rpm",
                Some(crate::significant(omega * 60.0 / std::f64::consts::TAU)),
                Role::WallRpm(pi),
            );
        }
    }
    if let Some(f) = &case.simulation.fluid {
        for a in 0..case.simulation.dimension {
            add(
                format!("gravity_{}", ["x", "y", "z"][a]),
                "Body force on the fluid per unit mass (gravity plus the vehicle's acceleration \
                 as the system model has it), held over a communication step"
                    .into(),
                Input,
                "m/s2",
                Some(f.gravity[a]),
                Role::Gravity(a),
            );
        }
    }
    for (k, r) in case.temperature_regions.iter().enumerate() {
        let n = &r.name;
        add(
            format!("{n}.T"),
            format!(
                "Temperature that region {n} holds its fluid at (a heater or cooler in the flow)"
            ),
            Input,
            "K",
            Some(r.temperature),
            Role::HoldT(k),
        );
        add(
            format!("{n}.Q"),
            format!("Heat region {n} puts into the fluid (negative: takes out), averaged over the last communication step"),
            Output,
            "W",
            None,
            Role::HoldQ(k),
        );
    }
    let t_ref = crate::Num(case.simulation.enthalpy_reference);
    for (k, inlet) in case.inlets.iter().enumerate() {
        let n = &inlet.name;
        add(
            format!("{n}.mdot"),
            format!(
                "Mass flow into inlet {n} (the circuit's pump sets it; the fluid enters at \
                 mdot / (rho_0 A) along the inlet's normal), held over a communication step"
            ),
            Input,
            "kg/s",
            Some(inlet.mass_flow),
            Role::InletMdot(k),
        );
        add(
            format!("{n}.T"),
            format!("Temperature of the fluid fed through inlet {n}"),
            Input,
            "K",
            Some(inlet.temperature),
            Role::InletT(k),
        );
        add(
            format!("{n}.mdot_delivered"),
            format!(
                "Mass that crossed the plane of inlet {n} over the last communication step, \
                 per second (whole particles)"
            ),
            Output,
            "kg/s",
            None,
            Role::InletDelivered(k),
        );
        add(
            format!("{n}.H"),
            format!(
                "Enthalpy flow into inlet {n}, mdot cp (T - {t_ref} K), averaged over the last \
                 communication step"
            ),
            Output,
            "W",
            None,
            Role::InletH(k),
        );
    }
    for (k, outlet) in case.outlets.iter().enumerate() {
        let n = &outlet.name;
        add(
            format!("{n}.mdot"),
            format!("Mass flow out through outlet {n}, averaged over the last communication step"),
            Output,
            "kg/s",
            None,
            Role::OutletMdot(k),
        );
        add(
            format!("{n}.T"),
            format!(
                "Mass-weighted temperature of what left through outlet {n} over the last \
                 communication step (the last such value while nothing leaves)"
            ),
            Output,
            "K",
            None,
            Role::OutletT(k),
        );
        add(
            format!("{n}.H"),
            format!(
                "Enthalpy flow out through outlet {n}, sum of m cp (T - {t_ref} K) over the \
                 last communication step, per second"
            ),
            Output,
            "W",
            None,
            Role::OutletH(k),
        );
    }
    if !(case.inlets.is_empty() && case.outlets.is_empty()) {
        for (pi, p) in case.phases.iter().enumerate() {
            if p.kind == PhaseKind::Fluid {
                let n = &p.name;
                add(
                    format!("{n}.mass"),
                    format!("Mass of fluid {n} in the model (inlet buffers included)"),
                    Output,
                    "kg",
                    None,
                    Role::FluidMass(pi),
                );
            }
        }
    }
    // Last of all, so every other value reference of a moving case stays as it was.
    if let (Some(f), true) = (&case.simulation.fluid, case.simulation.energy_transport) {
        add(
            "thermal_acceleration".into(),
            "Thermal acceleration S: per communication step h the flow advances h / S of its \
             own time and evolving walls carry cp / S (physics.md 7); time, rates and energies \
             stay physical. 1: off"
                .into(),
            Parameter,
            "",
            Some(f.thermal_acceleration),
            Role::ThermalAcceleration,
        );
    }
    vars
}
