"""The common-mode term of the budget and its checks (``docs/budget.md``): the case's pull by the capsule relative
to the proof masses, the residual drag, the detector's common-mode-to-differential transfer T
(:mod:`eptest_drake.model.common_mode`, a closed form) at the nominal detector and over the ``common_mode``
section's mismatch distributions, the matching each mismatch needs for the term's allocation, and the transfer
measured in the free-fall Diagram by injecting a force on the case.

Common-mode acceleration.  The springs carry each proof mass with the package: a proof mass P whose own
acceleration is a_P sits in a package accelerating by a_pkg = Σ m_k a_k / M, so its suspension answers
a_pkg − a_P.  The mean over the proof masses (mass-weighted) is m_C (a_C − ā_P)/M: the capsule's pull on the case
relative to the proof masses (``case_pull_g``, the gravity engine's P1 on the sensitive axis of C's pull minus
the proof masses' mean, at the release location) times m_C/M.  A residual drag ``common_mode.drag_g`` is the
package's own acceleration (F/M) and enters as it is.  The term is |T| (m_C/M |case pull| + drag) (a linear
sum: the drag's phase is unknown).

Source: Newton's second law for the package (the suspension carries m_P a_pkg); the paper's "Gravitational
Model" for the pull (the engine's ordered gravity on the three bodies).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from eptest_drake.capsule import capsule_lumps
from eptest_drake.engines.gravity import capsule_field, ordered_gravity
from eptest_drake.model.common_mode import (MISMATCH_NAMES, RELATIVE_MISMATCHES, common_mode_transfer,
                                            mismatch_sensitivities, mismatched_b, reading_compliance)
from eptest_drake.model.noise import instrument_config
from eptest_drake.model.constants import STANDARD_GRAVITY
from eptest_drake.model.harmonics import harmonic_amplitudes
from eptest_drake.systems.diagram import build_fall_diagram, gravity_bodies

from .fall import run_fall
from .spectra import window

__all__ = ["case_pull", "mismatch_draws", "common_mode_budget", "line_amplitudes", "diagram_transfer",
           "GIZERO_CMRR"]

#: GiZero's quoted common-mode rejection, the report's reference (a rejection of 1e4).
GIZERO_CMRR = 1e-4


def case_pull(cfg) -> dict:
    """``{"case_pull_g", "common_mode_g", "mass_ratio"}``: the P1 amplitude on the sensitive axis of the capsule's
    pull on C minus the proof masses' mass-weighted mean [g] (the engine, ``simulation.gravity_order``, at
    ``gravity.p_KB_K_m``), and the common-mode acceleration it gives, times m_C/M (module docstring).

    Source: module docstring.
    Tested in: tests/test_common_mode.py::test_case_pull_against_the_diagram_s_common_channel
    """
    n = int(cfg.simulation.gravity_order)
    T_K = capsule_field(cfg.gravity, capsule_lumps(cfg.gravity.capsule), order=n + 1)
    J = gravity_bodies(cfg, n)
    og = {k: ordered_gravity(T_K, J[k], cfg.gravity.spin_angles, n) for k in "ABC"}
    m = {k: float(getattr(cfg.detector, k).mass_kg) for k in "ABC"}
    mean_P = (m["A"] * og["A"].accel_B + m["B"] * og["B"].accel_B) / (m["A"] + m["B"])
    d = (og["C"].accel_B - mean_P).sum(axis=1)[:, 1]                   # (n_angles,) on y, all orders
    pull = float(harmonic_amplitudes(d, 2)[1]) / STANDARD_GRAVITY
    ratio = m["C"] / sum(m.values())
    return {"case_pull_g": pull, "common_mode_g": ratio * pull, "mass_ratio": ratio}


def draw(rng, d) -> float:
    """One value of a distribution, :func:`eptest_drake.analysis.campaign.draw`."""
    # Deferred: analysis.campaign imports the sweeps package, which imports the budget, which imports this module
    from .campaign import draw as campaign_draw

    return campaign_draw(rng, d)


def mismatch_draws(cfg, n: int) -> list:
    """``n`` draws of the ``common_mode.mismatch`` distributions (``{name: δ}``, ``cm_offset_m`` (3,) [m]) from
    the generator ``[common_mode.seed]``, each draw consuming the same numbers whatever the kinds
    (:func:`~eptest_drake.analysis.campaign.draw`)."""
    rng = np.random.default_rng([int(cfg.common_mode.seed)])
    mm = cfg.common_mode.mismatch
    out = []
    for _ in range(int(n)):
        d = {k: draw(rng, getattr(mm, k)) for k in RELATIVE_MISMATCHES}
        d["cm_offset_m"] = np.array([draw(rng, mm.cm_offset_m) for _ in range(3)])
        out.append(d)
    return out


def _spread_95(d, dim: int = 1, n: int = 200_000) -> float:
    """The 95 % quantile of |δ| of one mismatch distribution (``fixed``, ``normal``, ``uniform`` as
    :func:`draw`), of the norm of ``dim`` independent draws (the CM: 3), by a seeded sample of ``n``."""
    rng = np.random.default_rng(0)
    x = {"fixed": lambda: np.zeros((n, dim)), "normal": lambda: rng.standard_normal((n, dim)),
         "uniform": lambda: rng.uniform(-1.0, 1.0, (n, dim))}[d.kind]()
    return float(np.quantile(np.linalg.norm(float(d.mean) + float(d.width) * x, axis=1), 0.95))


def common_mode_budget(cfg, gl: float, n_draws: int) -> dict:
    """The budget's ``common_mode`` section: ``cmrr_at_fs`` |T(f_s)| of the configured detector (and
    ``transfer_at_fs`` its real and imaginary parts), ``rejection`` 1/|T|, ``reference_cmrr`` GiZero's, the
    common-mode accelerations (``case_pull_g``, ``case_pull_common_mode_g``, ``drag_g``, ``common_mode_g`` their
    sum) [g], the nominal term (``accel_g``, ``eta_equiv``), its 95 % over ``n_draws`` mismatch draws (``eta_95``;
    ``values``: each draw's |η|), the transfer against frequency (``transfer_vs_frequency``) and ``requirements``:
    per mismatch, |∂T/∂δ| at f_s, the mismatch that alone takes the allocation (``allowed``) and the
    distribution's 95 % |δ| (``spread_95``).  η = a g0/g_local (``gl`` [m/s²]).

    Source: module docstring; the allowed mismatch inverts the linear term, allocation = |∂T/∂δ| δ a_cm.
    Tested in: tests/test_common_mode.py::test_common_mode_budget_against_its_parts
    """
    c = cfg.common_mode
    f_s = float(cfg.release.spin_rate_hz)
    T0 = complex(common_mode_transfer(cfg, [f_s])[0])
    pull = case_pull(cfg)
    a_cm = pull["common_mode_g"] + float(c.drag_g)
    to_eta = STANDARD_GRAVITY / gl
    draws = mismatch_draws(cfg, n_draws)
    icfg = instrument_config(cfg)
    cA = reading_compliance(icfg.detector.A, icfg.detector.suspension_A, icfg.sensor.lever_arm_m, [f_s])[0]
    cB = np.array([gain * reading_compliance(rb, s, lever, [f_s])[0]
                   for rb, s, lever, gain in (mismatched_b(cfg, d) for d in draws)])
    values = np.abs((cA - cB) / (0.5 * (cA + cB))) * a_cm * to_eta       # T at each draw, as common_mode_transfer
    sens = mismatch_sensitivities(cfg, f_s)
    alloc_g = float(c.allocation_eta) / to_eta
    reqs = []
    for name in MISMATCH_NAMES:
        s = float(np.linalg.norm(np.atleast_1d(sens[name])))
        d = getattr(c.mismatch, name)
        r = {"name": name, "unit": "m" if name == "cm_offset_m" else "1", "dT_ddelta": s,
             "allowed": alloc_g / (s * a_cm) if s * a_cm > 0 else None,
             "spread_95": _spread_95(d, 3 if name == "cm_offset_m" else 1)}
        if r["allowed"] is None:
            r["allowed_null_reason"] = "T does not depend on this mismatch at f_s (no damping, or no common mode)"
        reqs.append(r)
    f = np.array([0.0, 0.1, 0.2, 0.3, 0.5, 0.8, 1.0, 1.5, 2.0])
    Tf = common_mode_transfer(cfg, f)
    return {"cmrr_at_fs": abs(T0), "transfer_at_fs": [T0.real, T0.imag], "rejection": 1.0 / abs(T0) if T0 else None,
            "reference_cmrr": GIZERO_CMRR, "case_pull_g": pull["case_pull_g"],
            "case_pull_common_mode_g": pull["common_mode_g"], "mass_ratio_case": pull["mass_ratio"],
            "drag_g": float(c.drag_g), "common_mode_g": a_cm, "accel_g": abs(T0) * a_cm,
            "eta_equiv": abs(T0) * a_cm * to_eta, "eta_95": float(np.quantile(values, 0.95)), "n_draws": int(n_draws),
            "values": values, "allocation_eta": float(c.allocation_eta), "requirements": reqs,
            "transfer_vs_frequency": {"f_hz": f.tolist(), "real": Tf.real.tolist(), "imag": Tf.imag.tolist()}}


def line_amplitudes(t, y, freqs, poly: int = 2) -> np.ndarray:
    """Complex amplitudes (k,) of the lines ``freqs`` (k,) [Hz] in ``y`` (n,) sampled at ``t`` (n,) [s]: the
    least-squares fit of Σ (a cos + b sin)(2π f t) + a Legendre polynomial of degree ``poly``, weighted by the
    Hann² window (its sidelobes keep lines many bins away out); amplitude a − i b (y ≈ Re(A e^{iωt})).

    Source: weighted linear least squares (textbook).
    Tested in: tests/test_common_mode.py::test_line_amplitudes_recover_a_line_beside_others
    """
    t = np.asarray(t, float)
    x = 2.0 * (t - t[0]) / (t[-1] - t[0]) - 1.0
    cols = [np.polynomial.legendre.legval(x, np.eye(poly + 1)[j]) for j in range(poly + 1)]
    for f in freqs:
        cols += [np.cos(2 * math.pi * f * t), np.sin(2 * math.pi * f * t)]
    X = np.stack(cols, axis=1)
    w = np.sqrt(window("hann2", t.size))
    coef = np.linalg.lstsq(X * w[:, None], np.asarray(y, float) * w, rcond=None)[0][poly + 1:]
    return coef[0::2] - 1j * coef[1::2]


def diagram_transfer(cfg, f_W_hz: float = 0.0, accel_g: float = 1e-8, reference=None) -> dict:
    """The transfer T measured in the free-fall Diagram (``cfg`` without gravity sources, η = 0): a force
    F_W(t) = m_C a cos(2π f_W t) ẑ_W on the case C (:func:`~eptest_drake.systems.case_force.add_case_force`,
    ``accel_g`` a in g), W-fixed, shows in the spinning case at f_s (f_W = 0) or at f_s ± f_W; the fall minus
    the same fall without it (``reference``: that fall's record, run when None) gives each reading's response,
    whose lines (:func:`line_amplitudes`) give T = (Y_A − Y_B)/((Y_A + Y_B)/2) at each.  Returns ``{"f_hz",
    "transfer" (complex list), "closed_form" (complex list), "response_m" (mean |Y| [m])}``.

    Source: module docstring of :mod:`eptest_drake.model.common_mode` (the quantity measured).
    Tested in: tests/test_common_mode.py::test_transfer_against_the_diagram
    """
    sim = dataclasses.replace(cfg.simulation, eta=0.0, include_capsule_gravity=False, include_earth_gradient=False)
    c = dataclasses.replace(cfg, simulation=sim)
    if reference is None:
        reference = run_fall(c, progress=None)
    n = int(np.ceil(sim.duration_s * sim.sample_rate_hz)) + 2
    t = np.arange(n) / float(sim.sample_rate_hz)
    a = float(accel_g) * STANDARD_GRAVITY * float(cfg.detector.C.mass_kg)
    F = np.zeros((n, 3))
    F[:, 2] = a * np.cos(2 * math.pi * float(f_W_hz) * t)
    rec = run_fall(c, fd=build_fall_diagram(c, case_force=(t, F)), progress=None)
    f_s = float(cfg.release.spin_rate_hz)
    freqs = [f_s] if f_W_hz == 0 else [f_s + f_W_hz, abs(f_s - f_W_hz)]
    Y = [line_amplitudes(rec.t, rec.gap[:, j] - reference.gap[:, j], freqs) for j in (0, 1)]
    T = (Y[0] - Y[1]) / (0.5 * (Y[0] + Y[1]))
    return {"f_hz": freqs, "transfer": [complex(x) for x in T],
            "closed_form": [complex(x) for x in common_mode_transfer(cfg, freqs)],
            "response_m": float(np.mean(np.abs(0.5 * (Y[0] + Y[1]))))}
