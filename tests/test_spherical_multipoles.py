"""The spherical multipole moments q_lm and Q_lm (eptest_drake.model.spherical_multipoles) against scipy's
spherical harmonics, the closed forms in the Cartesian inertia integrals, a direct sum over point masses, the
addition theorem (the capsule's potential inside it) and a uniform sphere (no moment above l = 0)."""

import numpy as np
import pytest
from scipy.special import sph_harm_y

from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import default_config, pair_proof_masses
from eptest_drake.model.inertia import from_point_cloud
from eptest_drake.model.spherical_multipoles import inner_moments, outer_moments, solid_harmonic_coefficients
from eptest_drake.shapes import sphere

from eptest_drake.app.commands.gravity import QLM_L_MAX, multipoles_qlm

RNG = np.random.default_rng(7)


def _spherical(x):
    r = np.linalg.norm(x, axis=-1)
    return r, np.arccos(x[..., 2] / r), np.arctan2(x[..., 1], x[..., 0])


def test_solid_harmonics_are_the_spherical_harmonics_times_r_to_the_l():
    x = RNG.normal(size=(20, 3))
    r, th, ph = _spherical(x)
    for l in range(7):
        for m in range(-l, l + 1):
            poly = sum(c * x[:, 0] ** a * x[:, 1] ** b * x[:, 2] ** e
                       for (a, b, e), c in solid_harmonic_coefficients(l, m).items())
            assert np.allclose(poly, r ** l * sph_harm_y(l, m, th, ph), rtol=1e-12, atol=1e-12)
            assert all(a + b + e == l for a, b, e in solid_harmonic_coefficients(l, m))


def test_inner_moments_match_the_closed_forms_of_the_cartesian_integrals():
    """q_lm from the inertia integrals: the closed forms of the module's docstring for l ≤ 2, and for every l ≤ 5
    the direct sum Σ m_i r_i^l Y*_lm(θ_i, φ_i) over the same point masses."""
    p = RNG.normal(scale=0.1, size=(50, 3))
    w = RNG.uniform(0.1, 1.0, size=50)
    J = from_point_cloud(p, w, 5).J
    q = inner_moments(J, 5)
    s = np.sqrt
    closed = {(0, 0): J[0, 0, 0] / s(4 * np.pi), (1, 0): s(3 / (4 * np.pi)) * J[0, 0, 1],
              (1, 1): -s(3 / (8 * np.pi)) * (J[1, 0, 0] - 1j * J[0, 1, 0]),
              (2, 0): s(5 / (16 * np.pi)) * (2 * J[0, 0, 2] - J[2, 0, 0] - J[0, 2, 0]),
              (2, 1): -s(15 / (8 * np.pi)) * (J[1, 0, 1] - 1j * J[0, 1, 1]),
              (2, 2): s(15 / (32 * np.pi)) * (J[2, 0, 0] - J[0, 2, 0] - 2j * J[1, 1, 0])}
    for key, v in closed.items():
        assert q[key] == pytest.approx(v, rel=1e-12, abs=1e-15)
        l, m = key
        assert q[(l, -m)] == pytest.approx((-1) ** m * np.conj(v), rel=1e-12, abs=1e-15)
    r, th, ph = _spherical(p)
    for (l, m), v in q.items():
        direct = np.sum(w * r ** l * np.conj(sph_harm_y(l, m, th, ph)))
        assert v == pytest.approx(direct, rel=1e-10, abs=1e-14 * np.sum(w * r ** l))


def test_a_uniform_sphere_has_no_moment_above_the_monopole():
    M, R = 2.0, 0.05
    q = inner_moments(sphere(M, R, 6).J, 6)
    assert q[(0, 0)].real == pytest.approx(M / np.sqrt(4 * np.pi), rel=1e-14)
    assert max(abs(v) for (l, m), v in q.items() if l > 0) < 1e-14 * M * R ** 2


def test_outer_moments_give_the_capsule_potential_inside():
    """U(x) = G Σ 4π/(2l+1) Q_lm r^l Y_lm inside the lumps equals Σ G M_i/|x − x_i|, the error falling with l
    like (|x|/R_min)^(l+1) (addition theorem)."""
    lumps = capsule_lumps(default_config().gravity.capsule)
    x = np.array([0.02, -0.03, 0.05])
    direct = np.sum(lumps.mass_kg / np.linalg.norm(lumps.p_KL_K - x, axis=1))
    Q = outer_moments(lumps.p_KL_K, lumps.mass_kg, 8)
    errs = []
    for L in range(9):
        series = sum(4 * np.pi / (2 * l + 1) * Q[(l, m)] * sum(
            c * x[0] ** a * x[1] ** b * x[2] ** e for (a, b, e), c in solid_harmonic_coefficients(l, m).items())
            for l in range(L + 1) for m in range(-l, l + 1))
        assert abs(series.imag) < 1e-12 * direct
        errs.append(abs(series.real - direct) / direct)
    ratio = np.linalg.norm(x) / np.linalg.norm(lumps.p_KL_K, axis=1).min()
    assert errs[8] < 1e-6 and errs[8] < 5 * ratio ** 9
    assert errs[4] < errs[2] < errs[0]


def test_the_gravity_output_gives_each_proof_mass_and_the_capsule():
    cfg = default_config()
    lumps = capsule_lumps(cfg.gravity.capsule)
    out = multipoles_qlm(cfg, pair_proof_masses(cfg.detector), lumps)
    assert "Condon-Shortley" in out["normalisation"] and out["l_max"] == QLM_L_MAX
    for k in ("A", "B"):
        rows = out["proof_masses_inner"][k]["moments"]
        assert len(rows) == sum(l + 1 for l in range(QLM_L_MAX + 1))
        mass = pair_proof_masses(cfg.detector)[k].mass_kg
        assert rows[0]["re"] == pytest.approx(mass / np.sqrt(4 * np.pi), rel=1e-12)
    Q00 = out["capsule_outer"]["moments"][0]["re"]
    assert Q00 == pytest.approx(np.sum(lumps.mass_kg / np.linalg.norm(lumps.p_KL_K, axis=1)) / np.sqrt(4 * np.pi))
