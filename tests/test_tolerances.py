"""Joint tolerances: SALib's Sobol' indices against closed forms, the allocation against its closed form, the
finite differences on a known quadratic, the gradient-tilt interaction from full falls against the closed form,
and the ``tolerances`` command's JSON and table (docs/tolerances.md quotes these checks)."""

import hashlib
import json
import math

import numpy as np
import pytest

from eptest_drake.analysis.sweeps.cases import apply_overrides
from eptest_drake.analysis.tolerance_falls import (case_overrides, differences, plan, steps, tolerance_base,
                                                   tolerance_task, unit_of)
from eptest_drake.analysis.tolerance_surrogate import (Quadratic, closed_form_sobol, input_variance, joint_limits,
                                                       one_at_a_time_limits, salib_sobol, standard_draws)
from eptest_drake.app.cli import main
from eptest_drake.config import default_config, dump_config, load_config
from eptest_drake.model.constants import EARTH_GM, EARTH_RADIUS
from eptest_drake.model.package import package_mass_properties
from eptest_drake.validation.tolerances import field_value

#: SALib's estimators at N = 2^12 base samples on these problems: measured errors below 0.007 against the closed
#: forms (bootstrap 95 % half-widths 0.03-0.06, a looser statement of the same); 0.03 is a fifth of the smallest
#: product-term share tested (ST_i − S_i ≥ 0.15 here), so a missed product term fails.
SALIB_TOL = 0.03


def _exact_product_indices(a, b, c, s1, s2):
    """y = a x1 + b x2 + c x1 x2, x1 and x2 independent, zero-mean, variances s1², s2²: E[y | x1] = a x1,
    E[y | x2] = b x2 and the product term is orthogonal to both, so V1 = a² s1², V2 = b² s2², V12 = c² s1² s2²,
    V = V1 + V2 + V12; S_i = V_i / V, S_Ti = (V_i + V12) / V."""
    V1, V2, V12 = a * a * s1 * s1, b * b * s2 * s2, c * c * s1 * s1 * s2 * s2
    V = V1 + V2 + V12
    return np.array([V1, V2]) / V, np.array([V1 + V12, V2 + V12]) / V


@pytest.mark.parametrize("kinds, widths", [(("normal", "normal"), (1.0, 0.5)), (("uniform", "uniform"), (1.0, 2.0)),
                                           (("normal", "uniform"), (0.7, 1.3))])
def test_salib_indices_match_the_closed_forms_of_a_product_term(kinds, widths):
    """SALib's first- and total-order indices of y = 2 x1 + x2 + 3 x1 x2 agree with the closed forms (derived in
    :func:`_exact_product_indices`; a uniform on ±w has variance w²/3) within :data:`SALIB_TOL`, and so does the
    surrogate's own closed form (exactly); the product term's share is resolved.  Var δ² of each kind against a
    brute-force sample (4e5 draws, 1 %)."""
    a, b, c = 2.0, 1.0, 3.0
    s = [math.sqrt(w * w / 3.0) if k == "uniform" else w for k, w in zip(kinds, widths)]
    S1, ST = _exact_product_indices(a, b, c, *s)
    surr = Quadratic([a, b], [[0.0, c], [c, 0.0]])
    got = salib_sobol(surr, kinds, widths, n_base=2 ** 12, seed=3)
    assert np.all(np.abs(got["S1"] - S1) < SALIB_TOL) and np.all(np.abs(got["ST"] - ST) < SALIB_TOL), (got, S1, ST)
    assert np.min(ST - S1) > 5 * SALIB_TOL
    cf = closed_form_sobol(surr, kinds, widths)
    assert np.allclose(cf["S1"], S1, rtol=1e-12) and np.allclose(cf["ST"], ST, rtol=1e-12)
    x = standard_draws(kinds, 400_000, 5) * np.asarray(widths)
    for i, (k, w) in enumerate(zip(kinds, widths)):
        v, v2 = input_variance(k, w)
        assert abs(np.var(x[:, i]) / v - 1) < 0.01 and abs(np.var(x[:, i] ** 2) / v2 - 1) < 0.01


def test_allocation_of_a_linear_surrogate_matches_its_closed_form():
    """For Δη = g·δ with normal δ the combined 95 % systematic is 1.96 √(Σ g_i² σ_i²), so the common factor is
    λ* = A / (1.96 √(Σ g_i² σ_i²)); alone, a normal tolerance may have σ = A / (1.96 |g|) and a uniform one
    w = A / (0.95 |g|); a tolerance with no effect alone is unbounded (None).  A pure product term c δ1 δ2 is
    unbounded one at a time but bounded jointly, at λ* = √(A / (|c| σ1 σ2 q)), q the 95 % point of |Z1 Z2| from
    an independent sample of 2e6 (tolerance 1.5 %: the allocation's 2e5 draws)."""
    A = 2.5e-15
    g = np.array([-3.46e-13, 2.0e-9, 0.0])
    w = np.array([1e-3, 1e-6, 1e-6])
    U = standard_draws(["normal", "normal", "uniform"], 200_000, 11)
    surr = Quadratic(g, np.zeros((3, 3)))
    lam = joint_limits(surr, w, U, A)["scale"]
    exact = A / (1.959963984540054 * math.sqrt(np.sum((g[:2] * w[:2]) ** 2)))
    assert abs(lam / exact - 1) < 0.015, (lam, exact)
    oat = one_at_a_time_limits(surr, w, U, A)
    assert abs(oat[0] / (A / (1.959963984540054 * abs(g[0]))) - 1) < 0.015 and oat[2] is None
    Uu = standard_draws(["uniform"], 200_000, 12)
    ou = one_at_a_time_limits(Quadratic([g[1]], [[0.0]]), [1e-6], Uu, A)[0]
    assert abs(ou / (A / (0.95 * abs(g[1]))) - 1) < 0.015
    c = -3.46e-7
    prod = Quadratic([0.0, 0.0], [[0.0, c], [c, 0.0]])
    Z = np.random.default_rng(99).standard_normal((2_000_000, 2))
    q = np.quantile(np.abs(Z[:, 0] * Z[:, 1]), 0.95)
    lam = joint_limits(prod, [1e-3, 1e-6], U[:, :2], A)["scale"]
    assert one_at_a_time_limits(prod, [1e-3, 1e-6], U[:, :2], A) == [None, None]
    assert abs(lam / math.sqrt(A / (abs(c) * 1e-3 * 1e-6 * q)) - 1) < 0.015


def _quadratic_values(cfg, g, H, cubic=None):
    """A known f(δ) = g·δ + ½ δᵀHδ (+ cubic[i] δ_i³) at every fall of :func:`plan`, by label."""
    paths = [p.path for p in cfg.tolerances.parameters]
    out = {}
    for label, deltas in plan(cfg):
        d = np.array([deltas.get(p, 0.0) for p in paths])
        out[label] = 1e-16 + g @ d + 0.5 * d @ H @ d + (0.0 if cubic is None else float(np.sum(cubic * d ** 3)))
    return out


def test_differences_recover_a_known_quadratic_and_flag_a_cubic():
    """On a known quadratic the central and product differences return g and H to rounding; a cubic term on one
    tolerance (large against its linear one) fails that tolerance's ±h/±2h linearity check only.  Every default
    tolerance's case overrides move its field by exactly δ."""
    cfg = tolerance_base(default_config())
    n = len(cfg.tolerances.parameters)
    h = steps(cfg)
    rng = np.random.default_rng(4)
    g = rng.normal(size=n) * 1e-15 / h
    M = rng.normal(size=(n, n)) * 1e-15 / np.outer(h, h)
    H = M + M.T
    d = differences(cfg, _quadratic_values(cfg, g, H))
    assert np.allclose(d["g"], g, rtol=1e-6, atol=0) and np.allclose(d["H"], H, rtol=1e-5, atol=0)
    assert d["linear"].all() and d["measured"].all()
    cubic = np.zeros(n)
    cubic[2] = 10 * abs(g[2]) / h[2] ** 2
    d = differences(cfg, _quadratic_values(cfg, g, H, cubic))
    assert not d["linear"][2] and d["linear"][[i for i in range(n) if i != 2]].all()
    for p, hi in zip(cfg.tolerances.parameters, h):
        moved = apply_overrides(cfg, case_overrides(cfg, {p.path: 0.5 * hi}))
        assert abs(field_value(moved, p.path) - field_value(cfg, p.path) - 0.5 * hi) <= 1e-12 * max(1.0, hi), p.path
        assert field_value(moved, "release.rate_error_rad_s[0]") == field_value(cfg, "release.rate_error_rad_s[0]")
    assert [unit_of(p.path) for p in cfg.tolerances.parameters[:4]] == ["rad/s", "rad/s", "deg", "m"]


def _tilt_mixed_closed_form(cfg) -> float:
    """∂²η_tilt/∂ω_z∂Δx at a horizontal release: η_tilt = −(3k/g) Δx sin θ_v with tan θ_v = L_z / |L_xy| and
    L = I ω (I the package's inertia about its CM in C), so at θ_v = 0, ∂ sin θ_v / ∂ω_z = I_zz / |L_xy|."""
    h = cfg.simulation.altitude_m
    r = EARTH_RADIUS + h
    I = package_mass_properties(cfg.detector).I_SScm_C
    w = np.array([2 * math.pi * cfg.release.spin_rate_hz, *cfg.release.rate_error_rad_s[1:]])
    L = I @ w
    return -3.0 * (EARTH_GM / r ** 3) / (EARTH_GM / r ** 2) * I[2, 2] / math.hypot(L[0], L[1])


_TWO = """
simulation: {include_capsule_gravity: false}
tolerances:
  parameters:
  - {path: "release.rate_error_rad_s[2]", width: 1.0e-3}
  - {path: "detector.A.p_BoBcm_B_m[0]", width: 1.0e-6}
  check_draws: 1
  allocation_draws: 200000
"""
#: The release-tilt interaction of 28 s falls against the closed form: measured 0.02 %; the closed form's own
#: error against the Diagram is up to 1.8 % (docs/budget.md).  (On 10 s falls the estimate's unresolved lines
#: make the interaction 7 times the closed form's, and the falls less the same falls without the gradient 4
#: times: too short a record for this check.)
TILT_TOL = 0.02
#: The 95 % quantile of a product-dominated surrogate from 2e5 draws of the command (configured here; measured
#: scatter 0.6 % at 1σ; with the default 2e4 draws 2 %, one run 3.9 % off) against this test's 2e6: about 4σ.
QUANTILE_TOL = 0.025


def _strict(text):
    def bad(c):
        raise ValueError(f"not strict JSON: {c}")
    return json.loads(text, parse_constant=bad)


_ONE = """
simulation: {include_capsule_gravity: false}
tolerances:
  parameters:
  - {path: "release.rate_error_rad_s[2]", width: 1.0e-3}
  check_draws: 1
"""


def test_tolerances_command_on_the_release_tilt(tmp_path, capsys):
    """``tolerances --json`` on the release tilt alone (six 28 s falls, capsule gravity off, 2 workers; the short
    variant of the two-tolerance test below): strict JSON with the provenance of the written config.yaml; the
    sensitivity passes the ±h/±2h check and is the closed form's, Δx_0 times the mixed derivative written out here,
    within :data:`TILT_TOL` (the nominal axial separation of 1 µm makes it the tilt term's); its joint and
    one-at-a-time limits, equal for one tolerance, meet the allocation on an independent sample; its indices are
    1; the check fall against the surrogate recomputed; then the table, from the store."""
    f = tmp_path / "one.yaml"
    f.write_text(_ONE)
    out = tmp_path / "out"
    assert main(["--json", "-q", "--config", str(f), "--out", str(out), "tolerances", "--workers", "2"]) == 0
    r = _strict(capsys.readouterr().out)
    assert r["provenance"]["config_sha256"] == hashlib.sha256((out / "config.yaml").read_bytes()).hexdigest()
    (t,) = r["tolerances"]
    assert r["interactions"] == [] and t["linear"]
    cfg = load_config(text=_ONE)
    dx0 = cfg.detector.A.p_BoBcm_B_m[0] - cfg.detector.B.p_BoBcm_B_m[0]
    assert abs(t["sensitivity_eta_per_unit"] / (dx0 * _tilt_mixed_closed_form(cfg)) - 1) < TILT_TOL, t
    assert t["joint_limit"] == t["one_at_a_time_limit"]
    assert abs(t["sobol_first"] - 1) < SALIB_TOL and abs(t["sobol_total"] - 1) < SALIB_TOL
    g, H = t["sensitivity_eta_per_unit"], t["second_derivative_eta_per_unit2"]
    z = np.random.default_rng(77).standard_normal(2_000_000) * t["joint_limit"]
    assert abs(np.quantile(np.abs(g * z + 0.5 * H * z * z), 0.95) / r["allocation_eta"] - 1) < QUANTILE_TOL
    (c,) = r["surrogate_check"]["draws"]
    d = c["deltas"][t["path"]]
    assert math.isclose(c["eta_surrogate"], g * d + 0.5 * H * d * d, rel_tol=1e-9)
    assert main(["-q", "--config", str(f), "--out", str(out), "tolerances"]) == 0       # from the store
    table = capsys.readouterr().out
    assert t["path"] in table and f"{g:+.3e}" in table and f"{t['joint_limit']:.3g}" in table


@pytest.mark.slow
def test_tolerances_command_json_on_two_tolerances(tmp_path, capsys):
    """``tolerances --json`` on two tolerances (eleven 28 s falls, capsule gravity off, on 2 workers; slow, its
    short variant the test above): strict JSON
    with the provenance of the written config.yaml, a row per tolerance and the pair; SALib's indices against the
    closed forms of the JSON's own surrogate; the joint and one-at-a-time limits meet the allocation on an
    independent sample; the surrogate's check recomputed; the release tilt × A's axial CM offset interaction
    against the closed form (written out here from the package's inertia) within :data:`TILT_TOL`; then the
    table, from the store."""
    f = tmp_path / "two.yaml"
    f.write_text(_TWO)
    out = tmp_path / "out"
    assert main(["--json", "-q", "--config", str(f), "--out", str(out), "tolerances", "--workers", "2"]) == 0
    r = _strict(capsys.readouterr().out)
    assert r["provenance"]["config_sha256"] == hashlib.sha256((out / "config.yaml").read_bytes()).hexdigest()
    assert _strict((out / "tolerances.json").read_text())["tolerances"] == r["tolerances"]
    rows = r["tolerances"]
    assert [t["path"] for t in rows] == ["release.rate_error_rad_s[2]", "detector.A.p_BoBcm_B_m[0]"]
    for t in rows:
        assert {"path", "sensitivity_eta_per_unit", "sobol_first", "sobol_total", "joint_limit",
                "one_at_a_time_limit"} <= set(t)
    (x,) = r["interactions"]
    assert x["paths"] == [t["path"] for t in rows]
    g = np.array([t["sensitivity_eta_per_unit"] for t in rows])
    H = np.diag([t["second_derivative_eta_per_unit2"] for t in rows])
    H[0, 1] = H[1, 0] = x["coefficient"]
    w = np.array([t["width"] for t in rows])
    # the closed forms of the variance decomposition, written out for two normal tolerances
    V1, V2 = (g ** 2 * w ** 2 + 0.25 * np.diag(H) ** 2 * 2 * w ** 4)
    V12 = x["coefficient"] ** 2 * w[0] ** 2 * w[1] ** 2
    V = V1 + V2 + V12
    assert abs(rows[0]["sobol_first"] - V1 / V) < SALIB_TOL and abs(rows[1]["sobol_total"] - (V2 + V12) / V) < SALIB_TOL
    A = r["allocation_eta"]
    Z = np.random.default_rng(1234).standard_normal((2_000_000, 2))
    surr = Quadratic(g, H)
    lim = np.array([t["joint_limit"] for t in rows])
    assert abs(np.quantile(np.abs(surr(Z * lim)), 0.95) / A - 1) < QUANTILE_TOL
    for i, t in enumerate(rows):
        dz = np.zeros_like(Z)
        dz[:, i] = Z[:, i] * t["one_at_a_time_limit"]
        assert abs(np.quantile(np.abs(surr(dz)), 0.95) / A - 1) < QUANTILE_TOL
    (c,) = r["surrogate_check"]["draws"]
    dd = np.array([c["deltas"][p] for p in (t["path"] for t in rows)])
    assert math.isclose(c["eta_surrogate"], float(surr(dd[None])[0]), rel_tol=1e-9)
    exact = _tilt_mixed_closed_form(load_config(text=_TWO))
    assert abs(x["tilt_closed_form_coefficient"] / exact - 1) < 1e-3
    assert abs(x["coefficient"] / exact - 1) < TILT_TOL, (x["coefficient"], exact)
    assert r["gradient_tilt"]["paths"] == x["paths"] and abs(r["gradient_tilt"]["ratio"] - 1) < TILT_TOL
    assert main(["-q", "--config", str(f), "--out", str(out), "tolerances"]) == 0       # from the store
    table = capsys.readouterr().out
    for t in rows:
        assert t["path"] in table and f"{t['sensitivity_eta_per_unit']:+.3e}" in table
    assert f"{x['coefficient']:+.3e}" in table and f"ratio {r['gradient_tilt']['ratio']:.4f}" in table
    sc = r["surrogate_check"]
    assert f"largest error {sc['max_abs_error_eta']:.2g}" in table
    assert ("warning: the surrogate misses" in table) == (sc["max_abs_error_eta"] > 0.1 * A)


def test_tolerances_bad_input_is_one_line(cli_errors):
    """A tolerance on a list field, a step that leaves the valid configuration (C's I_x beyond I_y + I_z), a
    record too short to tell λ from f_s: one ``error:`` line each, exit 2."""
    (e,) = cli_errors("tolerances: {parameters: [{path: release.rate_error_rad_s, width: 1.0}]}", "tolerances")
    assert e.startswith("error: tolerances.parameters[0].path:")
    (e,) = cli_errors("tolerances: {parameters: [{path: 'detector.C.inertia_kg_m2[0]', kind: uniform, width: 1.0}]}",
                      "tolerances")
    assert e.startswith("error: tolerances.parameters[0].step:")
    (e,) = cli_errors("tolerances: {duration_s: 5.0}", "tolerances")
    assert e.startswith("error: tolerances.duration_s:")


@pytest.mark.slow
def test_sensitivities_and_tilt_interaction_from_28s_falls():
    """28 s falls (capsule gravity off) of the rate error's vertical component, A's and B's axial CM offsets and
    the spin phase: the ω_z and φ sensitivities pass the ±h/±2h check and agree with the closed form's (it is
    the whole of them: the nominal Δx = 1 µm), the gradient-tilt interactions ω_z × A_x and φ × A_x with theirs
    within 1 %, ω_z × B_x within 5 %; the symmetric four-point stencil at 2h gives ω_z × A_x to 1 %, at h to 2 %."""
    cfg = load_config(text="""
simulation: {include_capsule_gravity: false}
tolerances:
  parameters:
  - {path: "release.rate_error_rad_s[2]", width: 1.0e-3}
  - {path: "detector.A.p_BoBcm_B_m[0]", width: 1.0e-6}
  - {path: "detector.B.p_BoBcm_B_m[0]", width: 1.0e-6}
  - {path: "release.spin_phase_deg", width: 1.0}
""")
    base = tolerance_base(cfg)
    text = dump_config(base)

    def fall(d):
        return tolerance_task({"config_yaml": text, "overrides": case_overrides(base, d), "seed": 0})["result"]

    res = {lab: fall(d) for lab, d in plan(base)}
    d = differences(base, {k: v["eta_estimate"] for k, v in res.items()})
    dt = differences(base, {k: v["eta_tilt_closed_form"] for k, v in res.items()})
    assert d["linear"][[0, 3]].all(), d["linearity_rel"]
    for i in (0, 3):
        assert abs(d["g"][i] / dt["g"][i] - 1) < 0.01, (i, d["g"], dt["g"])
    # ω_z × B_x: the one-sided product difference steps B_x through Δx = 0, where the estimate has a kink of a
    # few 1e-17 (both axial offsets fail the ±h/±2h check there): measured 3.7 % from the closed form
    for (i, j), tol in (((0, 1), 0.01), ((0, 2), 0.05), ((1, 3), 0.01)):
        assert abs(d["H"][i, j] / dt["H"][i, j] - 1) < tol, (i, j, d["H"][i, j], dt["H"][i, j])
    assert abs(dt["H"][0, 1] / _tilt_mixed_closed_form(cfg) - 1) < 1e-3
    h = steps(base)
    p0, p1 = (p.path for p in base.tolerances.parameters[:2])
    four = []
    for k in (1, 2):
        v = {(a, b): fall({p0: a * k * h[0], p1: b * k * h[1]})["eta_estimate"] for a in (1, -1) for b in (1, -1)}
        four.append((v[1, 1] - v[1, -1] - v[-1, 1] + v[-1, -1]) / (4 * k * k * h[0] * h[1]))
    # (the stencil at h steps A_x through Δx = 0 too: measured 1.5 % from the one at 2h)
    assert abs(four[1] / d["H"][0, 1] - 1) < 0.01 and abs(four[0] / four[1] - 1) < 0.02, (four, d["H"][0, 1])


def test_docs_page_lists_the_default_tolerances():
    """docs/tolerances.md's table of defaults is the schema's: every default path (the CM and release-position
    components as one row each), its unit, kind and width."""
    from pathlib import Path

    page = (Path(__file__).resolve().parent.parent / "docs" / "tolerances.md").read_text(encoding="utf-8")
    rows = {ln.split("|")[1].strip().strip("`").split("`")[0]: [c.strip() for c in ln.split("|")[2:5]]
            for ln in page.splitlines() if ln.startswith("| `")}
    for p in default_config().tolerances.parameters:
        key = p.path if p.path in rows else p.path.rsplit("[", 1)[0] + "[0]"
        assert key in rows, p.path
        unit, kind, width = rows[key]
        assert unit == unit_of(p.path) and kind == p.kind and float(width) == p.width, (p.path, rows[key])
    cfg = default_config()
    assert cfg.tolerances.allocation_eta == 0.5 * cfg.budget.eta_goal and "by default half the goal" in page


#: The default run's paragraph on docs/tolerances.md: its numbers against a rerun.  The falls' numbers are
#: deterministic (printed to three or four digits); the common factor, the limits and the check error come through
#: the surrogate's 2e5 draws (0.6 % scatter at 1σ): 3 % covers both.
DEFAULT_RUN_TOL = 0.03
_NUMBER = r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?"


def default_run_paragraph(r: dict) -> str:
    """The paragraph docs/tolerances.md quotes from ``eptest-drake tolerances`` on the default configuration."""
    by = {t["path"]: t for t in r["tolerances"]}
    gt = r["gradient_tilt"]
    top = sorted(r["tolerances"], key=lambda t: -(t["sobol_total"] or 0.0))[:3]
    ax = by["detector.A.p_BoBcm_B_m[0]"]
    alone = ("unbounded" if ax["one_at_a_time_limit"] is None else f"{ax['one_at_a_time_limit']:.2g} m")
    sc = r["surrogate_check"]
    return (f"On the default configuration ({r['n_falls']} falls of {r['duration_s']:g} s) the nominal estimate is "
            f"{r['nominal_eta']:.3g}.  The interaction the release-tilt closed form predicts largest, "
            f"`{gt['paths'][0]}` × `{gt['paths'][1]}`, is {gt['coefficient']:.4g} {gt['unit']} from the falls "
            f"against {gt['closed_form']:.4g} from the closed form (ratio {gt['ratio']:.4f}).  The largest total "
            f"Sobol' indices: " + ", ".join(f"`{t['path']}` {t['sobol_total']:.3f} (first order "
                                           f"{t['sobol_first']:.3f})" for t in top)
            + f".  The common factor on every width is {r['joint']['scale']:.3g}; A's axial CM offset may then "
            f"have σ = {ax['joint_limit']:.2g} m, and alone {alone}.  The surrogate's largest error at "
            f"{len(sc['draws'])} joint draws at the joint limits is {sc['max_abs_error_eta']:.2g} (its linear part "
            f"alone {sc['max_abs_error_linear_only_eta']:.2g}), against the allocation {r['allocation_eta']:g}.")


@pytest.mark.slow
def test_docs_quote_the_default_run(tmp_path):
    """``eptest-drake tolerances`` on the default configuration (131 falls of 28 s, tens of minutes on 2 cores):
    the paragraph docs/tolerances.md quotes, each number within :data:`DEFAULT_RUN_TOL` of this run's."""
    import re
    from pathlib import Path

    from eptest_drake.app.commands.tolerances import compute

    r = compute(default_config(), workers=2, progress=None, store=tmp_path)
    page = " ".join((Path(__file__).resolve().parent.parent / "docs" / "tolerances.md").read_text().split())
    new = default_run_paragraph(r)
    start = page.index(new.split(" (", 1)[0])
    old = page[start:start + len(new) + 40]
    a = [float(x) for x in re.findall(_NUMBER, re.sub(r"`[^`]*`", "", old))][:len(re.findall(_NUMBER, new))]
    b = [float(x) for x in re.findall(_NUMBER, re.sub(r"`[^`]*`", "", new))]
    assert len(a) == len(b) and all(math.isclose(x, y, rel_tol=DEFAULT_RUN_TOL) for x, y in zip(a, b)), (old, new)
