"""The detector's small-motion model at rest: the three free bodies (C, A, B) joined by the suspensions, an
18×18 generalised eigenproblem K v = ω² M v with six zero (rigid-body) eigenvalues and twelve elastic ones,
their modal damping, and the case's equivalent uniform ellipsoid.  Frames: each body's own axes, parallel at
rest (Ao = Bo = Co); units SI.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from eptest_drake.model.suspension import suspension_damping, suspension_stiffness
from eptest_drake.schema.sections import DetectorConfig, RigidBodyConfig

__all__ = ["rest_elastic_frequencies", "rest_elastic_modes", "rest_modal_damping", "case_ellipsoid_semi_axes"]


def _skew(r):
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def _spatial_mass(b: RigidBodyConfig) -> np.ndarray:
    """6×6 mass matrix of a rigid body for small motions (dp of its origin, dθ), in its own axes:
    T = ½ m |ṗ + ω × c|² + ½ ωᵀ I_cm ω with c the CM offset and I_cm = diag(inertia_kg_m2).
    Source: textbook rigid-body kinetic energy about a point other than the CM.
    Tested in: tests/test_bad_input.py::test_rest_modes_match_the_linear_analysis"""
    m, c = float(b.mass_kg), np.asarray(b.p_BoBcm_B_m, float)
    S = _skew(c)
    M = np.zeros((6, 6))
    M[:3, :3] = m * np.eye(3)
    M[:3, 3:] = -m * S
    M[3:, :3] = m * S
    M[3:, 3:] = np.diag(np.asarray(b.inertia_kg_m2, float)) + m * S.T @ S
    return M


def _rest_matrices(d: DetectorConfig):
    """(K, M, suspensions) of the 18-coordinate small-motion model (see :func:`rest_elastic_frequencies`)."""
    K = np.zeros((18, 18))
    M = scipy.linalg.block_diag(_spatial_mass(d.C), _spatial_mass(d.A), _spatial_mass(d.B))
    susp = []
    for j, s in ((1, d.suspension_A), (2, d.suspension_B)):
        K6 = suspension_stiffness(s)
        P, C = slice(6 * j, 6 * j + 6), slice(0, 6)
        K[P, P] += K6
        K[C, C] += K6
        K[P, C] -= K6
        K[C, P] -= K6
        susp.append((P, K6))
    return K, M, susp


def rest_elastic_frequencies(d: DetectorConfig) -> np.ndarray:
    """The twelve elastic natural frequencies of the detector at rest (no spin) [Hz], ascending.

    Coordinates: (dp, dθ) of the origins of C, A, B (at rest Ao = Bo = Co, all axes parallel).  Each suspension
    stores ½ (q_P − q_C)ᵀ K6 (q_P − q_C) with K6 from :func:`~eptest_drake.model.suspension.suspension_stiffness` (the
    attachment points are the same points on P and on C at rest); the mass matrix is block-diagonal.  The six
    smallest eigenvalues are the rigid-body modes (zero) and are dropped.

    Source: small-motion Lagrangian of three rigid bodies on linear springs (textbook); the plant's bushings.
    Tested in: tests/test_bad_input.py::test_rest_modes_match_the_linear_analysis
    """
    return rest_elastic_modes(d)[0]


def rest_modal_damping(d: DetectorConfig):
    """(frequencies [Hz] (12,), damping ratios ζ (12,), labels (12,): the body with most of the mode's kinetic
    energy and the suspension that dissipates most of it) of the elastic modes at rest: ζ_k =
    φ_kᵀ D φ_k / (2 ω_k φ_kᵀ M φ_k) with D the suspensions' viscous damping
    (:func:`~eptest_drake.model.suspension.suspension_damping`), the modal (light-damping) approximation; Q_k = 1/(2 ζ_k).

    Source: textbook modal damping of a lightly damped linear system (proportional part of D).
    Tested in: tests/test_suspension.py::test_modal_damping_matches_the_damped_eigenvalues
    """
    K, M, susp = _rest_matrices(d)
    Cs = []
    for j, s in ((1, d.suspension_A), (2, d.suspension_B)):
        D6, C = suspension_damping(s), np.zeros((18, 18))
        P, Co = slice(6 * j, 6 * j + 6), slice(0, 6)
        C[P, P] += D6
        C[Co, Co] += D6
        C[P, Co] -= D6
        C[Co, P] -= D6
        Cs.append(C)
    f, labels, V = _rest_modes(K, M, susp)
    w = 2 * math.pi * f
    parts = np.array([[float(v @ C @ v) / max(2 * wk * float(v @ M @ v), 1e-300) for C in Cs]
                      for v, wk in zip(V.T, w)])                       # (12, 2): each suspension's share
    # the label names the suspension that dissipates most of the mode's energy
    labels = [f"{lab.rsplit(' on ', 1)[0]} on detector.suspension_{'AB'[int(np.argmax(p))]}"
              for lab, p in zip(labels, parts)]
    return f, parts.sum(axis=1), labels


def rest_elastic_modes(d: DetectorConfig):
    """(frequencies [Hz] (12,), ascending; labels (12,)): :func:`rest_elastic_frequencies` and, per mode, where
    it lives — the body with most of its kinetic energy and the suspension with most of its potential energy
    (e.g. ``"detector.B on detector.suspension_B"``), so that a message can name the fields behind it.  A mass
    matrix too ill-conditioned for Cholesky (a moment of inertia many orders below the others) is solved by QZ
    instead: its mode is infinitely fast."""
    f, labels, _ = _rest_modes(*_rest_matrices(d))
    return f, labels


def _rest_modes(K, M, susp):
    """(frequencies (12,), labels (12,), mode shapes (18, 12)) of :func:`rest_elastic_modes`."""
    D = 1.0 / np.sqrt(np.diag(M))            # Jacobi scaling: bodies of very different sizes stay well posed
    try:
        w2, V = scipy.linalg.eigh(D[:, None] * K * D, D[:, None] * M * D)
    except (np.linalg.LinAlgError, ValueError):
        w2, V = scipy.linalg.eig(np.nan_to_num(D[:, None] * K * D), D[:, None] * M * D)
        w2 = np.where(np.isfinite(w2), np.abs(w2), np.inf).real
        V = V.real
    V = D[:, None] * V
    order = np.argsort(w2)[6:]
    f = np.sqrt(np.clip(w2[order], 0.0, None)) / (2 * math.pi)
    labels = []
    for k in order:
        v = np.nan_to_num(V[:, k] / max(np.abs(V[:, k]).max(), 1e-300))
        kin = [float(v[6 * b:6 * b + 6] @ M[6 * b:6 * b + 6, 6 * b:6 * b + 6] @ v[6 * b:6 * b + 6]) for b in range(3)]
        pot = [float((v[P] - v[:6]) @ K6 @ (v[P] - v[:6])) for P, K6 in susp]
        labels.append(f"detector.{'CAB'[int(np.argmax(kin))]} on detector.suspension_{'AB'[int(np.argmax(pot))]}")
    return f, labels, V[:, order]


def case_ellipsoid_semi_axes(b: RigidBodyConfig) -> np.ndarray:
    """Semi-axes (a, b, c) [m] of the uniform ellipsoid with the body's mass and principal moments (the case C's
    gravity model): I_x = m (b² + c²)/5 and cyclic, so a² = 5 (I_y + I_z − I_x) / (2 m).
    Source: closed form (uniform solid ellipsoid).
    Tested in: tests/test_bad_input.py::test_case_ellipsoid_inverts_the_uniform_ellipsoid_inertia"""
    I = np.asarray(b.inertia_kg_m2, float)
    m = float(b.mass_kg)
    return np.sqrt(np.clip(5.0 * (I.sum() - 2.0 * I) / (2.0 * m), 0.0, None))
