"""Earth's tidal (gravity-gradient) field in the freely falling frame W, acting on every detector body
(DESIGN.md §3/§4: W falls freely, so Earth's uniform g is absent from it but its gradient is not; the paper's
release altitude "typically 40 km").

Model: a spherical Earth of gravitational parameter GM_E below W's origin along −Wz, at distance
r = R_E + h (h the altitude).  To first order in the distance x from Wo (x/r ≈ 1e-7 over the detector's
motion; the next term is smaller by that factor and is neglected) the tidal acceleration is

    a(x) = Γ x,      Γ_W = (GM_E / r³) (3 ẑ ẑᵀ − I),        (1.4e-6 s⁻² at 40 km; stretches along Wz)

so the force and the torque about Bo on a body with origin p = p_WBo, orientation R = R_WB, mass m,
first moment c = p_BoBcm_B (CM offset) and second moments S_B = ∫ρρᵀ dm about Bo (in B) are exact for this
linear field:

    F_Bo_W = m Γ (p + R c),        τ_Bo_W = (m R c) × (Γ p) + ε_abc (S_W Γ)_bc,    S_W = R S_B Rᵀ.

Seen from the spinning body the quadrupole part turns at 2 f_s (DESIGN.md §4).
"""

from __future__ import annotations

import numpy as np

from eptest_drake.constants import EARTH_GM, EARTH_RADIUS

from .multipole_gravity import (_AbstractValue, _AutoDiffXd, _EASF_, _LeafSystem_, _RigidTransform_,
                                _TemplateSystem, make_spatial_force)

__all__ = ["EarthGravityGradient_", "EarthGravityGradient", "tidal_tensor", "second_moments_about_origin"]


def tidal_tensor(altitude_m: float, up_W=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Γ_W = (GM_E/r³)(3 û ûᵀ − I) [1/s²], r = R_E + ``altitude_m``, û the local vertical ``up_W`` (3, 3)."""
    u = np.asarray(up_W, dtype=float).reshape(3)
    u = u / np.linalg.norm(u)
    r = EARTH_RADIUS + float(altitude_m)
    return EARTH_GM / r ** 3 * (3.0 * np.outer(u, u) - np.eye(3))


def second_moments_about_origin(mass_kg: float, p_BoBcm_B, I_BBcm_B) -> np.ndarray:
    """S_B = ∫ ρ ρᵀ dm about Bo (in B) from the mass, the CM offset and the central inertia I_BBcm_B (3, 3):
    S = ½ tr(I) 1 − I + m c cᵀ [kg m²]."""
    I = np.asarray(I_BBcm_B, dtype=float).reshape(3, 3)
    c = np.asarray(p_BoBcm_B, dtype=float).reshape(3)
    return 0.5 * np.trace(I) * np.eye(3) - I + float(mass_kg) * np.outer(c, c)


@_TemplateSystem.define("EarthGravityGradient_", T_list=(float, _AutoDiffXd))
def EarthGravityGradient_(T):
    """Earth's tidal force and torque on a set of bodies (TemplateSystem: float, AutoDiffXd).

    Construction: ``EarthGravityGradient(Gamma_W, bodies)`` with ``Gamma_W`` (3, 3) [1/s²]
    (:func:`tidal_tensor`) and ``bodies`` a list of ``(body_index, mass_kg, p_BoBcm_B (3,), S_B (3, 3))``.

    Input port ``body_poses``: the plant's ``List[RigidTransform_[T]]`` (X_WB by BodyIndex).
    Output port ``spatial_forces``: ``List[ExternallyAppliedSpatialForce_[T]]``, one per body, applied at Bo,
    ``F_Bo_W`` = (torque about Bo, force) in W [N m, N].
    """

    class Impl(_LeafSystem_[T]):
        def _construct(self, Gamma_W, bodies, converter=None):
            _LeafSystem_[T].__init__(self, converter)
            self._G = np.asarray(Gamma_W, dtype=float).reshape(3, 3)
            self._bodies = [(b[0], float(b[1]), np.asarray(b[2], float).reshape(3),
                             np.asarray(b[3], float).reshape(3, 3)) for b in bodies]
            self._ind = [int(b[0]) for b in self._bodies]
            self._m = np.array([b[1] for b in self._bodies])
            self._mc = np.array([b[1] * b[2] for b in self._bodies])
            self._S = np.array([b[3] for b in self._bodies])
            self._zero = np.zeros(3)
            self._poses = self.DeclareAbstractInputPort("body_poses", _AbstractValue.Make([_RigidTransform_[T]()]))
            self.DeclareAbstractOutputPort(
                "spatial_forces", lambda: _AbstractValue.Make([_EASF_[T]()]), self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._G, other._bodies, converter=converter)

        def wrench_W(self, R_WB, p_WBo, body: int):
            """(τ_Bo_W, F_Bo_W) on body number ``body`` (position in the list) at pose (R_WB, p_WBo)."""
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

        def _calc(self, context, output):
            poses = self._poses.Eval(context)
            if T is float:                                    # vectorised over bodies
                M = np.array([poses[i].GetAsMatrix34() for i in self._ind])          # (B, 3, 4)
                R, p = M[:, :, :3], M[:, :, 3]
                G = self._G
                mc = (R @ self._mc[:, :, None])[:, :, 0]                           # (B, 3) m R c
                Gp = p @ G                                                           # Γ p (Γ symmetric)
                f = self._m[:, None] * Gp + mc @ G
                SG = R @ self._S @ np.swapaxes(R, 1, 2) @ G                          # (B, 3, 3)
                tau = np.empty_like(f)
                tau[:, 0] = mc[:, 1] * Gp[:, 2] - mc[:, 2] * Gp[:, 1] + SG[:, 1, 2] - SG[:, 2, 1]
                tau[:, 1] = mc[:, 2] * Gp[:, 0] - mc[:, 0] * Gp[:, 2] + SG[:, 2, 0] - SG[:, 0, 2]
                tau[:, 2] = mc[:, 0] * Gp[:, 1] - mc[:, 1] * Gp[:, 0] + SG[:, 0, 1] - SG[:, 1, 0]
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
