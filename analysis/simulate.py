"""Free fall of the full Diagram and its EP estimate, under one import path (paper "Detector Dynamics",
Figures 10-12).  The work is done by four modules with one job each; their public names are re-exported here:

- :mod:`~eptest_drake.analysis.fall`: run a fall (:func:`run_fall`) into a :class:`FallRecord`, with the
  integrator settings (:func:`fall_simulator_config`, :func:`configure_integrator`: Drake's SimulatorConfig);
- :mod:`~eptest_drake.analysis.accelerometer`: the accelerometer response (:func:`accelerometer_response`);
- :mod:`~eptest_drake.analysis.ep_estimate`: the EP template and estimator (:func:`ep_template`,
  :func:`estimate_eta`, :class:`EtaEstimate`, :func:`noise_sigma_mc`);
- :mod:`~eptest_drake.analysis.fall_checks`: torque-free invariants and step convergence
  (:func:`torque_free_invariants`, :func:`step_convergence`).
"""

from .accelerometer import accelerometer_response
from .ep_estimate import EtaEstimate, ep_template, estimate_eta, noise_sigma_mc
from .fall import (
    FallRecord,
    attitudes_from_states,
    configure_integrator,
    fall_simulator_config,
    print_to_stderr,
    run_fall,
)
from .fall_checks import step_convergence, torque_free_invariants

__all__ = ["FallRecord", "run_fall", "print_to_stderr", "configure_integrator", "fall_simulator_config",
           "attitudes_from_states", "accelerometer_response", "ep_template", "EtaEstimate", "estimate_eta",
           "noise_sigma_mc", "step_convergence", "torque_free_invariants"]
