"""The circuit side of the oil-jet example: a well-mixed oil sump with a cooler, as an FMU
built by pythonfmu:

    pythonfmu build -f examples/oil_sump.py -d target/fmu

The sump holds oil of mass M at temperature T; its enthalpy E = M cp (T - T_ref) counts from
the same reference as the SPH FMU's (`enthalpy_reference`, 273.15 K). Over a communication
step it receives what drained from the SPH model (`mdot_in`, `H_in`: the drain's step-averaged
`drain.mdot`, `drain.H`) and gives what the pump delivered to the jets (`mdot_out`, `H_out`:
the jets' `I.mdot_delivered` and `I.H`, which count the particles that actually entered), so
the circuit's mass and energy balance to round-off whatever the step. The cooler takes
`UA (T - T_cool)` at the step's end (backward Euler: stable at any step).
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class OilSump(Fmi2Slave):
    author = "sph-thermal"
    description = "Well-mixed oil sump with a cooler, exchanging mass and enthalpy flows"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.M0 = 0.05  # oil in the sump at the start [kg]
        self.cp = 2000.0  # [J/(kg K)]
        self.T0 = 320.0  # [K]
        self.T_ref = 273.15  # enthalpy reference [K]
        self.UA = 2.0  # cooler conductance [W/K]
        self.T_cool = 300.0  # coolant temperature [K]
        self.mdot_in = self.H_in = self.mdot_out = self.H_out = 0.0
        self.M = self.M0
        self.E = self.M0 * self.cp * (self.T0 - self.T_ref)
        self.T = self.T0
        self.E_cooler = 0.0  # heat the cooler has taken since the start [J]
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        for name in ("M0", "cp", "T0", "T_ref", "UA", "T_cool"):
            self.register_variable(Real(name, **fixed))
        for name in ("mdot_in", "H_in", "mdot_out", "H_out"):
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name in ("T", "M", "E", "E_cooler"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.M = self.M0
        self.E = self.M0 * self.cp * (self.T0 - self.T_ref)
        self.T = self.T0

    def do_step(self, current_time, step_size):
        h = step_size
        self.M += h * (self.mdot_in - self.mdot_out)
        e = self.E + h * (self.H_in - self.H_out)
        # Cooler at the new temperature: E' = e - h UA (T_ref + E' / (M cp) - T_cool).
        a = h * self.UA / (self.M * self.cp)
        new = (e - h * self.UA * (self.T_ref - self.T_cool)) / (1.0 + a)
        self.E_cooler += e - new
        self.E = new
        self.T = self.T_ref + self.E / (self.M * self.cp)
        return True
