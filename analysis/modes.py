"""Modal analysis of the detector from Drake's linearisation: frequencies, mode shapes and shape-derived labels,
at rest and at steady spin (paper "Numerical cases", Figure 9; DESIGN.md §4 "Linearisation").

At rest the linearisation in minimal coordinates (:mod:`~eptest_drake.analysis.linearize`) has the form
``ż = [[0, I], [−M⁻¹K, 0]] z``; ``K = −M A₂₁`` (N/m, N m/rad, N/rad blocks) and the plant's mass matrix ``M``
give the symmetric problem ``K φ = ω² M φ`` (scipy ``eigh``).  At spin the first-order matrix in the spinning
frame (``A_body``) or in W (``A_inertial``) is gyroscopic; its eigenvalues ``±iω`` come from scipy ``eig``, and
clusters of (near-)repeated eigenvalues get an orthonormal invariant-subspace basis from a sorted Schur form.

Labels are read from each shape, never from a table:

- ``rigid-body …``: the proof masses do not move relative to C (relative share of the modal "inertia
  energy" ``Σ I θ² + m p²`` below ``rigid_threshold``).  Then C's motion says which: ``translation`` or
  ``rotation`` (at rest), and at spin ``spin`` (about the spin axis), ``tilt`` (transverse rotation with the
  body-frame angular velocity unchanged: the whole spinning package tilted) or ``precession`` (transverse
  rotation with a body-frame angular-velocity perturbation: nutation/precession).
- elastic: the relative coordinate class holding most of the proof masses' energy — ``torsion`` (about x),
  ``rocking`` (about y/z), ``axial translation`` (x), ``lateral translation`` (y/z) — prefixed by
  ``differential`` (A and B move in opposition relative to C), ``common`` (together), or ``A``/``B`` (one only).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence

import numpy as np
import scipy.linalg as sla

__all__ = ["Mode", "modes_at_rest", "modes_at_spin", "stiffness_matrix", "label_shape", "torsion_pair",
           "pivot_geometry", "fit_pivot_offset", "GEOMETRY_FAMILIES", "PAPER_TORSION_HZ",
           "torsion_frequencies", "detector_modes"]

CLASSES = {
    "torsion": ("theta_x",),
    "rocking": ("theta_y", "theta_z"),
    "axial translation": ("p_x",),
    "lateral translation": ("p_y", "p_z"),
}


@dataclass
class Mode:
    """One mode.  ``frequency_hz``: |Im λ|/2π (rest: ω/2π); ``eigenvalue``: λ [rad/s] (rest: iω);
    ``label``/``kind`` (``"elastic"`` | ``"rigid-body"``); ``shape``: complex nz vector over the minimal
    coordinates ``names`` (positions then velocities), scaled so its largest position entry is 1;
    ``energy``: share of the modal inertia energy per class (``relative``, ``torsion``, ``rocking``, …,
    ``C translation``, ``C rotation``); ``frame``: ``"rest"``, ``"body"`` or ``"inertial"``."""
    frequency_hz: float
    label: str
    kind: str
    eigenvalue: complex
    shape: np.ndarray
    energy: Dict[str, float]
    frame: str
    names: List[str] = field(default_factory=list, repr=False)

    def to_dict(self, n_components: int = 6) -> dict:
        """JSON-able summary: frequency, label, kind, growth rate, energies and the largest shape entries."""
        n = len(self.shape) // 2
        pos = self.shape[:n]
        idx = np.argsort(-np.abs(pos))[:n_components]
        comp = {self.names[i] if self.names else str(i): [float(pos[i].real), float(pos[i].imag)] for i in idx
                if abs(pos[i]) > 1e-6}
        return {"frequency_hz": float(self.frequency_hz), "label": self.label, "kind": self.kind,
                "growth_rate_1_per_s": float(np.real(self.eigenvalue)),
                "energy_fractions": {k: float(v) for k, v in self.energy.items()},
                "shape": comp}


# ---------------------------------------------------------------------------------------------- labels
def _weights(lin):
    """Per-coordinate inertia weights (kg m² for rotations, kg for translations) over the nv position
    entries: proof masses use their own I and m; C uses the whole package's (its motion carries A and B)."""
    cfg = lin.detector_config
    n = lin.num_dof
    w = np.ones(n)
    m_pkg = sum(getattr(cfg, b).mass_kg for b in ("A", "B", "C"))
    I_pkg = np.sum([np.asarray(getattr(cfg, b).inertia_kg_m2, float) for b in ("A", "B", "C")], axis=0)
    for i, (_, body, q) in enumerate(lin.keys[:n]):
        axis = "xyz".index(q[-1])
        if body == "C":
            w[i] = I_pkg[axis] if q.startswith("theta") else m_pkg
        else:
            b = getattr(cfg, body)
            w[i] = b.inertia_kg_m2[axis] if q.startswith("theta") else b.mass_kg
    return w


def label_shape(lin, z: np.ndarray, *, rigid_threshold: float = 1e-3) -> tuple:
    """``(label, kind, energy)`` of the (complex) mode vector ``z`` (nz) of ``lin`` — see module doc.

    ``energy`` holds the shares of the weighted squared amplitudes ``w_i |z_i|²`` (position part):
    ``relative`` (A and B relative to C), each elastic class, ``C translation``, ``C rotation``.
    """
    n = lin.num_dof
    pos, vel = z[:n], z[n:]
    w = _weights(lin)
    e = w * np.abs(pos) ** 2
    keys = lin.keys[:n]
    tot = float(e.sum()) or 1.0
    rel = np.array([k[1] in ("A", "B") for k in keys])
    energy = {"relative": float(e[rel].sum() / tot)}
    for cname, qs in CLASSES.items():
        energy[cname] = float(sum(e[i] for i, k in enumerate(keys) if k[1] in ("A", "B") and k[2] in qs) / tot)
    cT = np.array([k[1] == "C" and k[2].startswith("p") for k in keys])
    cR = np.array([k[1] == "C" and k[2].startswith("theta") for k in keys])
    energy["C translation"] = float(e[cT].sum() / tot)
    energy["C rotation"] = float(e[cR].sum() / tot)

    if energy["relative"] < rigid_threshold:
        if energy["C translation"] >= energy["C rotation"]:
            return "rigid-body translation", "rigid-body", energy
        if lin.spin_rate_rad_s == 0.0:
            return "rigid-body rotation", "rigid-body", energy
        s = lin.spin_axis_W
        # Aggregate over detectors (several identical copies may mix in degenerate clusters).
        th_all = np.array([[pos[i] for i, k in enumerate(keys) if k[1] == "C" and k[2] == f"theta_{a}"]
                           for a in "xyz"])
        w_all = np.array([[z[n + i] for i, k in enumerate(keys) if k[1] == "C" and k[2] == f"theta_{a}"]
                          for a in "xyz"])
        along = np.abs(s @ th_all) ** 2
        trans = np.sum(np.abs(th_all) ** 2, axis=0) - along
        if along.sum() >= trans.sum():
            return "rigid-body spin", "rigid-body", energy
        ws = lin.spin_rate_rad_s
        dw_B = w_all + ws * np.cross(s[:, None], th_all, axis=0)       # body-frame angular-velocity change
        dw_perp = dw_B - np.outer(s, s @ dw_B)
        th_perp = th_all - np.outer(s, s @ th_all)
        ratio = np.linalg.norm(dw_perp) / (ws * np.linalg.norm(th_perp) + 1e-300)
        return ("rigid-body tilt" if ratio < 0.1 else "rigid-body precession"), "rigid-body", energy

    cls = max(CLASSES, key=lambda c: energy[c])
    qs = CLASSES[cls]
    a = np.array([pos[i] for i, k in enumerate(keys) if k[1] == "A" and k[2] in qs])
    b = np.array([pos[i] for i, k in enumerate(keys) if k[1] == "B" and k[2] in qs])
    wa = np.array([w[i] for i, k in enumerate(keys) if k[1] == "A" and k[2] in qs])
    wb = np.array([w[i] for i, k in enumerate(keys) if k[1] == "B" and k[2] in qs])
    ea, eb = float(np.sum(wa * np.abs(a) ** 2)), float(np.sum(wb * np.abs(b) ** 2))
    if eb < 0.02 * ea:
        rel_word = "A"
    elif ea < 0.02 * eb:
        rel_word = "B"
    else:
        rel_word = "common" if np.real(np.vdot(b, a)) > 0 else "differential"
    detail = ""
    if len(qs) == 2:
        e2 = np.array([sum(w[i] * abs(pos[i]) ** 2 for i, k in enumerate(keys) if k[1] in ("A", "B") and k[2] == q)
                       for q in qs])
        if e2.max() > 0.9 * e2.sum():
            ax = qs[int(np.argmax(e2))][-1]
            detail = f" about {ax}" if cls == "rocking" else f" {ax}"
    return f"{rel_word} {cls}{detail}", "elastic", energy


# ---------------------------------------------------------------------------------------------- rest
def stiffness_matrix(lin) -> tuple:
    """``(K, asymmetry)``: the nv × nv stiffness ``K = −M A₂₁`` from the linearisation at rest (symmetrised),
    and ``max|K − Kᵀ| / max|K|`` (a check that the bushings' linearisation is conservative)."""
    n = lin.num_dof
    K = -lin.mass_matrix @ lin.A[n:, :n]
    scale = float(np.abs(K).max()) or 1.0
    return 0.5 * (K + K.T), float(np.abs(K - K.T).max() / scale)


def _align_to_C(lin, U, rows=None):
    """Re-combine the columns of ``U`` (a basis of a degenerate subspace) so each is concentrated on one of C's
    coordinates (pivoted QR on C's rows): a readable basis for rigid-body subspaces."""
    n = lin.num_dof
    if rows is None:
        rows = [i for i, k in enumerate(lin.keys) if k[1] == "C"]
    k = U.shape[1]
    sub = U[rows, :]
    if sub.shape[0] < k:
        return U
    _, _, piv = sla.qr(sub.T.conj(), pivoting=True, mode="economic")
    S = sub[piv[:k], :]
    if np.linalg.cond(S) > 1e10:
        return U
    return U @ np.linalg.inv(S)


def _normalise(z, n):
    pos = z[:n]
    i = int(np.argmax(np.abs(pos))) if np.abs(pos).max() > 0 else int(np.argmax(np.abs(z)))
    return z / z[i]


def modes_at_rest(lin, *, zero_tol_hz: float = 1e-4, rigid_threshold: float = 1e-3) -> List[Mode]:
    """All nv modes of the detector linearised at rest (``lin.spin_rate_rad_s`` should be 0), ascending in
    frequency; rigid-body modes (|f| < ``zero_tol_hz``) get a C-aligned basis."""
    n = lin.num_dof
    K, _ = stiffness_matrix(lin)
    w2, Phi = sla.eigh(K, lin.mass_matrix)
    f = np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)
    zero = f < zero_tol_hz
    if zero.any():
        Phi[:, zero] = _align_to_C(lin, Phi[:, zero], rows=[i for i, k in enumerate(lin.keys[:n]) if k[1] == "C"])
        f[zero] = 0.0
    out = []
    for j in range(n):
        om = 2 * np.pi * f[j]
        z = np.concatenate([Phi[:, j], 1j * om * Phi[:, j]]).astype(complex)
        z = _normalise(z, n)
        label, kind, energy = label_shape(lin, z, rigid_threshold=rigid_threshold)
        out.append(Mode(frequency_hz=float(f[j]), label=label, kind=kind, eigenvalue=1j * om, shape=z,
                        energy=energy, frame="rest", names=list(lin.names)))
    return out


# ---------------------------------------------------------------------------------------------- spin
def _clusters(vals, tol):
    order = np.argsort(vals.imag)
    groups, cur = [], [order[0]]
    for i in order[1:]:
        if abs(vals[i] - vals[cur[-1]]) <= tol:
            cur.append(i)
        else:
            groups.append(cur)
            cur = [i]
    groups.append(cur)
    return groups


def modes_at_spin(lin, frame: str = "body", *, rigid_threshold: float = 1e-3,
                  cluster_rtol: float = 1e-6) -> List[Mode]:
    """Modes of the gyroscopic linearisation at steady spin in ``frame`` (``"body"``: the spinning frame the
    sensor sees; ``"inertial"``: W).  One mode per eigenvalue with Im λ > 0 plus half the eigenvalues at 0,
    ascending in frequency (nv modes in all).  Near-repeated eigenvalues (within ``cluster_rtol·max|λ|``)
    share a Schur invariant-subspace basis."""
    A = lin.frame(frame)
    n = lin.num_dof
    vals = sla.eigvals(A)
    scale = float(np.abs(vals).max()) or 1.0
    tol = cluster_rtol * scale
    zero = np.abs(vals) <= tol
    out = []
    if zero.any():
        N = sla.null_space(A, rcond=1e-9)
        if N.shape[1] > 0:
            N = _align_to_C(lin, N.astype(complex))
        for j in range(N.shape[1]):
            z = _normalise(N[:, j], n)
            label, kind, energy = label_shape(lin, z, rigid_threshold=rigid_threshold)
            out.append(Mode(0.0, label, kind, 0j, z, energy, frame, list(lin.names)))
    pos = np.where((~zero) & (vals.imag > 0))[0]
    for g in (_clusters(vals[pos], tol) if len(pos) else []):
        idx = pos[g]
        lam = complex(np.mean(vals[idx]))
        E = sla.null_space(A - lam * np.eye(A.shape[0]), rcond=1e-9)     # geometric eigenvectors
        if E.shape[1] == 0:
            w_, V = sla.eig(A)
            E = V[:, [int(np.argmin(np.abs(w_ - lam)))]]
        E = E[:, :len(idx)]
        if E.shape[1] > 1:
            E = _align_to_C(lin, E, rows=[i for i, k in enumerate(lin.keys[:n]) if k[1] == "C"])
        U = E
        if E.shape[1] < len(idx):
            # Defective cluster (e.g. a rigid translation seen from the spinning frame): complete the
            # geometric eigenvectors with the rest of the Schur invariant subspace (generalised vectors).
            _, Z, sdim = sla.schur(A.astype(complex), output="complex", sort=lambda x: abs(x - lam) <= 2 * tol)
            S = Z[:, :sdim]
            R = S - E @ np.linalg.lstsq(E, S, rcond=None)[0]
            Q, sv, _ = np.linalg.svd(R, full_matrices=False)
            U = np.column_stack([E, Q[:, :len(idx) - E.shape[1]]])
        for j in range(U.shape[1]):
            z = _normalise(U[:, j], n)
            label, kind, energy = label_shape(lin, z, rigid_threshold=rigid_threshold)
            out.append(Mode(float(lam.imag / (2 * np.pi)), label, kind, lam, z, energy, frame, list(lin.names)))
    out.sort(key=lambda m: m.frequency_hz)
    return out


# ---------------------------------------------------------------------------------------------- helpers
def detector_modes(detector_cfg, *, spin_rate_rad_s: float = 0.0, frame: str = "body",
                   proof_mass_joint: str = "rpy") -> List[Mode]:
    """Build the plant for ``detector_cfg``, linearise at rest (``spin_rate_rad_s = 0``) or at steady spin, and
    return its modes (a convenience wrapper around the functions above)."""
    from eptest_drake.analysis.linearize import linearize_detector
    from eptest_drake.systems.plant import build_detector_plant, steady_spin_state

    dp = build_detector_plant(detector_cfg, proof_mass_joint=proof_mass_joint)
    lin = linearize_detector(dp, steady_spin_state(dp, spin_rate_rad_s))
    return modes_at_rest(lin) if spin_rate_rad_s == 0.0 else modes_at_spin(lin, frame)


def torsion_pair(modes: Sequence[Mode]) -> Dict[str, float]:
    """The differential- and common-torsion frequencies [Hz] among ``modes``, found by label."""
    out = {}
    for m in modes:
        for key in ("differential torsion", "common torsion"):
            if m.label == key and key not in out:
                out[key] = m.frequency_hz
    return out


def torsion_frequencies(detector_cfg) -> tuple:
    """``(f_differential, f_common)`` [Hz] of ``detector_cfg`` at rest."""
    p = torsion_pair(detector_modes(detector_cfg))
    return p.get("differential torsion", float("nan")), p.get("common torsion", float("nan"))


# ---------------------------------------------------------------------------------------------- geometry
PAPER_TORSION_HZ = (2.999, 3.486)   # paper "Numerical cases": differential, common torsion
GEOMETRY_FAMILIES = {
    # name: (unit offset direction of A's pivot line, of B's), both from the proof mass's centre, in P
    "same-side": ((0, 0, 1), (0, 0, 1)),
    "opposite-sides": ((0, 0, 1), (0, 0, -1)),
    "perpendicular": ((0, 0, 1), (0, 1, 0)),
    "A-only": ((0, 0, 1), (0, 0, 0)),
    "same-side-along-y": ((0, 1, 0), (0, 1, 0)),
}


def pivot_geometry(detector_cfg, offset_A_m, offset_B_m, half_separation_m: float = 0.05):
    """A copy of ``detector_cfg`` whose proof masses hang on two springs at ``±half_separation_m`` along x from
    the point ``offset_P_m`` (3-vector in P, from Po) — a pivot line parallel to x through that point."""
    import copy

    d = copy.deepcopy(detector_cfg)
    for p, off in (("A", offset_A_m), ("B", offset_B_m)):
        o = np.asarray(off, float)
        pts = [[float(o[0] - half_separation_m), float(o[1]), float(o[2])],
               [float(o[0] + half_separation_m), float(o[1]), float(o[2])]]
        getattr(d, f"suspension_{p}").attachment_points_m = pts
    return d


def _torsion_error(f, target=PAPER_TORSION_HZ):
    return max(abs(f[0] / target[0] - 1.0), abs(f[1] / target[1] - 1.0))


def fit_pivot_offset(detector_cfg, family: str, *, half_separation_m: float = 0.05, d_max_m: float = 0.15,
                     target=PAPER_TORSION_HZ) -> dict:
    """Search the pivot offset d [m] of a geometry ``family`` (see ``GEOMETRY_FAMILIES``, or ``"independent"``
    for separate d_A, d_B on the same side) that minimises the larger relative error of the two torsion
    frequencies against ``target`` (paper: 2.999, 3.486 Hz).  Returns ``{"family", "d_A_m", "d_B_m",
    "f_differential_hz", "f_common_hz", "max_rel_error"}``."""
    import scipy.optimize as so

    if family == "independent":
        def fun(v):
            f = torsion_frequencies(pivot_geometry(detector_cfg, (0, 0, v[0]), (0, 0, v[1]), half_separation_m))
            return [f[0] / target[0] - 1.0, f[1] / target[1] - 1.0]
        r = so.least_squares(fun, [0.06, 0.06], bounds=([0, 0], [d_max_m, d_max_m]), xtol=1e-12, ftol=1e-14)
        dA, dB = (float(v) for v in r.x)
        geo = pivot_geometry(detector_cfg, (0, 0, dA), (0, 0, dB), half_separation_m)
    else:
        uA, uB = (np.asarray(u, float) for u in GEOMETRY_FAMILIES[family])

        def err(d):
            return _torsion_error(torsion_frequencies(
                pivot_geometry(detector_cfg, d * uA, d * uB, half_separation_m)), target)
        r = so.minimize_scalar(err, bounds=(0.0, d_max_m), method="bounded", options={"xatol": 1e-7})
        dA = dB = float(r.x)
        geo = pivot_geometry(detector_cfg, dA * uA, dB * uB, half_separation_m)
    f = torsion_frequencies(geo)
    return {"family": family, "d_A_m": dA, "d_B_m": dB, "f_differential_hz": f[0], "f_common_hz": f[1],
            "max_rel_error": _torsion_error(f, target)}
