"""The batched coefficient kernel (eptest_drake.model.field_kernel) against the engine's point-by-point recurrence
(eptest_drake.model.multipole) and against closed forms."""

import dataclasses

import numpy as np
import pytest

from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import default_config
from eptest_drake.model.constants import G
from eptest_drake.model.field_kernel import coefficients_at, inv_r_polynomials, nearest_lump_distance
from eptest_drake.model.inertia import multi_indices
from eptest_drake.model.multipole import inv_r_taylor, potential_derivatives
from eptest_drake.schema.sections import PointMassConfig


@pytest.fixture(scope="module")
def lumps():
    c = default_config().gravity.capsule
    c = dataclasses.replace(c, n_nodes=2000, extra_point_masses=[PointMassConfig(5.0, [0.3, -0.2, 0.4])])
    return capsule_lumps(c)


def test_inv_r_polynomials_match_the_recurrence():
    # a_α(x) = Σ_β K_n[α, β] x^β / r^(2n+1) against the engine's recurrence at random points, every order to 8,
    # and the hand-written closed forms a_(1,0,0) = −x/r³, a_(2,0,0) = (2x² − y² − z²)/(2 r⁵)
    rng = np.random.default_rng(3)
    x = rng.normal(size=(20, 3))
    r = np.linalg.norm(x, axis=1)
    n_max = 8
    a = inv_r_taylor(x, n_max)
    Ks = inv_r_polynomials(n_max)
    for n in range(n_max + 1):
        idx = multi_indices(n)
        mono = np.array([[np.prod(xi ** np.array(b)) for b in idx] for xi in x])
        got = mono @ Ks[n].T / r[:, None] ** (2 * n + 1)
        want = np.array([[a[j][al] for al in idx] for j in range(x.shape[0])])
        scale = 1.0 / r[:, None] ** (n + 1)
        assert np.abs(got - want).max() / scale.max() < 1e-13 * max(1, n)
    K1 = dict(zip(multi_indices(1), Ks[1]))
    assert K1[(1, 0, 0)].tolist() == [-1.0, 0.0, 0.0]
    K2 = dict(zip(multi_indices(2), Ks[2]))
    row = dict(zip(multi_indices(2), K2[(2, 0, 0)]))
    assert (row[(2, 0, 0)], row[(0, 2, 0)], row[(0, 0, 2)]) == (1.0, -0.5, -0.5)


def test_kernel_matches_potential_derivatives_point_by_point(lumps):
    # points spread over the interior, some 6 cm from the wall, grouped in blocks of every size; the error is
    # measured against the sum of magnitudes Σ G m / r^(k+1) (the scale a rounding error of either sum has)
    rng = np.random.default_rng(7)
    P = np.column_stack([rng.uniform(-0.5, 0.5, 30), rng.uniform(-0.5, 0.5, 30), rng.uniform(-1.3, 1.3, 30)])
    P = np.vstack([P, [[0.0, 0.69, 0.0], [0.0, 0.0, 1.44], [0.0, 0.1, -0.5], [0.3, -0.2, 0.3]]])
    order = 6
    refs = [potential_derivatives(lumps.p_KL_K, lumps.mass_kg, p, order).A for p in P]
    for kw in ({}, {"max_block_points": 1}):
        A = coefficients_at(lumps.p_KL_K, lumps.mass_kg, P, order, **kw)
        for j, (p, ref) in enumerate(zip(P, refs)):
            r = np.linalg.norm(lumps.p_KL_K - p, axis=1)
            for k in range(order + 1):
                idx = tuple(np.array(multi_indices(k)).T)
                scale = np.sum(G * lumps.mass_kg / r ** (k + 1))
                assert np.abs(A[j][idx] - ref[idx]).max() < 1e-13 * scale, (kw, j, k)


def test_nearest_lump_distance_and_a_point_on_a_lump(lumps):
    P = np.array([[0.0, 0.1, -0.5], [0.3, -0.2, 0.45], [0.0, 0.0, 1.4]])
    d = nearest_lump_distance(lumps.p_KL_K, P)
    ref = np.linalg.norm(lumps.p_KL_K[None] - P[:, None], axis=2).min(axis=1)
    np.testing.assert_allclose(d, ref, rtol=1e-12)
    with pytest.raises(ValueError, match="coincides with a lump"):
        coefficients_at(lumps.p_KL_K, lumps.mass_kg, [[0.3, -0.2, 0.4]], 3)
