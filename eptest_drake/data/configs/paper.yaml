# The paper's own run of the fall ("Numerical cases", Figures 10-12): the proof masses released with their
# springs unstretched, so the release rings every elastic mode, and an integrator that keeps that ringing
# (Drake's runge_kutta5 at fixed 0.5 ms steps: the 42-50 Hz lines are integrated to 1e-5 over 28 s; the default
# runge_kutta3 at 2 ms damps them numerically).  Everything else is the embedded default.
simulation:
  release_springs: relaxed
  simulator:
    integration_scheme: runge_kutta5
    max_step_size: 0.0005
    use_error_control: false
