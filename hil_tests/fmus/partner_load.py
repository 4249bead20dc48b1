from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class PartnerLoad(Fmi2Slave):
    """An FMI 2.0 co-simulation FMU built by pythonfmu in hil_tests/test_fmi_import.py:
    a resistive load of p_nominal_w at 270 V."""

    author = "aea-hil tests"
    description = "A resistive load in Python"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.v_supply = 0.0
        self.p_elec = 0.0
        self.p_nominal_w = 500.0
        self.register_variable(Real("v_supply", causality=Fmi2Causality.input))
        self.register_variable(Real("p_elec", causality=Fmi2Causality.output))
        self.register_variable(Real("p_nominal_w", causality=Fmi2Causality.parameter, variability="tunable"))

    def do_step(self, current_time, step_size):
        self.p_elec = self.p_nominal_w * (self.v_supply / 270.0) ** 2
        return True
