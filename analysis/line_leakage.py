"""What a design's lines leak into the f_s estimate: each line's expected amplitude in the differential channel
y_A − y_B times the estimator's windowed lock-in leakage at its distance from f_s, as an equivalent η.

Base amplitudes (``a_k`` [m], in the sensor's differential channel y_A − y_B, which the spinning case reads):
the linear response of the Drake linearisation at steady spin in the spinning frame to the release.  The model
is affine, ξ̇ = A ξ + b (A = ``A_body``; b the rate at the steady-spin state linearised about, the rigid spin with
the springs unstretched: the CM offsets' centrifugal forces drive the proof masses, up to 2e-11 m in the
lateral modes of a relaxed release).  The release ξ₀ = T⁺ (x_rel − x_ss) carries the rate error; with
``simulation.release_springs = "equilibrium"`` A's and B's relative coordinates are the linear model's
quasi-static equilibrium (the Diagram's release condition: v̇_rel = 0 and d/dt v̇_rel = 0 in ξ̇ and ξ̈).  For the
mode of eigenvalue λ = iω (right eigenvectors V, left W of its cluster), the coordinates
w = (Wᴴ V)⁻¹ Wᴴ (ξ₀ + b/λ) oscillate at ω/2π, and

    a = 2 |e_y V w|,     e_y ξ = ĉ_y · (dp + dθ × E)_A − (…)_B

(dp, dθ: A's and B's joint coordinates, their position and rotation relative to C, in C; E the electrode point,
:func:`~eptest_drake.analysis.accelerometer.reading_row`).  Since Wᴴ A = λ Wᴴ, Wᴴ (ξ₀ + b/λ) = Wᴴ ξ̈₀ / λ² with
ξ̈₀ = A (A ξ₀ + b); the elastic modes use that form, which divides the slower motions' content (the precession,
the spin) by (ω_slow/ω)² before the sum: after an equilibrium release an elastic mode holds ~1e-7 of the
precession's amplitude, and the direct sum loses it to rounding (0.3 % at the lateral modes).  The eigenvectors
come from the matrix with its rounding-level entries cleared (:func:`~eptest_drake.analysis.modes.modes_at_spin`
does the same), never from inverting the whole, ill-conditioned eigenvector matrix.  The amplitudes are first
order in the rate error: lines the equilibrium release leaves at second order (the common torsion, 2e-20 m in the
default fall, 4× smaller at half the rate error) are not in them.  The spin line's base amplitude is the EP
signal's at the goal, a_s = η_goal g_local |R_y| (R_y: the channel's response to an acceleration at f_s,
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

Source: textbook (spectral projection of an affine linear system's initial value onto its modes; spectral
leakage of a window); the perturbative order counting of combination tones.
Tested in: tests/test_line_leakage.py::test_base_amplitudes_match_a_falls_fitted_lines (λ and the elastic lines
of a 28 s fall within 1 %), tests/test_line_leakage.py::test_relaxed_release_lines_match_a_short_fall,
tests/test_line_leakage.py::test_spectral_projection_reproduces_the_linear_response,
tests/test_design.py::test_leakage_objective_in_closed_form.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from eptest_drake.systems.plant import release_state

from .accelerometer import default_electrodes, reading_row
from .budget_terms import g_local, leakage_factor
from .linearize import tangent_map
from .modes import _clean

__all__ = ["base_amplitudes", "line_amplitudes", "leaked_eta"]


def _drift(dp, x_ss) -> np.ndarray:
    """``b`` (nz,): the spinning-frame rate of the minimal coordinates at the steady-spin state ``x_ss``, so that
    ``ξ̇ = A_body ξ + b`` (the state the linearisation is taken about is the rigid spin with the springs unstretched,
    not the spinning equilibrium: the CM offsets' centrifugal forces deflect the springs).  With the rigid steady
    motion's own rates (C: ẇ = 0, v̇_WCo = w × v_WCo; A, B at rest in C), b = T⁺ (ẋ(x_ss) − ẋ_rigid), non-zero
    only in the velocity rows.  Source: textbook (the affine term of a linearisation about a non-equilibrium).
    Tested in: tests/test_line_leakage.py::test_relaxed_release_lines_match_a_short_fall (without it the
    relaxed release's lateral lines come out 100× low)"""
    plant = dp.plant
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, x_ss)
    nq, nv = plant.num_positions(), plant.num_velocities()
    vdot = plant.EvalTimeDerivatives(ctx).CopyToVector()[nq:].copy()
    for blk in dp.joint_blocks():
        if blk.parent_is_world:
            w = x_ss[nq + blk.v_start:nq + blk.v_start + 3]
            v = x_ss[nq + blk.v_start + 3:nq + blk.v_start + 6]
            vdot[blk.v_start + 3:blk.v_start + 6] -= np.cross(w, v)
    return np.concatenate([np.zeros(nv), vdot])


def _release_coordinates(dp, lin, release, springs, b) -> np.ndarray:
    """``ξ₀`` (nz,): the release state relative to the steady spin in minimal coordinates, T⁺ (x_rel − x_ss); for
    ``springs == "equilibrium"`` A's and B's 24 relative coordinates are replaced by the linear model's
    quasi-static equilibrium, the Diagram's release condition (v̇_rel = 0 and d/dt v̇_rel = 0): the rows of A and B's
    velocities of ξ̇ = A ξ₀ + b and of ξ̈ = A (A ξ₀ + b) vanish (a 24 × 24 solve).

    Source: the release condition of :func:`~eptest_drake.systems.release_equilibrium.equilibrate_proof_masses`,
    at first order.  Tested in: tests/test_line_leakage.py::test_base_amplitudes_match_a_falls_fitted_lines (the
    elastic lines a fall released by the Diagram's condition leaves)"""
    x_ss = lin.x0
    x_rel = release_state(dp, release, steady=False)
    _, Tp, _ = tangent_map(dp, x_ss)
    z0 = Tp @ (x_rel - x_ss)
    if springs == "relaxed":
        return z0
    if springs != "equilibrium":
        raise ValueError(f"springs: must be relaxed or equilibrium, got {springs!r}")
    A, n = lin.A_body, lin.num_dof
    rel = [i for i, k in enumerate(lin.keys) if k[1] in ("A", "B")]
    relv = [i for i in rel if i >= n]
    rest = [i for i in range(A.shape[0]) if i not in set(rel)]
    A2 = A[relv] @ A
    M = np.vstack([A[relv][:, rel], A2[:, rel]])
    rhs = -np.concatenate([A[relv][:, rest] @ z0[rest] + b[relv], A2[:, rest] @ z0[rest] + A[relv] @ b])
    z = z0.copy()
    z[rel] = np.linalg.solve(M, rhs)
    return z


def base_amplitudes(cfg, dp, lin, spin_modes) -> dict:
    """``{"precession_m", "elastic_m": [per elastic mode of spin_modes, in their order], "nutation_rate_ratio"}``:
    the linear forced response's amplitudes [m] in the sensor's y_A − y_B (module docstring) after the release
    ``cfg.release`` with the proof masses as ``cfg.simulation.release_springs`` places them, read at the electrode
    points of ``cfg.sensor.lever_arm_m``; and |ω_⊥| / ω_s of the release's rate error.  ``dp``, ``lin``: the
    detector plant of ``cfg.detector`` and its linearisation at the steady spin; ``spin_modes``: its
    :func:`~eptest_drake.analysis.modes.modes_at_spin` (body frame).

    Source: textbook (spectral projection of an affine linear system's initial value; module docstring).
    Tested in: tests/test_line_leakage.py::test_base_amplitudes_match_a_falls_fitted_lines,
    tests/test_line_leakage.py::test_relaxed_release_lines_match_a_short_fall,
    tests/test_line_leakage.py::test_spectral_projection_reproduces_the_linear_response
    """
    A = lin.A_body
    b = _drift(dp, lin.x0)
    z0 = _release_coordinates(dp, lin, cfg.release, cfg.simulation.release_springs, b)
    z2 = A @ (A @ z0 + b)                                   # ξ̈ at the release
    e_y = reading_row(lin, default_electrodes(cfg))
    vals, VL, VR = sla.eig(_clean(A), left=True, right=True)
    scale = float(np.abs(vals).max()) or 1.0

    def at(eig, k):
        idx = np.where(np.abs(vals - eig) <= 1e-6 * scale)[0]
        if not len(idx) or abs(eig) == 0.0:
            return 0.0
        lam = complex(np.mean(vals[idx]))
        V, W = VR[:, idx], VL[:, idx]
        src = z0 + b / lam if k == 0 else z2 / lam ** 2
        w = np.linalg.solve(W.conj().T @ V, W.conj().T @ src)       # the mode's coordinates, (Wᴴ V)⁻¹ Wᴴ (…)
        return float(2.0 * abs(e_y @ (V @ w)))

    prec = [m for m in spin_modes if m.label == "rigid-body precession"]
    elastic = [m for m in spin_modes if m.kind == "elastic"]
    w_err = np.asarray(cfg.release.rate_error_rad_s, float)
    ws = 2 * np.pi * cfg.release.spin_rate_hz
    return {"precession_m": at(prec[0].eigenvalue, 0) if prec else 0.0,
            "elastic_m": [at(m.eigenvalue, 2) for m in elastic],
            "nutation_rate_ratio": float(np.hypot(w_err[1], w_err[2]) / ws)}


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
