"""Modal analysis of the detector from Drake's linearisation: frequencies, mode shapes and shape-derived labels,
at rest and at steady spin (paper "Numerical cases", Figure 9; "Equations of motion": six DOF per body).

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
  ``differential`` (A and B move in opposition relative to C), ``common`` (together), or ``A``/``B`` (only
  one takes part: the other's suspension deflection or its motion in space carries < 2 % of the energy).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Dict, List, Sequence

import numpy as np
import scipy.linalg as sla
import scipy.optimize as so

from eptest_drake.analysis.linearize import linearize_detector
from eptest_drake.analysis.spectra import _blas_pools
from eptest_drake.systems.plant import build_detector_plant, steady_spin_state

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
    m_pkg = sum(getattr(cfg, b).mass_kg for b in lin.package_bodies)
    I_pkg = np.sum([np.asarray(getattr(cfg, b).inertia_kg_m2, float) for b in lin.package_bodies], axis=0)
    for i, (_, body, q) in enumerate(lin.keys[:n]):
        axis = "xyz".index(q[-1])
        if body == "C":
            w[i] = I_pkg[axis] if q.startswith("theta") else m_pkg
        else:
            b = getattr(cfg, body)
            w[i] = b.inertia_kg_m2[axis] if q.startswith("theta") else b.mass_kg
    return w


class _LabelIndex:
    """Index arrays over the nv position entries of a linearisation, built once per linearisation."""

    def __init__(self, lin):
        n = lin.num_dof
        keys = lin.keys[:n]
        self.w = _weights(lin)
        body = np.array([k[1] for k in keys])
        qty = np.array([k[2] for k in keys])
        self.rel = np.isin(body, ("A", "B"))
        self.cls = {c: self.rel & np.isin(qty, qs) for c, qs in CLASSES.items()}
        self.cT = (body == "C") & np.char.startswith(qty.astype(str), "p")
        self.cR = (body == "C") & np.char.startswith(qty.astype(str), "theta")
        self.C_theta = np.array([np.where((body == "C") & (qty == f"theta_{a}"))[0] for a in "xyz"])  # 3 × ndet
        self.C_p = np.array([np.where((body == "C") & (qty == f"p_{a}"))[0] for a in "xyz"])  # 3 × ndet
        # package CM from Co in C [m] and package mass: rigid-body translation is measured at the package CM
        # (a rotation about a CM away from Co moves Co, which is not a translation of the package)
        cfg = lin.detector_config
        bodies = [getattr(cfg, b) for b in lin.package_bodies] if cfg is not None else []
        self.M = float(sum(b.mass_kg for b in bodies)) if bodies else 0.0
        self.c = (sum(b.mass_kg * np.asarray(b.p_BoBcm_B_m, float) for b in bodies) / self.M) if bodies \
            else np.zeros(3)
        where = {k: i for i, k in enumerate(keys)}
        self.pm = {}          # per proof mass and class: (indices, indices of C's same coordinate)
        for p in ("A", "B"):
            for c, qs in CLASSES.items():
                idx = [i for i, k in enumerate(keys) if k[1] == p and k[2] in qs]
                self.pm[p, c] = (np.array(idx, int), np.array([where[(keys[i][0], "C", keys[i][2])] for i in idx],
                                                              int))
        self.axis = {c: [self.rel & (qty == q) for q in qs] for c, qs in CLASSES.items() if len(qs) == 2}


def _label_index(lin):
    li = getattr(lin, "_label_index", None)
    if li is None:
        li = _LabelIndex(lin)
        try:
            lin._label_index = li
        except AttributeError:
            pass
    return li


def label_shape(lin, z: np.ndarray, *, rigid_threshold: float = 1e-3) -> tuple:
    """``(label, kind, energy)`` of the (complex) mode vector ``z`` (nz) of ``lin`` — see module doc.

    ``energy`` holds the shares of the weighted squared amplitudes ``w_i |z_i|²`` (position part):
    ``relative`` (A and B relative to C), each elastic class, ``C translation``, ``C rotation``.

    Tested in: tests/test_modes.py::test_labels_follow_the_shapes
    """
    li = _label_index(lin)
    n = lin.num_dof
    pos = z[:n]
    e = li.w * np.abs(pos) ** 2
    tot = float(e.sum()) or 1.0
    energy = {"relative": float(e[li.rel].sum() / tot)}
    for cname, mask in li.cls.items():
        energy[cname] = float(e[mask].sum() / tot)
    energy["C translation"] = float(e[li.cT].sum() / tot)
    energy["C rotation"] = float(e[li.cR].sum() / tot)

    if energy["relative"] < rigid_threshold:
        th_all, p_all = pos[li.C_theta], pos[li.C_p]                        # 3 × ndet each
        if li.M > 0:
            d_cm = p_all + np.cross(th_all, li.c[:, None], axis=0)         # δp of each package CM
            trans = li.M * float(np.sum(np.abs(d_cm) ** 2)) / tot
        else:
            trans = energy["C translation"]
        if trans >= energy["C rotation"]:
            return "rigid-body translation", "rigid-body", energy
        if lin.spin_rate_rad_s == 0.0:
            return "rigid-body rotation", "rigid-body", energy
        s = lin.spin_axis_W
        # Aggregated over detectors (identical copies mix in degenerate clusters): 3 × ndet arrays.
        th = pos[li.C_theta]
        wv = z[n + li.C_theta]
        along = np.abs(s @ th) ** 2
        if along.sum() >= np.sum(np.abs(th) ** 2) - along.sum():
            return "rigid-body spin", "rigid-body", energy
        ws = lin.spin_rate_rad_s
        dw_B = wv + ws * np.cross(s[:, None], th, axis=0)       # body-frame angular-velocity change
        dw_perp = dw_B - np.outer(s, s @ dw_B)
        th_perp = th - np.outer(s, s @ th)
        ratio = np.linalg.norm(dw_perp) / (ws * np.linalg.norm(th_perp) + 1e-300)
        return ("rigid-body tilt" if ratio < 0.1 else "rigid-body precession"), "rigid-body", energy

    cls = max(CLASSES, key=lambda c: energy[c])
    # Who takes part: a proof mass counts only if both its suspension is deflected (relative coordinate) and it
    # moves in space (relative coordinate plus C's motion, at first order since Po = Co at rest).  When B is
    # much stiffer than A, the mode "A swings, C and B counter-swing" deflects only A's springs, and the mode
    # "B swings against C, A stays put" moves only B in space; either test alone would call one of them common.
    amp, part = {}, {}
    for p in ("A", "B"):
        idx, cidx = li.pm[p, cls]
        rel_ = pos[idx]
        abs_ = rel_ + pos[cidx]
        wt = li.w[idx]
        amp[p] = rel_
        part[p] = min(float(np.sum(wt * np.abs(rel_) ** 2)), float(np.sum(wt * np.abs(abs_) ** 2)))
    if part["B"] < 0.02 * part["A"]:
        rel_word = "A"
    elif part["A"] < 0.02 * part["B"]:
        rel_word = "B"
    else:
        rel_word = "common" if np.real(np.vdot(amp["B"], amp["A"])) > 0 else "differential"
    detail = ""
    if cls in li.axis:
        e2 = np.array([e[m].sum() for m in li.axis[cls]])
        if e2.max() > 0.9 * e2.sum():
            ax = CLASSES[cls][int(np.argmax(e2))][-1]
            detail = f" about {ax}" if cls == "rocking" else f" {ax}"
    return f"{rel_word} {cls}{detail}", "elastic", energy


# ---------------------------------------------------------------------------------------------- rest
def stiffness_matrix(lin) -> tuple:
    """``(K, asymmetry)``: the nv × nv stiffness ``K = −M A₂₁`` [N/m, N m/rad, N/rad blocks] from the
    linearisation at rest (symmetrised), and ``max|K − Kᵀ| / max|K|`` (the bushings' linearisation is conservative).

    Source: textbook (at rest M q̈ + K q = 0, so ż = [[0, I], [−M⁻¹K, 0]] z).
    Tested in: tests/test_modes.py::test_lone_spring_mass_pair_all_six_modes
    """
    n = lin.num_dof
    K = -lin.mass_matrix @ lin.A[n:, :n]
    scale = float(np.abs(K).max()) or 1.0
    return 0.5 * (K + K.T), float(np.abs(K - K.T).max() / scale)


def _align_to_C(lin, U, rows=None):
    """Re-combine the columns of ``U`` (a basis of a degenerate subspace) so each is concentrated on one of C's
    coordinates (pivoted QR on C's rows): a readable basis for rigid-body subspaces."""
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
    frequency [Hz]: ``K φ = ω² M φ`` (scipy ``eigh``); rigid-body modes (|f| < ``zero_tol_hz``) get a C-aligned basis.

    Source: textbook closed form (the generalised symmetric eigenproblem of an undamped linear system).
    Tested in: tests/test_modes.py::test_pivot_through_cm_torsion_closed_forms (√(k/I) forms) and
    tests/test_modes.py::test_lone_spring_mass_pair_all_six_modes
    """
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
def _clean(A, rtol: float = 1e-20):
    """``A`` with entries below ``rtol·max|A|`` set to 0.  Such entries (products of the 1e-6 m CM offsets,
    ~1e-28 … 1e-39 against a 1e5 scale) are invisible to any backward-stable eigen-solver, but they make
    LAPACK's balancing pick extreme scalings and return eigenvectors with residuals of 1e-4 ‖A‖."""
    A = np.array(A, float)
    A[np.abs(A) < rtol * np.abs(A).max()] = 0.0
    return A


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
    share a Schur invariant-subspace basis.  Eigenvalues in rad/s, frequencies Im λ/2π in Hz.

    Source: textbook (a conservative gyroscopic system's eigenvalues are ±iω).  Tested in: tests/test_modes.py::test_spin_mode_frequency_by_nonlinear_simulation (the nonlinear plant turns at
    Im λ) and tests/test_modes.py::test_gyroscopic_splitting_and_labels_at_spin
    """
    # single-threaded BLAS/LAPACK (threadpoolctl): on a shared, loaded machine a multi-threaded OpenBLAS spends
    # most of a few-hundred-state eigen-analysis synchronising its threads
    with _blas_pools().limit(limits=1, user_api="blas"):
        return _modes_at_spin(lin, frame, rigid_threshold, cluster_rtol)


def _modes_at_spin(lin, frame, rigid_threshold, cluster_rtol) -> List[Mode]:
    A = _clean(lin.frame(frame))
    n = lin.num_dof
    vals, V = sla.eig(A)
    scale = float(np.abs(vals).max()) or 1.0
    scale_A = float(np.abs(A).max()) or 1.0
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
        Vc = V[:, idx]
        bad = np.linalg.norm(A @ Vc - Vc * vals[idx], axis=0) > 1e-8 * scale_A * np.linalg.norm(Vc, axis=0)
        if bad.any():                                    # guard: recompute inaccurate eigenvectors
            Vc = sla.null_space(A - lam * np.eye(A.shape[0]), rcond=1e-9)[:, :len(idx)]
        r = Vc.shape[1]
        if len(idx) == 1 or Vc.shape[1] < len(idx):
            U = Vc
        else:
            Uc, sv, _ = np.linalg.svd(Vc / np.linalg.norm(Vc, axis=0), full_matrices=False)
            r = int(np.sum(sv > 1e-6 * sv[0]))
            E = _align_to_C(lin, Uc[:, :r], rows=[i for i, k in enumerate(lin.keys[:n]) if k[1] == "C"])
            U = E
            if r < len(idx):
                # Defective cluster (e.g. a rigid translation seen from the spinning frame, a 2×2 Jordan block):
                # complete the eigenvectors with the rest of the Schur invariant subspace (generalised vectors).
                _, Z, sdim = sla.schur(A.astype(complex), output="complex",
                                       sort=lambda x: abs(x - lam) <= 2 * tol)
                S = Z[:, :sdim]
                R = S - E @ np.linalg.lstsq(E, S, rcond=None)[0]
                Q, _, _ = np.linalg.svd(R, full_matrices=False)
                U = np.column_stack([E, Q[:, :len(idx) - r]])
        n_eig = U.shape[1] if len(idx) == 1 or Vc.shape[1] < len(idx) else r
        for j in range(U.shape[1]):
            z = _normalise(U[:, j], n)
            # A generalised (Jordan-chain) vector q belongs to the mode of the eigenvector (A − λI) q.
            ref = z if j < n_eig else _normalise((A - lam * np.eye(A.shape[0])) @ U[:, j], n)
            label, kind, energy = label_shape(lin, ref, rigid_threshold=rigid_threshold)
            out.append(Mode(float(lam.imag / (2 * np.pi)), label, kind, lam, z, energy, frame, list(lin.names)))
    out.sort(key=lambda m: m.frequency_hz)
    return out


# ---------------------------------------------------------------------------------------------- helpers
def detector_modes(detector_cfg, *, spin_rate_rad_s: float = 0.0, frame: str = "body",
                   proof_mass_joint: str = "rpy") -> List[Mode]:
    """Build the plant for ``detector_cfg``, linearise at rest (``spin_rate_rad_s = 0``) or at steady spin, and
    return its modes (a convenience wrapper around the functions above)."""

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
    """``(f_differential, f_common)`` [Hz] of ``detector_cfg`` at rest.

    Tested in: tests/test_modes.py::test_offset_pivot_matches_rigid_pin_model (an independent pinned model)
    """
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
    "f_differential_hz", "f_common_hz", "max_rel_error"}`` (lengths in m).

    Source: paper "Numerical cases" (the target frequencies; Figure 8's attachment points are not given).
    Tested in: tests/test_modes.py::test_default_geometry_is_the_best_family
    """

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
