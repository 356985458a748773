"""Compensation masses: bounded least squares on the pair's f_s differential, against closed-form and brute
optima, and the bounds."""

import dataclasses

import numpy as np
import pytest
from scipy.optimize import minimize

from eptest_drake.capsule import capsule_lumps
from eptest_drake.capsule.compensation import compensate, solve_masses, unit_responses
from eptest_drake.config import default_config
from eptest_drake.capsule.interior_map import map_bodies, pair_p1
from eptest_drake.model.p1_field import p1_at
from eptest_drake.schema.sections import CompensationCandidateConfig as Cand


def _cfg(cands, n_nodes=2000):
    c = default_config()
    g = c.gravity
    g = dataclasses.replace(g, capsule=dataclasses.replace(g.capsule, n_nodes=n_nodes),
                            compensation=dataclasses.replace(g.compensation, candidates=cands,
                                                             allow_negative_masses=True))
    return dataclasses.replace(c, gravity=g)


def test_one_point_mass_cancels_a_point_exactly_and_bounds_hold():
    # a single complex target and two real masses (two equations, two unknowns): an exact cancellation when
    # the bounds allow it, and the bounds respected when they do not
    U = np.array([[1.0 + 2.0j, -0.5 + 1.0j]])
    C0 = np.array([3.0 - 1.0j])
    m = solve_masses(C0, U, [-10, -10], [10, 10])
    assert abs(C0[0] + U[0] @ m) < 1e-12 * abs(C0[0])
    exact = np.linalg.solve(np.array([[1.0, -0.5], [2.0, 1.0]]), -np.array([3.0, -1.0]))
    np.testing.assert_allclose(m, exact, rtol=1e-10)
    m2 = solve_masses(C0, U, [0, 0], [0.5, 10])
    assert np.all(m2 >= -1e-12) and m2[0] <= 0.5 + 1e-12


def test_solution_is_the_bounded_least_squares_optimum():
    # the capsule's own field along a vertical segment, two rings and a point mass as candidates: the masses
    # match a direct bounded minimisation of Σ|C|² (scipy L-BFGS-B) and lower the path's rms
    cands = [Cand(kind="ring", z_m=1.2, radius_m=0.7, n_lumps=120, mass_min_kg=-5, mass_max_kg=5),
             Cand(kind="ring", z_m=-1.2, radius_m=0.7, n_lumps=120, mass_min_kg=0, mass_max_kg=5),
             Cand(kind="point", p_KM_K_m=[0.0, -0.6, 0.0], mass_min_kg=0, mass_max_kg=2)]
    cfg = _cfg(cands)
    lumps = capsule_lumps(cfg.gravity.capsule)
    W = {k: v[0] for k, v in map_bodies(cfg).items()}
    P = np.column_stack([np.zeros(40), np.full(40, 0.1), np.linspace(-0.9, 0.9, 40)])
    C0 = pair_p1(p1_at(lumps.p_KL_K, lumps.mass_kg, P, W, 4))
    r = compensate(cfg, C0, P, W)
    m = np.array(r["masses_kg"])
    U = r["U"]
    s = np.abs(C0).max()

    def f(x):
        return float(np.sum(np.abs(C0 + U @ x) ** 2)) / s ** 2

    ref = minimize(f, np.zeros(3), method="L-BFGS-B", bounds=[(-5, 5), (0, 5), (0, 2)],
                   options={"ftol": 1e-15, "gtol": 1e-14})
    assert f(m) <= ref.fun * (1 + 1e-6) + 1e-14
    assert r["after"]["rms_g"] < r["before"]["rms_g"]
    # a candidate's response is the engine's differential with that mass alone in the capsule
    one = unit_responses(cands[2:], P[:3], W, 4)[:, 0]
    ref1 = pair_p1(p1_at(np.array([[0.0, -0.6, 0.0]]), np.ones(1), P[:3], W, 4))
    np.testing.assert_allclose(one, ref1, rtol=1e-12)
    assert r["after"]["max_g"] == pytest.approx(np.abs(C0 + U @ m).max(), rel=1e-12, abs=0)
