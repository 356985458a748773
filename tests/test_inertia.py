"""Inertia integrals: exact rotation/translation against transformed point clouds, algebra, properties."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from eptest_drake.model.inertia import InertiaIntegrals, from_point_cloud, multi_indices


@pytest.fixture
def cloud():
    rng = np.random.default_rng(11)
    return rng.normal(size=(40, 3)) * 0.1, rng.random(40)


def test_multi_indices_count_and_order():
    for k in range(9):
        mi = multi_indices(k)
        assert len(mi) == (k + 1) * (k + 2) // 2 and all(sum(a) == k for a in mi)
        assert len(set(mi)) == len(mi)


def test_point_cloud_integrals_are_the_sums(cloud):
    P, m = cloud
    J = from_point_cloud(P, m, 4)
    assert J.J[1, 2, 1] == pytest.approx(np.sum(m * P[:, 0] * P[:, 1] ** 2 * P[:, 2]), rel=1e-13)
    assert J.mass == pytest.approx(m.sum())
    np.testing.assert_allclose(J.com, (m[:, None] * P).sum(0) / m.sum(), rtol=1e-13)
    assert J.J[3, 1, 1] == 0.0  # above the order: not held


@pytest.mark.parametrize("order", [2, 4, 8])
def test_rotation_is_exact(cloud, order):
    P, m = cloud
    R = Rotation.from_euler("zyx", [0.3, -1.1, 2.0]).as_matrix()
    a = from_point_cloud(P, m, order).rotated(R).J
    b = from_point_cloud(P @ R.T, m, order).J
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-14 * np.abs(b).max())


@pytest.mark.parametrize("order", [2, 4, 8])
def test_translation_is_exact(cloud, order):
    P, m = cloud
    t = np.array([0.05, -0.02, 0.11])
    a = from_point_cloud(P, m, order).translated(t).J
    b = from_point_cloud(P + t, m, order).J
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-14 * np.abs(b).max())


def test_inertia_tensor_parallel_axis_and_trace_invariance(cloud):
    P, m = cloud
    J = from_point_cloud(P, m, 2)
    Jc = J.translated(-J.com)
    d = J.com
    np.testing.assert_allclose(J.inertia_tensor, Jc.inertia_tensor + m.sum() * (d @ d * np.eye(3) - np.outer(d, d)),
                               rtol=1e-12)
    R = Rotation.from_euler("xyz", [1, 2, 3]).as_matrix()
    assert np.trace(J.rotated(R).second_moments) == pytest.approx(np.trace(J.second_moments), rel=1e-13)
    np.testing.assert_allclose(J.rotated(R).inertia_tensor, R @ J.inertia_tensor @ R.T, rtol=1e-12, atol=1e-15)


def test_addition_is_the_union_of_bodies(cloud):
    P, m = cloud
    a = from_point_cloud(P[:20], m[:20], 5) + from_point_cloud(P[20:], m[20:], 5)
    np.testing.assert_allclose(a.J, from_point_cloud(P, m, 5).J, rtol=1e-13, atol=1e-18)
    assert (a - from_point_cloud(P[20:], m[20:], 5)).mass == pytest.approx(m[:20].sum())


def test_of_order_and_truncation(cloud):
    P, m = cloud
    J = from_point_cloud(P, m, 4)
    J2 = J.of_order(2)
    assert J2.mass == 0.0 and J2.J[1, 1, 0] == J.J[1, 1, 0] and J2.J[3, 0, 0] == 0.0
    assert J.truncated(2).order == 2
    with pytest.raises(ValueError, match="order"):
        J.tensor(5)
    with pytest.raises(ValueError, match="InertiaIntegrals.J"):
        InertiaIntegrals(np.zeros((2, 3, 3)))
    with pytest.raises(ValueError, match="order"):
        from_point_cloud(P, m, -1)
