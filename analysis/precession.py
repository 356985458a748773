"""Rigid-body precession of the spinning detector package (paper "Numerical cases": "a minor-inertia-axis spinner
that exhibits a prograde precession"; "Conclusions": the precession frequency must be non-commensurate with the
spin frequency).

For a torque-free body spinning at ω_s about its principal axis x with transverse moments I_y, I_z:

- body-frame precession (nutation) frequency, the rate at which the transverse angular velocity turns in the
  body: ``λ = ω_s √((I_y − I_x)(I_z − I_x) / (I_y I_z))``, i.e. ``λ = ω_s (I_t − I_x)/I_t`` when I_y = I_z = I_t;
- inertial nutation rate, the rate at which the spin axis cones about the angular momentum in W:
  ``I_x ω_s / I_t`` (axisymmetric body).

A minor-axis spinner (I_x smallest) is stable, its body cone rolls on the outside of the space cone and its
transverse angular velocity turns in the body opposite to the spin: *prograde* (direct) precession, as the paper
says; a major-axis spinner (I_x largest) precesses *retrograde*; an intermediate-axis spin is unstable.

The package inertia comes from the plant (:func:`~eptest_drake.systems.plant.package_inertia`); the linearised
rates come from the rigid-package plant (A and B welded to C) and from the elastic detector, in the spinning frame
(λ) and in W (inertial nutation); a short Drake simulation of one rigid body is an independent check of λ.
Rates in rad/s, frequencies in Hz, moments in kg m² about the package CM, axes those of C (x the spin axis).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import QuaternionFloatingJoint, RotationalInertia, SpatialInertia
from pydrake.systems.analysis import Simulator

from eptest_drake.analysis.linearize import linearize_detector
from eptest_drake.analysis.modes import modes_at_spin
from eptest_drake.systems.plant import build_detector_plant, package_inertia, steady_spin_state

__all__ = ["Precession", "precession_formula", "package_precession", "precession_from_linearization",
           "rigid_package_precession", "simulate_rigid_body_precession"]

TWO_PI = 2.0 * np.pi


@dataclass
class Precession:
    """Precession figures.  Rates in rad/s, frequencies in Hz; ``I_x`` the spin-axis moment and ``I_y``,
    ``I_z`` the transverse ones [kg m²] about the package CM; ``spinner``: ``"minor-axis"``, ``"major-axis"`` or
    ``"intermediate-axis"``; ``direction``: ``"prograde"``, ``"retrograde"`` or ``"unstable"``."""
    spin_rate_rad_s: float
    I_x: float
    I_y: float
    I_z: float
    spinner: str
    direction: str
    body_frame_rad_s: float
    inertial_nutation_rad_s: float

    @property
    def I_t(self) -> float:
        """The mean transverse moment ½ (I_y + I_z) [kg m²]."""
        return 0.5 * (self.I_y + self.I_z)

    @property
    def body_frame_hz(self) -> float:
        return self.body_frame_rad_s / TWO_PI

    @property
    def inertial_nutation_hz(self) -> float:
        return self.inertial_nutation_rad_s / TWO_PI

    def to_dict(self) -> dict:
        d = {k: float(v) if isinstance(v, (float, np.floating)) else v for k, v in asdict(self).items()}
        d.update(body_frame_hz=self.body_frame_hz, inertial_nutation_hz=self.inertial_nutation_hz,
                 I_t=self.I_t, spin_hz=self.spin_rate_rad_s / TWO_PI)
        return d


def precession_formula(I_x: float, I_transverse: Sequence[float], spin_rate_rad_s: float) -> Precession:
    """Closed-form precession of a torque-free body spinning at ``spin_rate_rad_s`` [rad/s] about its principal
    axis of moment ``I_x`` [kg m²], transverse principal moments ``I_transverse = (I_y, I_z)`` [kg m²]:
    λ = ω_s √(|(I_y − I_x)(I_z − I_x)| / (I_y I_z)) (the growth rate instead when I_x is intermediate) and the
    inertial nutation rate I_x ω_s / I_t, I_t = ½ (I_y + I_z) (exact for I_y = I_z).

    Source: textbook closed form (Euler's equations of a torque-free rigid body linearised about steady spin).
    Tested in: tests/test_precession.py::test_default_package_by_hand (the paper's package),
    tests/test_precession.py::test_asymmetric_formula_reduces_and_intermediate_is_unstable and
    tests/test_precession.py::test_simulated_rigid_body_confirms_lambda (a Drake simulation).
    """
    Iy, Iz = (float(v) for v in I_transverse)
    ws = float(spin_rate_rad_s)
    prod = (Iy - I_x) * (Iz - I_x)
    if I_x < min(Iy, Iz):
        spinner, direction = "minor-axis", "prograde"
    elif I_x > max(Iy, Iz):
        spinner, direction = "major-axis", "retrograde"
    else:
        spinner, direction = "intermediate-axis", "unstable"
    lam = ws * np.sqrt(abs(prod) / (Iy * Iz))            # imaginary growth rate if prod < 0 (unstable)
    It = 0.5 * (Iy + Iz)
    return Precession(spin_rate_rad_s=ws, I_x=float(I_x), I_y=Iy, I_z=Iz, spinner=spinner, direction=direction,
                      body_frame_rad_s=float(lam), inertial_nutation_rad_s=float(I_x * ws / It))


def package_precession(dp, spin_rate_rad_s: float, detector: int = 0) -> Precession:
    """:func:`precession_formula` with the package inertia about the common CM computed by the plant
    (:func:`~eptest_drake.systems.plant.package_inertia` of ``detector``; ``spin_rate_rad_s`` [rad/s]).

    Tested in: tests/test_precession.py::test_default_package_by_hand
    """

    pi = package_inertia(dp, detector)
    return precession_formula(pi.I_spin, pi.I_transverse, spin_rate_rad_s)


def _body_rate_perturbation(lin, z):
    """Body-frame angular-velocity perturbation of detector 0's C in the mode vector ``z`` (nz, complex):
    δw_B = δw + ω_s ŝ × dθ (3, complex) [rad/s per unit mode amplitude], ŝ the spin axis in W (the rate seen
    in a frame that turns with the perturbed attitude)."""
    n = lin.num_dof
    th = np.array([z[[i for i, k in enumerate(lin.keys[:n]) if k[0] == 0 and k[1] == "C" and k[2] == f"theta_{a}"][0]]
                   for a in "xyz"])
    w = np.array([z[n + [i for i, k in enumerate(lin.keys[:n]) if k[0] == 0 and k[1] == "C"
                         and k[2] == f"theta_{a}"][0]] for a in "xyz"])
    return w + lin.spin_rate_rad_s * np.cross(lin.spin_axis_W, th)


def precession_from_linearization(lin) -> dict:
    """Precession read from a linearisation at steady spin: the rigid-body mode labelled ``precession``.

    Returns ``{"body_frame_rad_s", "inertial_nutation_rad_s", "direction", "body_frame_growth_1_per_s"}``:
    λ from ``A_body``, the nutation rate from ``A_inertial`` (exact for an axisymmetric package), and the
    direction from the sense in which the mode's transverse body-frame angular velocity turns relative to the
    spin (opposite: prograde; same: retrograde).  ``lin``: a
    :class:`~eptest_drake.analysis.linearize.LinearizedDetector` at steady spin; rates in rad/s.

    Source: textbook (a minor-axis spinner's transverse body rate turns against the spin: prograde precession;
    paper "Numerical cases").
    Tested in: tests/test_precession.py::test_linearisation_matches_formula (rigid package against the formula,
    both senses) and tests/test_precession.py::test_elastic_detector_precession_converges_to_rigid.
    """

    body = [m for m in modes_at_spin(lin, "body") if m.label == "rigid-body precession"]
    inert = [m for m in modes_at_spin(lin, "inertial") if m.label == "rigid-body precession"]
    if not body:
        raise RuntimeError("no rigid-body precession mode found in the linearisation at spin")
    m = body[0]
    dw = _body_rate_perturbation(lin, m.shape)
    s = lin.spin_axis_W
    # Transverse components in a right-handed (e1, e2, s) basis; turning sense = sign Im(a conj b).
    e1 = np.cross(s, [0.0, 0.0, 1.0]) if abs(s[2]) < 0.9 else np.cross(s, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(s, e1)
    a, b = e1 @ dw, e2 @ dw
    sense = np.sign(np.imag(a * np.conj(b)))
    return {"body_frame_rad_s": float(m.eigenvalue.imag), "body_frame_growth_1_per_s": float(m.eigenvalue.real),
            "inertial_nutation_rad_s": float(inert[0].eigenvalue.imag) if inert else float("nan"),
            "direction": "prograde" if sense < 0 else "retrograde"}


def rigid_package_precession(detector_cfg, spin_rate_rad_s: float) -> dict:
    """Linearise the rigid package (A and B welded to C at their rest pose) at steady spin and read its
    precession (:func:`precession_from_linearization`); also returns the formula from the same plant
    (``"formula"``: a :class:`Precession`).  ``spin_rate_rad_s`` [rad/s].

    Tested in: tests/test_precession.py::test_linearisation_matches_formula
    """

    dp = build_detector_plant(detector_cfg, rigid=True)
    lin = linearize_detector(dp, steady_spin_state(dp, spin_rate_rad_s))
    out = precession_from_linearization(lin)
    out["formula"] = package_precession(dp, spin_rate_rad_s)
    return out


def simulate_rigid_body_precession(I_x: float, I_t: float, spin_rate_rad_s: float, *, rate_error_rad_s: float = 1e-2,
                                   duration_s: float = 10.0, accuracy: float = 1e-12,
                                   sample_dt_s: float = 0.01) -> dict:
    """Simulate one free axisymmetric rigid body (moments I_x, I_t, I_t [kg m²]) in Drake, released spinning at
    ``spin_rate_rad_s`` about its x axis with ``rate_error_rad_s`` about y, and measure the rate at which its
    transverse body-frame angular velocity turns (a fit of the unwrapped phase of ω_y + i ω_z).

    Returns ``{"body_frame_rad_s": |slope|, "sense": "opposite to spin"|"with spin", "residual_rad": max fit
    residual}``.  Euler's equations make this rate exactly λ for any amplitude (axisymmetric body).
    ``duration_s``, ``sample_dt_s`` [s]; ``accuracy``: the error-controlled integrator's target accuracy.

    Source: textbook closed form (Euler's equations: ω_y + i ω_z turns at ω_s (I_t − I_x)/I_t in the body).
    Tested in: tests/test_precession.py::test_simulated_rigid_body_confirms_lambda
    """

    plant = MultibodyPlant(0.0)
    plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    body = plant.AddRigidBody("body", SpatialInertia.MakeFromCentralInertia(
        1.0, np.zeros(3), RotationalInertia(I_x, I_t, I_t)))
    j = plant.AddJoint(QuaternionFloatingJoint("float", plant.world_frame(), body.body_frame()))
    plant.Finalize()
    sim = Simulator(plant)
    ctx = sim.get_mutable_context()
    j.SetPose(ctx, RigidTransform())
    j.set_angular_velocity(ctx, np.array([spin_rate_rad_s, rate_error_rad_s, 0.0]))
    sim.get_mutable_integrator().set_target_accuracy(accuracy)
    sim.Initialize()
    ts = np.arange(0.0, duration_s + 1e-12, sample_dt_s)
    phase = []
    for t in ts:
        sim.AdvanceTo(t)
        R = plant.EvalBodyPoseInWorld(ctx, body).rotation().matrix()
        w_B = R.T @ plant.EvalBodySpatialVelocityInWorld(ctx, body).rotational()
        phase.append(np.arctan2(w_B[2], w_B[1]))
    ph = np.unwrap(np.array(phase))
    slope, icpt = np.polyfit(ts, ph, 1)
    return {"body_frame_rad_s": float(abs(slope)), "sense": "opposite to spin" if slope * spin_rate_rad_s < 0
            else "with spin", "residual_rad": float(np.max(np.abs(ph - (slope * ts + icpt))))}
