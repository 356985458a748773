"""Multipole engine: recurrence, fast path vs per-element vs brute force, truncation scaling, Newton's 3rd law."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from eptest_drake.model.constants import G
from eptest_drake.model.inertia import from_point_cloud
from eptest_drake.model.multipole import (
    check_convergence,
    inv_r_taylor,
    potential_derivatives,
    rotations_about_x,
    wrench_brute_force,
    wrench_by_order,
    wrench_per_element,
    wrench_tensor_method,
)


def _sources(rng, n=25):
    L = rng.normal(size=(n, 3)) * 0.3 + np.array([1.2, 0.4, -0.5])
    return L, rng.random(n) + 0.5


def _cloud(rng, n=30, scale=0.03):
    return rng.normal(size=(n, 3)) * scale, rng.random(n) * 0.05 + 0.01


def test_inv_r_taylor_matches_closed_forms():
    # a[α] = ∂^α(1/r)/α!  — closed forms of the first derivatives, written out by hand.
    x = np.array([[0.3, -0.7, 1.1]])
    r = np.linalg.norm(x)
    a = inv_r_taylor(x, 3)[0]
    X, Y, Z = x[0]
    assert a[0, 0, 0] == pytest.approx(1 / r, rel=1e-15)
    assert a[1, 0, 0] == pytest.approx(-X / r**3, rel=1e-14)
    assert a[0, 0, 1] == pytest.approx(-Z / r**3, rel=1e-14)
    assert a[2, 0, 0] == pytest.approx((3 * X**2 - r**2) / r**5 / 2, rel=1e-13)
    assert a[1, 1, 0] == pytest.approx(3 * X * Y / r**5, rel=1e-13)
    assert a[1, 1, 1] == pytest.approx(-15 * X * Y * Z / r**7, rel=1e-13)
    assert a[3, 0, 0] == pytest.approx(-(15 * X**3 / r**7 - 9 * X / r**5) / 6, rel=1e-13)


def test_inv_r_taylor_matches_finite_differences_at_order_4():
    x0 = np.array([0.4, 0.9, -0.6])
    a = inv_r_taylor(x0[None], 5)[0]
    h = 2e-4

    def d3(x):  # ∂x∂y∂z (1/r) closed form
        r = np.linalg.norm(x)
        return -15 * x[0] * x[1] * x[2] / r**7

    # ∂x^2 ∂y ∂z (1/r) / (2! 1! 1!) from a central difference of the closed form in x
    fd = (d3(x0 + [h, 0, 0]) - d3(x0 - [h, 0, 0])) / (2 * h) / 2
    assert a[2, 1, 1] == pytest.approx(fd, rel=1e-5)
    # ∂x^3 ∂y ∂z (1/r) / (3! 1! 1!) from a second central difference
    fd2 = (d3(x0 + [h, 0, 0]) - 2 * d3(x0) + d3(x0 - [h, 0, 0])) / h**2 / 6
    assert a[3, 1, 1] == pytest.approx(fd2, rel=1e-5)


def test_harmonic_laplace_identity_every_order():
    # 1/r is harmonic: Σ_i ∂_i² ∂^β (1/r) = 0 for every β, i.e. Σ_i (β_i+1)(β_i+2) a[β+2e_i] = 0.
    a = inv_r_taylor(np.array([[0.2, -0.5, 0.8]]), 9)[0]
    for k in range(8):
        for p in range(k + 1):
            for q in range(k + 1 - p):
                r = k - p - q
                s = ((p + 1) * (p + 2) * a[p + 2, q, r] + (q + 1) * (q + 2) * a[p, q + 2, r]
                     + (r + 1) * (r + 2) * a[p, q, r + 2])
                scale = np.abs(a[p + 2, q, r]) * (p + 1) * (p + 2) + 1e-300
                assert abs(s) <= 1e-11 * scale + 1e-14 * np.abs(a).max()


def test_point_mass_force_is_exact_newton():
    rng = np.random.default_rng(1)
    L, m = _sources(rng)
    J = from_point_cloud([[0, 0, 0]], [2.0], 4)
    T = potential_derivatives(L, m, np.zeros(3), 5)
    f, t = wrench_by_order(T, J.J, 4)
    d = L
    expect = (G * 2.0 * m[:, None] * d / np.linalg.norm(d, axis=1)[:, None] ** 3).sum(0)
    np.testing.assert_allclose(f[0], expect, rtol=1e-14)
    assert np.abs(f[1:]).max() == 0.0 and np.abs(t).max() == 0.0


def test_tensor_method_equals_per_element():
    rng = np.random.default_rng(2)
    L, m = _sources(rng)
    P, w = _cloud(rng)
    J = from_point_cloud(P, w, 6)
    p = np.array([0.01, -0.02, 0.03])
    R = rotations_about_x(np.linspace(0, 2 * np.pi, 12, endpoint=False),
                          R_KB0=np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0.0]]))
    T = potential_derivatives(L, m, p, 7)
    fT, tT = wrench_tensor_method(T, J, R, 6)
    fE, tE = wrench_per_element(L, m, p, J, R, 6)
    for k in range(7):
        np.testing.assert_allclose(fT[:, k], fE[:, k], rtol=0, atol=1e-13 * np.abs(fE[:, k]).max() + 1e-300)
        np.testing.assert_allclose(tT[:, k], tE[:, k], rtol=0, atol=1e-13 * np.abs(tE[:, k]).max() + 1e-300)


def test_series_converges_to_brute_force_and_torque_is_sum_of_element_torques():
    rng = np.random.default_rng(3)
    L, m = _sources(rng)
    P, w = _cloud(rng)
    J = from_point_cloud(P, w, 10)
    R = rotations_about_x([0.3, 1.7])
    T = potential_derivatives(L, m, np.zeros(3), 11)
    f, t = wrench_tensor_method(T, J, R, 10)
    fb, tb = wrench_brute_force(L, m, np.zeros(3), P, w, R)
    np.testing.assert_allclose(f.sum(1), fb, rtol=0, atol=1e-12 * np.abs(f[:, 0]).max())
    np.testing.assert_allclose(t.sum(1), tb, rtol=0, atol=1e-12 * np.abs(f[:, 0]).max() * 0.1)


def test_truncation_residual_falls_like_size_to_the_m_plus_1():
    # Asymmetric body (every order present), one source at distance 1 m: residual after order m ∝ (L/R)^(m+1).
    rng = np.random.default_rng(4)
    P0, w = _cloud(rng, n=20, scale=1.0)
    P0 /= np.linalg.norm(P0, axis=1).max()
    L = np.array([[0.6, 0.7, 0.38]])
    m = np.array([100.0])
    T = potential_derivatives(L, m, np.zeros(3), 7)
    sizes = np.array([0.01, 0.02, 0.04, 0.08])
    for order in (0, 1, 2, 3, 4, 5):
        res = []
        for s in sizes:
            P = P0 * s
            J = from_point_cloud(P, w, order)
            f, _ = wrench_by_order(T, J.J, order)
            fb, _ = wrench_brute_force(L, m, np.zeros(3), P, w, np.eye(3)[None])
            res.append(np.linalg.norm(f.sum(0) - fb[0]))
        slope = np.polyfit(np.log(sizes), np.log(res), 1)[0]
        assert slope == pytest.approx(order + 1, abs=0.15), (order, slope, res)


def test_newtons_third_law_body_on_capsule():
    # Force of body on each lump (from the body's own potential, brute force) sums to minus the force on
    # the body; torques about Ko balance too.
    rng = np.random.default_rng(5)
    L, m = _sources(rng)
    P, w = _cloud(rng)
    p = np.array([0.02, 0.0, -0.01])
    J = from_point_cloud(P, w, 8)
    T = potential_derivatives(L, m, p, 9)
    f, t = wrench_by_order(T, J.J, 8)
    F_body = f.sum(0)
    tau_body_about_p = t.sum(0)
    X = p + P
    d = X[None, :, :] - L[:, None, :]  # lump -> body node
    f_lumps = (G * m[:, None, None] * w[None, :, None] * d / np.linalg.norm(d, axis=2)[..., None] ** 3).sum(1)
    np.testing.assert_allclose(F_body, -f_lumps.sum(0), rtol=1e-10)
    tau_body_about_K = tau_body_about_p + np.cross(p, F_body)
    tau_lumps_about_K = np.cross(L, f_lumps).sum(0)
    # series truncated at order 8: residual ~ (size/distance)^9 of the force times a lever arm of ~1 m
    np.testing.assert_allclose(tau_body_about_K, -tau_lumps_about_K, rtol=0, atol=1e-10 * np.linalg.norm(F_body))


def test_potential_derivative_tensor_matches_finite_differences():
    rng = np.random.default_rng(6)
    L, m = _sources(rng)
    p = np.zeros(3)
    T = potential_derivatives(L, m, p, 3)

    def acc(x):
        d = L - x
        return (G * m[:, None] * d / np.linalg.norm(d, axis=1)[:, None] ** 3).sum(0)

    h = 1e-4
    H = np.array([(acc(p + h * e) - acc(p - h * e)) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(T.tensor(2), H, rtol=1e-6, atol=1e-8 * np.abs(H).max())
    np.testing.assert_allclose(T.tensor(1), acc(p), rtol=1e-13)
    assert np.trace(T.tensor(2)) == pytest.approx(0.0, abs=1e-13 * np.abs(H).max())


def test_rotated_coefficients_give_the_same_wrench():
    rng = np.random.default_rng(7)
    L, m = _sources(rng)
    P, w = _cloud(rng)
    J = from_point_cloud(P, w, 4)
    T_K = potential_derivatives(L, m, np.zeros(3), 5)
    R = rotations_about_x([0.9])[0] @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    fK, tK = wrench_by_order(T_K, J.rotated(R).J, 4)
    fB, tB = wrench_by_order(T_K.rotated_to(R.T), J.J, 4)
    np.testing.assert_allclose(fB, fK @ R, rtol=1e-12, atol=1e-25)
    np.testing.assert_allclose(tB, tK @ R, rtol=1e-12, atol=1e-25)


def test_rotations_about_x_match_scipy_rotation():
    # an independent construction (scipy, through a quaternion); R_KB0 composes on the left
    phi = np.linspace(-3.0, 7.0, 41)
    R0 = Rotation.from_rotvec([0.4, -1.2, 0.3]).as_matrix()
    np.testing.assert_allclose(rotations_about_x(phi), Rotation.from_euler("x", phi[:, None]).as_matrix(),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(rotations_about_x(phi, R_KB0=R0),
                               (Rotation.from_matrix(R0) * Rotation.from_euler("x", phi[:, None])).as_matrix(),
                               rtol=0, atol=1e-15)
    # the body x axis is the spin axis: R e_x does not depend on φ
    np.testing.assert_array_equal(rotations_about_x(phi)[:, :, 0], np.tile([1.0, 0.0, 0.0], (phi.size, 1)))


def test_convergence_check_names_the_field():
    L = np.array([[0.1, 0.0, 0.0]])
    assert check_convergence(L, np.zeros(3), 0.05) == pytest.approx(0.5)
    with pytest.raises(ValueError, match=r"^gravity.p_KB_K_m: the multipole series cannot converge"):
        check_convergence(L, np.zeros(3), 0.1)


def test_bad_order_rejected():
    with pytest.raises(ValueError, match="order"):
        inv_r_taylor(np.ones((1, 3)), -1)
    T = potential_derivatives(np.ones((1, 3)), [1.0], np.zeros(3), 3)
    with pytest.raises(ValueError, match="max_order"):
        wrench_by_order(T, np.zeros((5, 5, 5)), 3)
