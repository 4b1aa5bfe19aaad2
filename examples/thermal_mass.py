"""The system side of the coupling example: a lumped thermal mass (the housing's cooling
jacket) with a conductance to ambient, as an FMU built by pythonfmu:

    pythonfmu build -f examples/thermal_mass.py -d target/fmu

Energy: C dT/dt = Q - G (T - T_amb) over each communication step, the received heat flow Q
held (so the heat it receives over a step is exactly Q * h) and the loss to ambient taken at
the step's end (backward Euler: stable and smooth at any step, where an explicit loss rings
once h G / C passes 1 and diverges past 2).
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class ThermalMass(Fmi2Slave):
    author = "sph-thermal"
    description = "Lumped thermal mass with a conductance to ambient"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.C = 400.0  # heat capacity [J/K]
        self.G = 0.2  # conductance to ambient [W/K]
        self.T_amb = 300.0  # ambient temperature [K]
        self.T = 320.0  # temperature [K]
        self.Q = 0.0  # heat flow into the mass [W]
        self.E_loss = 0.0  # energy lost to ambient [J]
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        self.register_variable(Real("C", **fixed))
        self.register_variable(Real("G", **fixed))
        self.register_variable(Real("T_amb", **fixed))
        self.register_variable(Real("T", causality=Fmi2Causality.output))
        self.register_variable(Real("E_loss", causality=Fmi2Causality.output))
        self.register_variable(Real("Q", causality=Fmi2Causality.input))

    def do_step(self, current_time, step_size):
        a = step_size * self.G / self.C
        self.T = (self.T + step_size * self.Q / self.C + a * self.T_amb) / (1.0 + a)
        self.E_loss += step_size * self.G * (self.T - self.T_amb)
        return True
