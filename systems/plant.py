"""The three-body detector as a continuous Drake MultibodyPlant (paper "Equations of motion", "Elastic Forces",
"Elastic torques", "Numerical cases").

Bodies and frames (Drake monogram notation, SI units):

- ``C`` (case) floats in W through a :class:`QuaternionFloatingJoint` (Drake's default floating joint); its
  state is ``q_WC`` (wxyz), ``p_WCo_W`` [m], ``w_WC_W`` [rad/s], ``v_WCo_W`` [m/s].
- ``A`` and ``B`` (proof masses) are each joined to C's body frame by a floating joint (default
  :class:`RpyFloatingJoint`, optionally :class:`QuaternionFloatingJoint`), so their pose *relative to C* is the
  state: ``rpy_CP`` [rad], ``p_CoPo_C`` [m], ``w_CP_C`` [rad/s], ``v_CoPo_C`` [m/s].  At rest ``R_CP = I`` and
  ``Po = Co``: all three geometric centres coincide (paper: the CMs "as coincident as possible").
- Every body frame's origin is the body's geometric centre (paper: "The body coordinate systems are centered
  in the body's geometrical center"); the CM offset ``p_BoBcm_B`` enters through the body's
  :class:`SpatialInertia` about its origin.
- Each proof mass P hangs from C on two springs, each a :class:`LinearBushingRollPitchYaw` between a frame on C
  and a frame on P at the same attachment point (zero rest length, so the rest pose is force-free).  Each
  bushing has the per-spring translational stiffness ``k = (kx, ky, kz)`` [N/m] and half of the proof mass's
  torsional stiffness ``kθ/2`` [N m/rad] (paper: kθ is per proof mass, k per spring), along the axes of
  Drake's bushing frame, halfway between the two frames (P's axes, and C's, to first order in the motion).
  For a small motion (δp, δθ) of P relative to C the four elements add up to the 6×6 stiffness
  :func:`eptest_drake.model.suspension.suspension_stiffness` (see :func:`add_detector`).  Their damping is the
  configured per-spring ``spring_damping_N_s_per_m`` and half of ``torsion_damping_Nm_s_per_rad``.
- ``springs="joint"`` builds the plant without the bushings: the free-fall Diagram applies the same law from
  the proof masses' joint coordinates (:mod:`eptest_drake.systems.suspension`), free of the world-pose rounding
  Drake's bushing carries (~1e-16 rad of relative rotation), which was the EP estimate's numerical floor.

There is no uniform gravity (W falls freely with the detector) and ``time_step = 0`` (continuous), so the
plant and its context convert to AutoDiffXd for :mod:`eptest_drake.analysis.linearize`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Sequence, Tuple

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    LinearBushingRollPitchYaw,
    QuaternionFloatingJoint,
    RotationalInertia,
    RpyFloatingJoint,
    SpatialInertia,
    WeldJoint,
)

from eptest_drake.config import (
    DetectorConfig,
    ReleaseConfig,
    RigidBodyConfig,
    SuspensionConfig,
    validate_rigid_body,
    validate_suspension,
)

__all__ = [
    "JointBlock", "DetectorHandles", "DetectorPlant", "build_detector_plant", "add_detector",
    "steady_spin_state", "release_state", "package_inertia", "PackageInertia", "SPRING_FORMULATIONS",
]

PROOF_MASSES = ("A", "B")
#: How the suspension springs are applied: Drake's LinearBushingRollPitchYaw in the plant (relative pose from
#: world poses), or the same law from the joint coordinates by a system outside the plant.
SPRING_FORMULATIONS = ("bushing", "joint")


@dataclass(frozen=True)
class JointBlock:
    """Where one floating joint's coordinates sit in the plant state ``x = [q; v]``.

    ``kind``: ``"quaternion"`` (nq = 7: q_FM wxyz, p_FM) or ``"rpy"`` (nq = 6: rpy_FM, p_FM); both have nv = 6
    ordered (w_FM_F, v_FM_F).  ``parent_is_world``: True for C (F = W), False for A, B (F = C's body frame).
    ``q_start``/``v_start``: offsets in q and v (so the velocity sits at ``num_positions + v_start`` in x).
    """
    detector: int
    body: str
    kind: str
    parent_is_world: bool
    q_start: int
    nq: int
    v_start: int
    nv: int = 6


@dataclass
class DetectorHandles:
    """The Drake elements of one detector: model instance, bodies, joints and bushings (per proof mass)."""
    model_instance: object
    bodies: Dict[str, object]
    joints: Dict[str, object]
    bushings: Dict[str, Tuple[object, ...]]


@dataclass
class DetectorPlant:
    """A (finalized, unless asked otherwise) MultibodyPlant holding one or more detectors.

    ``plant``: the :class:`MultibodyPlant` (float); ``config``: the :class:`DetectorConfig` it was built from;
    ``detectors``: one :class:`DetectorHandles` per copy (``detectors[0]`` is "the" detector);
    ``rigid``: True if A and B were welded to C (a rigid package, used to test rigid-body precession);
    ``springs``: ``"bushing"`` (Drake's bushings in the plant) or ``"joint"`` (none: the springs are applied from
    the joint coordinates outside the plant, :mod:`eptest_drake.systems.suspension`).
    ``bodies``/``joints``/``bushings`` are those of ``detectors[0]``.
    """
    plant: object
    config: DetectorConfig
    detectors: List[DetectorHandles]
    rigid: bool = False
    proof_mass_joint: str = "rpy"
    proof_masses: Tuple[str, ...] = PROOF_MASSES
    springs: str = "bushing"

    @property
    def bodies(self):
        return self.detectors[0].bodies

    @property
    def joints(self):
        return self.detectors[0].joints

    @property
    def bushings(self):
        return self.detectors[0].bushings

    def joint_blocks(self) -> List[JointBlock]:
        """Every floating joint's block in the state, detector by detector, C then A then B."""
        out = []
        for i, det in enumerate(self.detectors):
            for name in ("C",) + (() if self.rigid else tuple(self.proof_masses)):
                j = det.joints[name]
                out.append(JointBlock(detector=i, body=name,
                                      kind="quaternion" if j.num_positions() == 7 else "rpy",
                                      parent_is_world=(name == "C"),
                                      q_start=j.position_start(), nq=j.num_positions(),
                                      v_start=j.velocity_start()))
        return out


def _spatial_inertia(b: RigidBodyConfig):
    """SpatialInertia M_BBo_B about the body origin Bo (geometric centre), expressed in B, from the mass [kg],
    the CM offset p_BoBcm_B (3,) [m] and the central principal moments (Ix, Iy, Iz) along B's axes [kg m²].

    Source: textbook parallel-axis theorem, I_BBo = I_BBcm + m (|c|² 1 − c cᵀ) (Drake's
    ``SpatialInertia.MakeFromCentralInertia``); the paper's "Equations of motion" (body frames at the geometric
    centre, the CM at (x_CM, y_CM, z_CM) in it, principal axes).
    Tested in: tests/test_plant.py::test_structure (mass, CM and central moments read back from the plant).
    """
    Ix, Iy, Iz = (float(v) for v in b.inertia_kg_m2)
    return SpatialInertia.MakeFromCentralInertia(
        mass=float(b.mass_kg), p_PScm_E=np.asarray(b.p_BoBcm_B_m, float),
        I_SScm_E=RotationalInertia(Ix, Iy, Iz))


def add_detector(plant, cfg: DetectorConfig, name: str = "detector", *, rigid: bool = False,
                 proof_mass_joint: str = "rpy", proof_masses: Sequence[str] = PROOF_MASSES,
                 springs: str = "bushing") -> DetectorHandles:
    """Add one detector (bodies C, A, B; joints; four bushings) to an un-finalized ``plant``.

    ``name`` names the model instance (bodies are ``C``, ``A``, ``B`` inside it).  ``rigid``: weld A and B to C
    at their rest pose instead of springs (rigid package).  ``proof_mass_joint``: ``"rpy"`` or
    ``"quaternion"`` for the A–C and B–C floating joints.  ``proof_masses``: which of A, B to include (a
    lone spring–mass pair C + A for tests).  ``springs``: ``"bushing"`` (Drake's bushings in the plant) or
    ``"joint"`` (no bushings: the same law is applied from the joint coordinates by a system outside the plant,
    :mod:`eptest_drake.systems.suspension`; ``bushings`` is then empty).  Returns the :class:`DetectorHandles`.

    The spring law: spring i of P joins the point r_i (``attachment_points_m[i]``, the same coordinates in C and
    in P at rest) of both bodies with zero natural length; the bushing's force on P is −k ⊙ (the separation of
    the two points, in components along the bushing frame's axes) [N], and its "gimbal" torques are
    −(kθ/2) ⊙ (roll, pitch, yaw of P's frame relative to C's) [N m] (Drake's LinearBushingRollPitchYaw law; the
    torque vector equals them to first order).  For a small motion (δp, δθ) of P about Po relative to C, summed
    about Po:

        (F_P, τ_Po) = −K (δp, δθ),   K = Σ_i Bᵢᵀ diag(k) Bᵢ + diag(0, kθ),   Bᵢ = [1 | −[r_i]×]   (6×6, in C).

    Source: paper "Elastic Forces" (eq. 8: the attachment points' separation, projected in P's frame, times the
    stiffness vector, natural lengths l_i = 0), "Elastic torques" (eq. 11: their moments about P's origin) and
    "Numerical cases" (k per spring, kθ per proof mass).
    Tested in: tests/test_plant.py::test_spring_forces_at_attachment_points,
    tests/test_plant.py::test_bushings_match_the_small_motion_stiffness_of_the_springs,
    tests/test_plant.py::test_bushings_have_per_spring_and_half_torsion_stiffness
    """

    if proof_mass_joint not in ("rpy", "quaternion"):
        raise ValueError(f"proof_mass_joint: must be 'rpy' or 'quaternion', got {proof_mass_joint!r}")
    if springs not in SPRING_FORMULATIONS:
        raise ValueError(f"springs: must be one of {SPRING_FORMULATIONS}, got {springs!r}")
    if springs == "joint" and proof_mass_joint != "rpy":
        raise ValueError("springs='joint' needs roll-pitch-yaw proof-mass joints (proof_mass_joint='rpy')")
    if not proof_masses or any(p not in PROOF_MASSES for p in proof_masses):
        raise ValueError(f"proof_masses: must be a non-empty subset of {PROOF_MASSES}, got {proof_masses}")
    mi = plant.AddModelInstance(name)
    bodies = {n: plant.AddRigidBody(n, mi, _spatial_inertia(getattr(cfg, n))) for n in ("C",) + tuple(proof_masses)}
    C = bodies["C"]
    joints = {"C": plant.AddJoint(QuaternionFloatingJoint("C_floating", plant.world_frame(), C.body_frame()))}
    bushings = {}
    for p in proof_masses:
        P = bodies[p]
        if rigid:
            joints[p] = plant.AddJoint(WeldJoint(f"{p}_weld", C.body_frame(), P.body_frame(), RigidTransform()))
            continue
        J = RpyFloatingJoint if proof_mass_joint == "rpy" else QuaternionFloatingJoint
        joints[p] = plant.AddJoint(J(f"{p}_floating", C.body_frame(), P.body_frame()))
        if springs == "joint":                  # the springs are computed from the joint coordinates outside
            continue
        s: SuspensionConfig = getattr(cfg, f"suspension_{p}")
        k = np.asarray(s.spring_stiffness_N_per_m, float)
        kt = 0.5 * np.asarray(s.torsion_stiffness_Nm_per_rad, float)   # per proof mass, shared by 2 springs
        c = np.asarray(s.spring_damping_N_s_per_m, float)
        ct = 0.5 * np.asarray(s.torsion_damping_Nm_s_per_rad, float)
        items = []
        for i, pt in enumerate(s.attachment_points_m, start=1):
            X = RigidTransform(np.asarray(pt, float))
            # At rest R_CP = I and Po = Co, so the point's coordinates are the same in P and in C.
            f_C = plant.AddFrame(FixedOffsetFrame(f"{p}_spring{i}_on_C", C.body_frame(), X))
            f_P = plant.AddFrame(FixedOffsetFrame(f"{p}_spring{i}_on_{p}", P.body_frame(), X))
            items.append(plant.AddForceElement(LinearBushingRollPitchYaw(f_C, f_P, kt, ct, k, c)))
        bushings[p] = tuple(items)
    return DetectorHandles(model_instance=mi, bodies=bodies, joints=joints, bushings=bushings)


def build_detector_plant(detector_cfg: DetectorConfig, builder=None, *, copies: int = 1, rigid: bool = False,
                         proof_mass_joint: str = "rpy", proof_masses: Sequence[str] = PROOF_MASSES,
                         finalize: bool = True, springs: str = "bushing") -> DetectorPlant:
    """Build the continuous (time_step = 0), gravity-free MultibodyPlant of the detector.

    ``builder``: a :class:`DiagramBuilder` to add the plant to (else a stand-alone plant).  ``copies``: number
    of independent detectors in the one plant (model instances ``detector``, ``detector_1``, …; for
    benchmarks).  ``rigid``: weld A and B to C.  ``proof_masses``: subset of ("A", "B") to include.
    ``finalize``: call ``plant.Finalize()``.  ``springs``: ``"bushing"`` (default) or ``"joint"``
    (:func:`add_detector`).
    The configuration is validated first (:class:`~eptest_drake.config.ConfigError` naming the field).
    Returns a :class:`DetectorPlant`.
    """
    for n in ("A", "B", "C"):
        validate_rigid_body(f"detector.{n}", getattr(detector_cfg, n))
    for n in proof_masses:
        validate_suspension(f"detector.suspension_{n}", getattr(detector_cfg, f"suspension_{n}"))
    if int(copies) < 1:
        raise ValueError(f"copies: must be >= 1, got {copies}")
    plant = MultibodyPlant(time_step=0.0)
    if builder is not None:
        plant = builder.AddSystem(plant)
    plant.set_name("detector_plant")
    plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    dets = [add_detector(plant, detector_cfg, "detector" if i == 0 else f"detector_{i}", rigid=rigid,
                         proof_mass_joint=proof_mass_joint, proof_masses=proof_masses, springs=springs)
            for i in range(int(copies))]
    if finalize:
        plant.Finalize()
    return DetectorPlant(plant=plant, config=detector_cfg, detectors=dets, rigid=rigid,
                         proof_mass_joint=proof_mass_joint, proof_masses=tuple(proof_masses), springs=springs)


# ---------------------------------------------------------------------------------------------- states
@dataclass
class PackageInertia:
    """Mass properties of the whole detector (all bodies of one detector) at its rest configuration.

    ``mass_kg``; ``p_CoScm_C_m``: package CM from Co, in C [m]; ``I_SScm_C``: 3×3 inertia about the package CM,
    expressed in C [kg m²]; ``principal_moments``: ascending eigenvalues, ``principal_axes``: 3×3 columns (in C).
    ``spin_axis_index``: index of the principal axis closest to Cx; ``I_spin``/``I_transverse``: its moment
    and the two others (mean in ``I_t``).
    """
    mass_kg: float
    p_CoScm_C_m: np.ndarray
    I_SScm_C: np.ndarray
    principal_moments: np.ndarray
    principal_axes: np.ndarray
    spin_axis_index: int
    I_spin: float
    I_transverse: Tuple[float, float]

    @property
    def I_t(self) -> float:
        return 0.5 * (self.I_transverse[0] + self.I_transverse[1])


def _rest_context(dp: DetectorPlant):
    """A default plant context: every floating joint at the identity pose with zero velocity (A, B at rest in C)."""
    ctx = dp.plant.CreateDefaultContext()
    return ctx


def package_inertia(dp: DetectorPlant, detector: int = 0) -> PackageInertia:
    """The package's mass, CM and inertia about its CM, computed by the plant (``CalcSpatialInertia``) at the
    rest configuration (A, B at their rest pose in C); ``detector`` picks the copy.  Returns a
    :class:`PackageInertia` (in C, about the package CM Scm).

    The spin axis is the principal axis with the largest x component (|V[0, k]|); the paper's package is a
    minor-axis spinner (I_spin = 0.95 + 2 × 0.17 < I_t = 1.46 + 2 × 0.17 kg m²).

    Source: textbook parallel-axis theorem, I_SScm = Σ_b [I_b + m_b (|r_b|² 1 − r_b r_bᵀ)], r_b = p_ScmBcm
    (Drake's ``CalcSpatialInertia`` and ``SpatialInertia.Shift``); masses and moments from the paper's
    "Numerical cases".
    Tested in: tests/test_plant.py::test_package_inertia_parallel_axis
    """
    plant = dp.plant
    ctx = _rest_context(dp)
    det = dp.detectors[detector]
    frame_C = det.bodies["C"].body_frame()
    idx = [b.index() for b in det.bodies.values()]
    M_SCo_C = plant.CalcSpatialInertia(ctx, frame_C, idx)
    m = M_SCo_C.get_mass()
    p = np.asarray(M_SCo_C.get_com())
    I = M_SCo_C.Shift(p).CalcRotationalInertia().CopyToFullMatrix3()
    I = 0.5 * (I + I.T)
    w, V = np.linalg.eigh(I)
    k = int(np.argmax(np.abs(V[0, :])))
    others = tuple(float(w[i]) for i in range(3) if i != k)
    return PackageInertia(mass_kg=float(m), p_CoScm_C_m=p, I_SScm_C=I, principal_moments=w, principal_axes=V,
                          spin_axis_index=k, I_spin=float(w[k]), I_transverse=others)


def steady_spin_state(dp: DetectorPlant, spin_rate_rad_s: float, *, rate_error_rad_s: Sequence[float] = (0, 0, 0),
                      spin_phase_rad: float = 0.0) -> np.ndarray:
    """The full plant state x = [q; v] of every detector spinning rigidly about W's x axis.

    C is rotated by ``spin_phase_rad`` about Wx (R_WC = Rx(φ)); its angular velocity is
    ``w_WC_W = R_WC (spin_rate x̂ + rate_error_C)`` with ``rate_error_rad_s`` given in C [rad/s]; A and B sit at
    their rest pose in C with zero relative velocity (springs unstretched).  Each detector's package CM is
    placed at Wo and given zero velocity (v_WCo = w × p_WCo), so with zero rate error the state lies on the
    orbit of the symmetry "rotate about Wx" and the motion is a steady spin (up to the tiny centrifugal
    deflection of the springs by the CM offsets, O(m ω² δ / k) ≈ 1e-10 m).

    ``spin_rate_rad_s`` ω [rad/s]; ``spin_phase_rad`` φ [rad].  Returns x (nq + nv,), the plant's
    ``GetPositionsAndVelocities`` layout (:meth:`DetectorPlant.joint_blocks`).  Per detector:

        R_WC = Rx(φ),   p_WCo_W = −R_WC p_CoScm_C,   w_WC_W = R_WC (ω x̂ + e_C),   v_WCo_W = w_WC_W × p_WCo_W.

    Source: textbook rigid-body kinematics (a rigid rotation about a fixed CM, v = ω × p).
    Tested in: tests/test_plant.py::test_steady_spin_state_kinematics_with_phase_and_rate_error,
    tests/test_plant.py::test_steady_spin_phase_places_C
    """

    plant = dp.plant
    ctx = plant.CreateDefaultContext()
    R = RotationMatrix.MakeXRotation(spin_phase_rad)
    w_C = np.array([spin_rate_rad_s, 0.0, 0.0]) + np.asarray(rate_error_rad_s, float)
    w_W = R.multiply(w_C)
    for i, det in enumerate(dp.detectors):
        p_CoScm_C = package_inertia(dp, i).p_CoScm_C_m
        p_WCo = -R.multiply(p_CoScm_C)
        jC = det.joints["C"]
        jC.SetPose(ctx, RigidTransform(R, p_WCo))
        jC.set_angular_velocity(ctx, w_W)
        jC.set_translational_velocity(ctx, np.cross(w_W, p_WCo))
    return np.array(plant.GetPositionsAndVelocities(ctx))


def release_state(dp: DetectorPlant, release: ReleaseConfig, *, steady: bool = False) -> np.ndarray:
    """The state at release from a :class:`ReleaseConfig`: spin ``2π spin_rate_hz`` about Cx (= Wx at
    release) plus ``rate_error_rad_s`` in C (paper: ω_y = 1e-2 rad/s), zero initial nutation, proof masses at
    rest in C, C turned by ``spin_phase_deg`` about Wx.  ``steady=True`` drops the rate error (the steady-spin state linearised by
    :mod:`~eptest_drake.analysis.modes`).  Returns x (nq + nv,) as :func:`steady_spin_state`.

    Source: paper "Numerical cases" (the initial conditions at release: ω_x = 1.885 rad/s (0.3 Hz),
    ω_y = 1e-2 rad/s, initial nutation angle 0).
    Tested in: tests/test_plant.py::test_release_state
    """
    err = (0.0, 0.0, 0.0) if steady else tuple(release.rate_error_rad_s)
    return steady_spin_state(dp, 2.0 * np.pi * release.spin_rate_hz, rate_error_rad_s=err,
                             spin_phase_rad=np.radians(release.spin_phase_deg))
