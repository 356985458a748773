"""The detector's linear analysis in one call: the plant, its Drake linearisations at rest and at steady spin,
modes, precession (formula, rigid-package and elastic linearisations), commensurability and consistency checks.

Used by ``eptest-drake modes`` (which writes it), by the simulation's line labels and by the budget.
"""

from __future__ import annotations

import numpy as np

from eptest_drake.config import ConfigError
from eptest_drake.systems.plant import build_detector_plant, package_inertia, release_state, steady_spin_state

from .commensurability import commensurability
from .linearize import linearize_detector
from .modes import PAPER_TORSION_HZ, modes_at_rest, modes_at_spin, stiffness_matrix, torsion_pair
from .precession import package_precession, precession_from_linearization, rigid_package_precession

__all__ = ["linear_analysis"]

TWO_PI = 2.0 * np.pi


def linear_analysis(cfg) -> dict:
    """Compute everything ``eptest-drake modes`` reports (no files): plant, linearisations at rest and at steady
    spin, modes, precession (formula, rigid-package and elastic linearisations), commensurability, checks.

    Returns ``{"dp", "lin_rest", "lin_spin", "rest", "spin", "precession", "commensurability", "checks",
    "torsion"}``: frequencies in Hz, rates in rad/s, moments in kg m², the checks' real parts in 1/s.  The
    paper's torsion pair (2.999, 3.486 Hz, "Numerical cases") is the reference of ``torsion_rel_error``.

    Tested in: tests/test_modes.py::test_modes_command_outputs,
    tests/test_modes.py::test_precession_found_with_the_package_cm_away_from_co and
    tests/test_commensurability.py::test_default_design_verdict
    """
    f_s = float(cfg.release.spin_rate_hz)
    ws = TWO_PI * f_s
    dp = build_detector_plant(cfg.detector)
    lin0 = linearize_detector(dp, steady_spin_state(dp, 0.0))
    rest = modes_at_rest(lin0)
    lin = linearize_detector(dp, release_state(dp, cfg.release, steady=True))
    spin = modes_at_spin(lin, "body")

    formula = package_precession(dp, ws)
    if formula.spinner == "intermediate-axis":
        raise ConfigError(f"detector.C.inertia_kg_m2: the package spins about its intermediate principal axis "
                          f"(I_x = {formula.I_x:.4g} kg m^2 between the transverse moments): unstable, no precession")
    try:
        rigid = rigid_package_precession(cfg.detector, ws)
        elastic = precession_from_linearization(lin)
    except RuntimeError:
        c = float(np.linalg.norm(package_inertia(dp).p_CoScm_C_m))
        raise ConfigError(f"detector: no rigid-body precession mode could be told apart in the linearisation at "
                          f"spin; the package CM is {c:.3g} m from Co, where rigid and elastic shapes mix (tested "
                          f"to 0.19 m; see detector.C.p_BoBcm_B_m)") from None
    elastic_lines = [(m.label, m.frequency_hz) for m in spin if m.kind == "elastic"]
    comm = commensurability(f_s, elastic["body_frame_rad_s"] / TWO_PI, elastic_lines, cfg.modes,
                            exact_precession_hz=formula.body_frame_hz)

    pair = torsion_pair(rest)
    _, asym = stiffness_matrix(lin0)
    ev = np.linalg.eigvals(lin.A_body)
    checks = {
        "rigid_body_modes_at_rest": sum(m.kind == "rigid-body" for m in rest),
        "stiffness_asymmetry_rel": asym,
        "max_real_part_at_spin_1_per_s": float(ev.real.max()),
        "spectral_radius_at_spin_1_per_s": float(np.abs(ev).max()),
        "paper_torsion_hz": {"differential torsion": PAPER_TORSION_HZ[0], "common torsion": PAPER_TORSION_HZ[1]},
        "torsion_rel_error": {k: pair[k] / p - 1.0 for k, p in zip(("differential torsion", "common torsion"),
                                                                   PAPER_TORSION_HZ) if k in pair},
    }
    prec = {
        "body_frame_hz": formula.body_frame_hz,
        "inertial_nutation_hz": formula.inertial_nutation_hz,
        "spinner": formula.spinner,
        "direction": formula.direction,
        "spin_hz": f_s,
        "I_x_kg_m2": formula.I_x, "I_t_kg_m2": formula.I_t,
        "ratio_to_fs": formula.body_frame_hz / f_s,
        "linearized_rigid_package": {"body_frame_hz": rigid["body_frame_rad_s"] / TWO_PI,
                                     "inertial_nutation_hz": rigid["inertial_nutation_rad_s"] / TWO_PI,
                                     "direction": rigid["direction"]},
        "linearized_elastic_detector": {"body_frame_hz": elastic["body_frame_rad_s"] / TWO_PI,
                                        "inertial_nutation_hz": elastic["inertial_nutation_rad_s"] / TWO_PI,
                                        "direction": elastic["direction"]},
    }
    return {"dp": dp, "lin_rest": lin0, "lin_spin": lin, "rest": rest, "spin": spin, "precession": prec,
            "commensurability": comm, "checks": checks, "torsion": pair}
