"""What a design's lines leak into the f_s estimate: each line's expected amplitude in the differential channel
y_A − y_B times the estimator's windowed lock-in leakage at its distance from f_s, as an equivalent η.

Base amplitudes (``a_k`` [m], in the spinning frame's differential channel): the linear forced response of the
Drake linearisation at steady spin (``A_body``) to the release's excitation, the release state with its rate
error minus the steady-spin state, mapped to minimal coordinates (``z₀ = T⁺ δx``): with A_body = V Λ V⁻¹ and
c = V⁻¹ z₀, the mode of eigenvalue ±iω contributes 2 |e_y V_j c_j| at ω/2π, e_y picking A.p_y − B.p_y (A's and
B's positions in C along the sensitive axis y).  The spin line's base amplitude is the EP signal's at the goal,
a_s = η_goal g_local |R_y| (R_y: the channel's response to an acceleration at f_s,
:func:`~eptest_drake.analysis.accelerometer.template_response`).

Combination lines (:class:`~eptest_drake.analysis.margin.LineSet` rows n over the bases (f_s, λ, f_1 … f_n)):
perturbative bound A(n) = a_k* Π_k μ_k^|n_k| / μ_k*, with k* the base of the line with the largest amplitude and
μ_k the base's modulation depth: the nutation half-angle tan θ = I_t ω_⊥ / (I_x ω_s) for λ, a_k / ℓ for an elastic
mode and for f_s (ℓ = ``design.nonlinearity_length_m``, the length over which the suspension and the sensor stay
linear).  So a first-order line carries its base amplitude and every further order a factor μ.

Leaked η of a line: A · L(f − f_s) / |R_y| / g_local, L the lock-in leakage of ``budget.leakage_window`` over the
record (:func:`~eptest_drake.analysis.budget_terms.leakage_factor`, 1 at f = f_s); the design's leaked η is the
sum over the line set (an upper bound: the lines' phases are not known, and the EP fit models its nuisance lines
where a plain lock-in does not).

Source: textbook (modal decomposition of a linear system's free response; spectral leakage of a window); the
perturbative order counting of combination tones.
Tested in: (not yet compared with a fall's fitted lines),
tests/test_design.py::test_leakage_objective_in_closed_form.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from eptest_drake.systems.plant import release_state

from .budget_terms import g_local, leakage_factor
from .linearize import tangent_map

__all__ = ["base_amplitudes", "line_amplitudes", "leaked_eta"]


def base_amplitudes(dp, lin, release, spin_modes) -> dict:
    """``{"precession_m", "elastic_m": [per elastic mode of spin_modes, in their order], "nutation_depth"}``:
    the linear forced response's amplitudes [m] in y_A − y_B (module docstring) and tan θ of the precession."""
    x_ss = lin.x0
    x_rel = release_state(dp, release, steady=False)
    _, Tp, _ = tangent_map(dp, x_ss)
    z0 = Tp @ (x_rel - x_ss)
    A = lin.A_body
    vals, V = sla.eig(A)
    c = np.linalg.lstsq(V, z0.astype(complex), rcond=None)[0]
    row = np.zeros(A.shape[0])
    for i, k in enumerate(lin.keys):
        if k[2] == "p_y" and k[1] in ("A", "B") and i < lin.num_dof:
            row[i] += 1.0 if k[1] == "A" else -1.0
    contrib = 2.0 * np.abs((row @ V) * c)

    def at(eig):
        near = (np.abs(vals - eig) <= 1e-6 * max(abs(eig), 1e-9))
        return float(contrib[near].sum()) if near.any() else 0.0

    prec = [m for m in spin_modes if m.label == "rigid-body precession"]
    elastic = [m for m in spin_modes if m.kind == "elastic"]
    w = np.asarray(release.rate_error_rad_s, float)
    ws = 2 * np.pi * release.spin_rate_hz
    return {"precession_m": at(prec[0].eigenvalue) if prec else 0.0,
            "elastic_m": [at(m.eigenvalue) for m in elastic],
            "nutation_rate_ratio": float(np.hypot(w[1], w[2]) / ws)}


def line_amplitudes(lines, base_m: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """(m,) amplitudes [m] of the line set's rows from the bases' amplitudes ``base_m`` and modulation depths
    ``depth`` (each (2 + n,), base order f_s, λ, f_1 …): A(n) = a_k* Π μ_k^|n_k| / μ_k* (module docstring)."""
    N = np.abs(lines.rows)
    a = np.log(np.maximum(np.asarray(base_m, float), 1e-300))
    mu = np.log(np.maximum(np.asarray(depth, float), 1e-300))
    support = N > 0
    la = np.where(support, a[None, :], -np.inf)
    kstar = np.argmax(la, axis=1)
    logA = la[np.arange(N.shape[0]), kstar] + N @ mu - mu[kstar]
    return np.exp(logA)


def leaked_eta(cfg, lines, bases_hz: np.ndarray, base_m, depth, response_y: float) -> dict:
    """The leaked η of a design (module docstring): ``{"eta", "per_line_eta" (m,), "amplitude_m" (m,),
    "frequency_hz" (m,)}``; ``bases_hz`` (2 + n,) [Hz], ``response_y`` |R_y| [m per m/s²]."""
    b = np.asarray(bases_hz, float)
    f = lines.frequencies(b)
    amp = line_amplitudes(lines, base_m, depth)
    T = float(cfg.modes.record_length_s)
    L = leakage_factor(f - b[0], T, cfg.budget.leakage_window, n=1024)
    eta = amp * L / response_y / g_local(cfg.simulation.altitude_m)
    return {"eta": float(eta.sum()), "per_line_eta": eta, "amplitude_m": amp, "frequency_hz": f}
