"""Convergence of the lumped capsule's field with the number of lumps, against the continuous-shell reference.

Frame K, SI.  Gauss–Legendre lumps converge exponentially, equal cells as 1/N (docs/capsule.md has the measured
tables).
"""

from __future__ import annotations

import numpy as np

from eptest_drake.capsule.lump_fields import lump_acceleration, lump_gravity_gradient
from eptest_drake.capsule.reference import shell_field_reference, shell_gradient_reference
from eptest_drake.capsule.shell import Lumps, shell_lumps

__all__ = ["convergence_table", "fit_loglog_slope"]


def convergence_table(cfg, p_K_m, n_list, method: str | None = None) -> list[dict]:
    """Convergence of the lumped capsule's acceleration (and gradient tensor) at ``p_K_m`` with the node count.

    ``cfg``: a CapsuleConfig (its ``discretization`` is used unless ``method`` is given); ``p_K_m`` (3,) [m, in
    K], strictly inside; ``n_list``: requested ``n_nodes`` values.  The reference is the continuous shell
    (:func:`shell_field_reference`, :func:`shell_gradient_reference`) plus the exact field of the extra point
    masses.  Returns one dict per entry, all plain Python types (ready for ``json.dump``/``csv.DictWriter``):

    ``n_nodes`` (requested), ``n_lumps`` (actual shell lumps), ``method``, ``accel_m_s2`` ([gx, gy, gz]),
    ``rel_error`` (|g_N − g_ref| / |g_ref|), ``gradient_rel_error`` (‖Γ_N − Γ_ref‖_F / ‖Γ_ref‖_F).

    Tested in: tests/test_capsule.py::test_convergence_table_is_plain_data_and_includes_extras,
    tests/test_capsule.py::test_gauss_legendre_converges_spectrally_to_1e12_by_1e4.
    """
    method = cfg.discretization if method is None else method
    p = np.asarray(p_K_m, dtype=float).reshape(3)
    g_ref = shell_field_reference(cfg.radius_m, cfg.height_m, cfg.mass_kg, p)
    T_ref = shell_gradient_reference(cfg.radius_m, cfg.height_m, cfg.mass_kg, p)
    extras = [(float(e.mass_kg), np.asarray(e.p_KM_K_m, dtype=float)) for e in cfg.extra_point_masses]
    if extras:
        ex = Lumps(p_KL_K=np.array([q for _, q in extras]).reshape(-1, 3), mass_kg=np.array([m for m, _ in extras]))
        g_ref = g_ref + lump_acceleration(ex, p)
        T_ref = T_ref + lump_gravity_gradient(ex, p)
    rows = []
    for n in n_list:
        shell = shell_lumps(cfg.radius_m, cfg.height_m, cfg.mass_kg, int(n), method)
        lumps = shell
        if extras:
            lumps = Lumps(p_KL_K=np.concatenate([shell.p_KL_K, ex.p_KL_K]),
                          mass_kg=np.concatenate([shell.mass_kg, ex.mass_kg]))
        g = lump_acceleration(lumps, p)
        T = lump_gravity_gradient(lumps, p)
        rows.append({
            "n_nodes": int(n),
            "n_lumps": int(shell.mass_kg.size),
            "method": str(method),
            "accel_m_s2": [float(v) for v in g],
            "rel_error": float(np.linalg.norm(g - g_ref) / np.linalg.norm(g_ref)),
            "gradient_rel_error": float(np.linalg.norm(T - T_ref) / np.linalg.norm(T_ref)),
        })
    return rows


def fit_loglog_slope(n, err) -> float:
    """Least-squares slope of log(err) against log(n) (the algebraic convergence order; −1 means 1/N), with
    :func:`numpy.polyfit`.  Tested in: tests/test_capsule.py::test_fit_loglog_slope_closed_form.
    """
    n, err = np.asarray(n, dtype=float), np.asarray(err, dtype=float)
    return float(np.polyfit(np.log(n), np.log(err), 1)[0])
