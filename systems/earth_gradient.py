"""Earth's tidal (gravity-gradient) field in the freely falling frame W, acting on every detector body
(W falls freely, so Earth's uniform g is absent from it but its gradient is not; the paper's release altitude
"typically 40 km").

Model: a spherical Earth of gravitational parameter GM_E below W's origin along −Wz, at distance
r = R_E + h (h the altitude).  To first order in the distance x from Wo (x/r ≈ 1e-7 over the detector's
motion; the next term is smaller by that factor and is neglected) the tidal acceleration is

    a(x) = Γ x,      Γ_W = (GM_E / r³) (3 ẑ ẑᵀ − I),        (1.4e-6 s⁻² at 40 km; stretches along Wz)

so the force and the torque about Bo on a body with origin p = p_WBo, orientation R = R_WB, mass m,
first moment c = p_BoBcm_B (CM offset) and second moments S_B = ∫ρρᵀ dm about Bo (in B) are exact for this
linear field:

    F_Bo_W = m Γ (p + R c),        τ_Bo_W = (m R c) × (Γ p) + ε_abc (S_W Γ)_bc,    S_W = R S_B Rᵀ.

Seen from the spinning body the quadrupole part turns at 2 f_s.

Source: closed form, the Hessian of the point-mass potential GM_E/r (tidal tensor) and its force and torque on
a rigid mass distribution in a linear field.
Tested in: tests/test_systems_sources.py::test_tidal_tensor_properties,
tests/test_systems_sources.py::test_earth_gradient_wrench_against_point_cloud
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform_
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.systems.framework import LeafSystem_

from eptest_drake.model.constants import EARTH_GM, EARTH_RADIUS

from .leaf_helpers import make_spatial_force, template_system

__all__ = ["EarthGravityGradient_", "EarthGravityGradient", "tidal_tensor", "second_moments_about_origin"]


def tidal_tensor(altitude_m: float, up_W=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Γ_W = (GM_E/r³)(3 û ûᵀ − I) (3, 3) [1/s²], expressed in W; r = R_E + ``altitude_m`` [m], û the local
    vertical ``up_W`` (3,) (normalised; default Wz).  Symmetric and traceless, eigenvalues (2, −1, −1) GM_E/r³.

    Source: closed form, the Hessian of the point-mass potential GM_E/|x − x_E| at Wo (textbook tidal tensor);
    GM_E and R_E from :mod:`eptest_drake.model.constants` (IERS 2010).
    Tested in: tests/test_systems_sources.py::test_tidal_tensor_properties (against the difference of exact
    point-mass fields)
    """
    u = np.asarray(up_W, dtype=float).reshape(3)
    u = u / np.linalg.norm(u)
    r = EARTH_RADIUS + float(altitude_m)
    return EARTH_GM / r ** 3 * (3.0 * np.outer(u, u) - np.eye(3))


def second_moments_about_origin(mass_kg: float, p_BoBcm_B, I_BBcm_B) -> np.ndarray:
    """S_B = ∫ ρ ρᵀ dm about Bo (in B) from the mass [kg], the CM offset p_BoBcm_B = c (3,) [m] and the central
    inertia I_BBcm_B (3, 3) [kg m²]: S = ½ tr(I) 1 − I + m c cᵀ (3, 3) [kg m²].

    Source: textbook (I = tr(S) 1 − S inverted, and the parallel-axis shift S_Bo = S_Bcm + m c cᵀ).
    Tested in: tests/test_systems_sources.py::test_earth_gradient_wrench_against_point_cloud (S of random point
    clouds)
    """
    I = np.asarray(I_BBcm_B, dtype=float).reshape(3, 3)
    c = np.asarray(p_BoBcm_B, dtype=float).reshape(3)
    return 0.5 * np.trace(I) * np.eye(3) - I + float(mass_kg) * np.outer(c, c)


@template_system("EarthGravityGradient_")
def EarthGravityGradient_(T):
    """Earth's tidal force and torque on a set of bodies (TemplateSystem: float, AutoDiffXd).

    .. pydrake_system::

        name: EarthGravityGradient
        input_ports:
        - body_poses
        output_ports:
        - spatial_forces

    Construction: ``EarthGravityGradient(Gamma_W, bodies)`` with ``Gamma_W`` (3, 3) [1/s²]
    (:func:`tidal_tensor`) and ``bodies`` a list of ``(body_index, mass_kg, p_BoBcm_B (3,), S_B (3, 3))``.

    Input port ``body_poses``: the plant's ``List[RigidTransform_[T]]`` (X_WB by BodyIndex).
    Output port ``spatial_forces`` (depends on ``body_poses`` only): ``List[ExternallyAppliedSpatialForce_[T]]``,
    one per body, applied at Bo, ``F_Bo_W`` = (torque about Bo, force) in W [N m, N]:

        f = m Γ (p + R c),    τ = (m R c) × (Γ p) + ε_abc (S_W Γ)_bc,    S_W = R S_B Rᵀ,

    (p = p_WBo_W, R = R_WB; exact for the linear field a = Γ x).  The float path evaluates the same bilinear
    forms from tensors precomputed at construction; the AutoDiffXd path calls :meth:`wrench_W`.

    Source: closed form, the force ∫ Γ x dm and torque ∫ ρ × Γ x dm of a rigid mass distribution in a linear
    field (module docstring).
    Tested in: tests/test_systems_sources.py::test_earth_gradient_wrench_against_point_cloud (both paths against
    brute-force sums over point clouds at random poses)
    """

    class Impl(LeafSystem_[T]):
        def _construct(self, Gamma_W, bodies, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._G = np.asarray(Gamma_W, dtype=float).reshape(3, 3)
            self._bodies = [(b[0], float(b[1]), np.asarray(b[2], float).reshape(3),
                             np.asarray(b[3], float).reshape(3, 3)) for b in bodies]
            self._ind = [int(b[0]) for b in self._bodies]
            self._m = np.array([b[1] for b in self._bodies])
            self._mc = np.array([b[1] * b[2] for b in self._bodies])
            self._S = np.array([b[3] for b in self._bodies])
            self._zero = np.zeros(3)
            self._precompute()
            self._body_poses_port = self.DeclareAbstractInputPort(
                "body_poses", AbstractValue.Make([RigidTransform_[T]()]))
            self._spatial_forces_port = self.DeclareAbstractOutputPort(
                "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce_[T]()]),
                self.CalcSpatialForces,
                prerequisites_of_calc={self.input_port_ticket(self._body_poses_port.get_index())})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._G, other._bodies, converter=converter)

        def get_body_poses_input_port(self):
            return self._body_poses_port

        def get_spatial_forces_output_port(self):
            return self._spatial_forces_port

        def _precompute(self):
            """Tensors of the float path: with r = vec(R_WB) (row-major, r[3b+i] = R_bi),
            τ_a = r·Tq[a]·r + r·(Tp[a] p)  and  F = m Γ p + Fr r.  Shapes (B bodies): ``_Tq`` (B, 27, 9),
            ``_Tp`` (B, 27, 3), ``_Fr`` (B, 3, 9).

            Source: the wrench of the class docstring written index by index (einsum below).
            Tested in: tests/test_systems_sources.py::test_earth_gradient_wrench_against_point_cloud
            """
            G = self._G
            eps = np.zeros((3, 3, 3))
            eps[0, 1, 2] = eps[1, 2, 0] = eps[2, 0, 1] = 1.0
            eps[0, 2, 1] = eps[2, 1, 0] = eps[1, 0, 2] = -1.0
            nb = len(self._bodies)
            Tq = np.zeros((nb, 3, 9, 9))
            Tp = np.zeros((nb, 3 * 9, 3))
            Fr = np.zeros((nb, 3, 9))
            for k, (_, m, c, S) in enumerate(self._bodies):
                mc = m * c
                # ε_abc (R S Rᵀ Γ)_bc = Σ ε_abc R_bi S_ij R_kj Γ_kc  →  Tq[a, (b,i), (k,j)]
                Tq[k] = np.einsum("abc,ij,kc->abikj", eps, S, G).reshape(3, 9, 9)
                # ((R mc) × (Γ p))_a = ε_abc R_bi mc_i Γ_cl p_l  →  Tp[(a,(b,i)), l]
                Tp[k] = np.einsum("abc,i,cl->abil", eps, mc, G).reshape(27, 3)
                # Γ R mc = Γ_ab R_bi mc_i  →  Fr[a, (b,i)]
                Fr[k] = np.einsum("ab,i->abi", G, mc).reshape(3, 9)
            self._Tq = Tq.reshape(nb, 27, 9)
            self._Tp = Tp
            self._Fr = Fr

        def wrench_W(self, R_WB, p_WBo, body: int):
            """(τ_Bo_W, F_Bo_W), each (3,) in W [N m, N], on body number ``body`` (position in the list) at pose
            (R_WB (3, 3), p_WBo_W (3,) [m]); any scalar type (the AutoDiffXd path).

            Source: the closed form of the class docstring.
            Tested in: tests/test_systems_sources.py::test_earth_gradient_wrench_against_point_cloud
            """
            _, m, c, S = self._bodies[body]
            G = self._G
            mc_W = R_WB @ (m * c)
            f = m * (G @ p_WBo) + G @ mc_W
            SW = R_WB @ S @ R_WB.T
            M = SW @ G
            Gp = G @ p_WBo
            tau = np.array([mc_W[1] * Gp[2] - mc_W[2] * Gp[1] + M[1, 2] - M[2, 1],
                            mc_W[2] * Gp[0] - mc_W[0] * Gp[2] + M[2, 0] - M[0, 2],
                            mc_W[0] * Gp[1] - mc_W[1] * Gp[0] + M[0, 1] - M[1, 0]])
            return tau, f

        def CalcSpatialForces(self, context, output):
            poses = self._body_poses_port.Eval(context)
            if T is float:                                    # vectorised over bodies, bilinear forms precomputed
                M = np.array([poses[i].GetAsMatrix34() for i in self._ind])          # (B, 3, 4)
                r = M[:, :, :3].reshape(-1, 9, 1)                                    # vec(R_WB), row-major
                p = M[:, :, 3]
                # torque: quadratic in R (S part) + bilinear in (R, p) (dipole part); force: linear in (R, p)
                quad = (self._Tq @ r).reshape(-1, 3, 9) @ r                          # (B, 3, 1)
                Pp = np.einsum("bij,bj->bi", self._Tp, p).reshape(-1, 3, 9) @ r      # (B, 3, 1)
                tau = (quad + Pp)[:, :, 0]
                f = self._m[:, None] * (p @ self._G) + (self._Fr @ r)[:, :, 0]
                output.set_value([make_spatial_force(T, b[0], self._zero, tau[i], f[i])
                                  for i, b in enumerate(self._bodies)])
                return
            out = []
            for i, (bi, _, _, _) in enumerate(self._bodies):
                X = poses[int(bi)]
                tau, f = self.wrench_W(np.asarray(X.rotation().matrix()), np.asarray(X.translation()), i)
                out.append(make_spatial_force(T, bi, np.zeros(3), tau, f))
            output.set_value(out)

    return Impl


EarthGravityGradient = EarthGravityGradient_[None]
