"""``eptest-drake gravity``: ordered capsule gravity at the worst location (paper Figures 4 and 5).

Writes into the output directory:

- ``fig4_forces.png`` / ``fig5_torques.png`` (or ``.svg``/``.pdf``): body-frame force (as acceleration, g) and
  torque per order versus spin angle, with the spin-harmonic spectra P0…P8 of the component ``gravity.json``
  reports (a_y, τ_x), for the configured proof mass and for the paper's imperfect one (ΔL/L = ΔM/M =
  ``gravity.imperfection_rel``); values below the measured numerical floor are not drawn as data
  (:mod:`.gravity_figures`);
- ``gravity_orders.csv``: per order, the amplitudes and harmonics behind the figures;
- ``capsule_convergence.csv``: the capsule discretisation's convergence table;
- ``gravity.json``: everything above plus the differential A − B P1 acceleration (the JSON printed by ``--json``);
- the interior map, the detector's path, the largest release speed and the compensation masses
  (:mod:`eptest_drake.app.commands.gravity_map`: ``fig_map.png``, ``fig_map_orders.png``, ``map.npz``,
  ``fig_path.png``, ``fig_compensation.png``; keys ``map``, ``map_checks``, ``path``, ``max_release_speed``,
  ``compensation`` of the JSON).
"""

import csv
from pathlib import Path

import numpy as np

from eptest_drake.analysis.capsule_design import capsule_design

from eptest_drake.capsule import capsule_lumps, convergence_table
from eptest_drake.config import Config, pair_proof_masses
from eptest_drake.model.constants import STANDARD_GRAVITY
from eptest_drake.engines.gravity import N_HARMONICS, capsule_field, differential_P1, imperfect, proof_mass_gravity
from eptest_drake.model.spherical_multipoles import NORMALISATION, inner_moments, moments_table, outer_moments
from eptest_drake.shapes import body_from_config

from .. import jsonio
from ..outputs import atomic_open
from . import gravity_map
from .gravity_figures import ORDER_NAMES, gravity_figure, rounding_twin

__all__ = ["run", "compute", "write", "order_rows", "multipoles_qlm"]

#: the highest degree l of the spherical multipole moments in ``gravity.json``
QLM_L_MAX = 4


def multipoles_qlm(cfg: Config, pair: dict, lumps) -> dict:
    """The spherical multipole moments (:mod:`eptest_drake.model.spherical_multipoles`, its normalisation
    stated in ``normalisation``) to degree :data:`QLM_L_MAX`: the inner moments q_lm of the proof masses A and B
    about their origins in their body frames, from their exact inertia integrals, and the outer moments Q_lm of
    the capsule's lumps about Ko in K (the field inside the capsule); rows ``{"l", "m", "re", "im", "abs"}``,
    m ≥ 0."""
    bodies = {k: body_from_config(pair[k], max(QLM_L_MAX, cfg.gravity.max_order)) for k in ("A", "B")}
    return {"normalisation": NORMALISATION, "l_max": QLM_L_MAX,
            "proof_masses_inner": {k: {"frame": f"{k} (body frame, about {k}o)", "units": "kg m^l",
                                       "moments": moments_table(inner_moments(b.J, QLM_L_MAX))}
                                   for k, b in bodies.items()},
            "capsule_outer": {"frame": "K (about Ko)", "units": "kg m^-(l+1)",
                              "moments": moments_table(outer_moments(lumps.p_KL_K, lumps.mass_kg, QLM_L_MAX))}}


def order_rows(og) -> list[dict]:
    """Per-order summary of an :class:`~eptest_drake.engines.gravity.OrderedGravity` as JSON-able dicts.

    ``force_amplitude_N`` / ``torque_amplitude_Nm``: max over the spin turn of the vector magnitude;
    ``P1_accel_g`` / ``P1_accel_m_s2``: P1 amplitude of the acceleration along the sensitive axis y [g], [m/s²];
    ``force_y_harmonics_N``: P0…P8 amplitudes of F_y.
    """
    fh = og.force_harmonics()
    th = og.torque_harmonics()
    p1 = og.P1_accel_y_g()
    rows = []
    for k in range(og.max_order + 1):
        rows.append({
            "order": k,
            "name": ORDER_NAMES[k] if k < len(ORDER_NAMES) else f"order-{k}",
            "force_amplitude_N": float(np.linalg.norm(og.force_B[:, k], axis=1).max()),
            "torque_amplitude_Nm": float(np.linalg.norm(og.torque_B[:, k], axis=1).max()),
            "accel_amplitude_g": float(np.linalg.norm(og.force_B[:, k], axis=1).max() / og.mass_kg
                                       / STANDARD_GRAVITY),
            "P1_accel_g": float(p1[k]),
            "P1_accel_m_s2": float(p1[k] * STANDARD_GRAVITY),
            "force_y_harmonics_N": [float(v) for v in fh[:, k, 1]],
            "torque_x_harmonics_Nm": [float(v) for v in th[:, k, 0]],
        })
    return rows


def run(cfg: Config, out_dir, progress=lambda m: None) -> dict:
    """Compute (:func:`compute`) and write the gravity outputs; return the JSON-able result."""
    result, parts = compute(cfg, progress)
    write(cfg, result, parts, out_dir, progress)
    return result


def compute(cfg: Config, progress=lambda m: None):
    """The gravity outputs of ``cfg``, writing nothing: ``(result, parts)``, the JSON-able result (its
    designer keys included) and what the figures need (``lumps``, ``T_K``, the ordered gravity ``og`` of the
    proof mass and ``og_imp`` of its imperfect twin ``imp``, the designer outputs with their arrays)."""
    progress = progress or (lambda m: None)
    g = cfg.gravity
    progress(f"capsule: {g.capsule.discretization} lumps, n_nodes={g.capsule.n_nodes}")
    lumps = capsule_lumps(g.capsule)
    T_K = capsule_field(g, lumps)
    progress("ordered gravity of the proof mass, its imperfect twin, and the A/B pair")
    og = proof_mass_gravity(g, g.proof_mass, "gravity.proof_mass", lumps, T_K)
    imp = imperfect(g.proof_mass, g.imperfection_rel)
    og_imp = proof_mass_gravity(g, imp, "gravity.proof_mass", lumps, T_K)
    pair = pair_proof_masses(cfg.detector)
    og_A = proof_mass_gravity(g, pair["A"], "detector.A.shape", lumps, T_K)
    og_B = proof_mass_gravity(g, pair["B"], "detector.B.shape", lumps, T_K)
    d_tot, d_per = differential_P1(og_A, og_B)

    progress("capsule discretisation convergence table")
    n_list = [250, 1000, 4000, 16000]
    conv = {m: convergence_table(g.capsule, g.p_KB_K_m, n_list, m) for m in ("gauss-legendre", "equal-cells")}

    result = {
        "location_m": [float(v) for v in g.p_KB_K_m],
        "frame": "body frame B of the proof mass; spin axis Bx along Kx; sensitive axis y",
        "units": {"force": "N", "torque": "N m (about the body origin)", "accel": "g = 9.80665 m/s^2"},
        "capsule": {"n_lumps": int(lumps.mass_kg.size), "mass_kg": float(lumps.mass_kg.sum()),
                    "monopole_accel_m_s2": [float(v) for v in T_K.acceleration]},
        "orders": order_rows(og),
        "imperfect": {"delta_L_over_L": g.imperfection_rel, "delta_M_over_M": g.imperfection_rel,
                      "orders": order_rows(og_imp)},
        "pair": {"A": pair["A"].kind, "B": pair["B"].kind,
                 "orders_A": order_rows(og_A), "orders_B": order_rows(og_B),
                 "differential_P1_per_order_g": [float(v) for v in d_per]},
        "differential_P1_accel_g": d_tot,
        "capsule_convergence": conv,
        "multipoles_qlm": multipoles_qlm(cfg, pair, lumps),
    }
    designer = capsule_design(cfg, lumps, progress=progress)
    result.update({k: v for k, v in designer.items() if k != "_arrays"})
    return result, {"lumps": lumps, "T_K": T_K, "og": og, "og_imp": og_imp, "imp": imp, "designer": designer}


def write(cfg: Config, result: dict, parts: dict, out_dir, progress=lambda m: None) -> None:
    """Write the files of :func:`compute`'s ``result`` and ``parts`` into ``out_dir``."""
    progress = progress or (lambda m: None)
    g = cfg.gravity
    lumps, T_K, og, og_imp, imp = (parts[k] for k in ("lumps", "T_K", "og", "og_imp", "imp"))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    gravity_map.write(cfg, parts["designer"], out_dir, progress=progress)
    conv = result["capsule_convergence"]
    with atomic_open(out_dir / "gravity_orders.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["body", "order", "force_amplitude_N", "torque_amplitude_Nm", "P1_accel_y_g"]
                   + [f"Fy_P{h}_N" for h in range(N_HARMONICS)])
        for body, rows in (("proof_mass", result["orders"]), ("imperfect", result["imperfect"]["orders"]),
                           ("pair_A", result["pair"]["orders_A"]), ("pair_B", result["pair"]["orders_B"])):
            for r in rows:
                w.writerow([body, r["order"], r["force_amplitude_N"], r["torque_amplitude_Nm"], r["P1_accel_g"]]
                           + r["force_y_harmonics_N"])
    with atomic_open(out_dir / "capsule_convergence.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["method", "n_nodes", "rel_error"])
        for m, rows in conv.items():
            for r in rows:
                w.writerow([m, r["n_nodes"], r["rel_error"]])
    jsonio.write(out_dir / "gravity.json", result, cfg)
    progress("numerical floor (the capsule's lumps summed in another order) and Figures 4, 5")
    pair = [(lab, o, rounding_twin(g, lumps, body_from_config(pm, g.max_order), T_K))
            for lab, o, pm in (("perfect", og, g.proof_mass), ("imperfect", og_imp, imp))]
    where = ", ".join(f"{v:g}" for v in g.p_KB_K_m)
    f4 = gravity_figure(pair, "force", out_dir, "fig4_forces",
                        f"Figure 4: ordered gravity accelerations on the proof mass at $p_{{KB}}$ = ({where}) m, "
                        "body frame (perfect and imperfect body)")
    f5 = gravity_figure(pair, "torque", out_dir, "fig5_torques",
                        f"Figure 5: ordered gravity torques about the proof mass's origin at $p_{{KB}}$ = ({where}) m, "
                        "body frame")
    progress(f"wrote {out_dir}/{f4}, {f5}, gravity.json, gravity_orders.csv")
