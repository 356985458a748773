"""Linearisation and modal analysis of the detector plant, against closed forms, finite differences, an
independent rigid-pivot model, the paper's numbers and a nonlinear simulation."""

import copy
import json
import re
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from eptest_drake.analysis.linearize import drake_jacobian, finite_difference_jacobian, linearize_detector, tangent_map
from eptest_drake.analysis.modes import (
    GEOMETRY_FAMILIES,
    fit_pivot_offset,
    modes_at_rest,
    modes_at_spin,
    pivot_geometry,
    torsion_frequencies,
    torsion_pair,
)
from eptest_drake.config import default_config
from eptest_drake.systems import build_detector_plant, release_state, steady_spin_state

TWO_PI = 2 * np.pi
WS = TWO_PI * 0.3


@pytest.fixture(scope="module")
def cfg():
    return default_config()


def _no_cm_offsets(det):
    d = copy.deepcopy(det)
    for n in "ABC":
        getattr(d, n).p_BoBcm_B_m = [0.0, 0.0, 0.0]
    return d


@pytest.fixture(scope="module")
def pivot_at_cm(cfg):
    return pivot_geometry(_no_cm_offsets(cfg.detector), (0, 0, 0), (0, 0, 0))


def _rest_modes(det, **kw):
    dp = build_detector_plant(det, **kw)
    lin = linearize_detector(dp, steady_spin_state(dp, 0.0))
    return dp, lin, modes_at_rest(lin)


# ---------------------------------------------------------------------------------------------- closed forms
def test_pivot_through_cm_torsion_closed_forms(pivot_at_cm):
    """Springs on the x axis through the CM: torsion decouples; f_diff = √(k/I_A)/2π,
    f_common = √(k (1/I_A + 2/I_Cx))/2π (A and B identical)."""
    d = pivot_at_cm
    k = d.suspension_A.torsion_stiffness_Nm_per_rad[0]
    IA, ICx = d.A.inertia_kg_m2[0], d.C.inertia_kg_m2[0]
    _, _, modes = _rest_modes(d)
    pair = torsion_pair(modes)
    assert pair["differential torsion"] == pytest.approx(np.sqrt(k / IA) / TWO_PI, rel=1e-9)
    assert pair["common torsion"] == pytest.approx(np.sqrt(k * (1 / IA + 2 / ICx)) / TWO_PI, rel=1e-9)


def test_pivot_through_cm_mode_shapes(pivot_at_cm):
    """Differential torsion: θ_A = −θ_B relative to C, C still; common: θ_A = θ_B, C counter-rotates with
    I_Cx θ_C = −2 I_A θ_A (angular momentum about x stays zero)."""
    _, lin, modes = _rest_modes(pivot_at_cm)
    idx = {n: i for i, n in enumerate(lin.names)}
    diff = next(m for m in modes if m.label == "differential torsion").shape
    com = next(m for m in modes if m.label == "common torsion").shape
    assert diff[idx["A.theta_x"]] == pytest.approx(-diff[idx["B.theta_x"]], rel=1e-9)
    assert abs(diff[idx["C.theta_x"]]) < 1e-9 * abs(diff[idx["A.theta_x"]])
    assert com[idx["A.theta_x"]] == pytest.approx(com[idx["B.theta_x"]], rel=1e-9)
    IA, ICx = pivot_at_cm.A.inertia_kg_m2[0], pivot_at_cm.C.inertia_kg_m2[0]
    # Relative coordinates: θ_rel = θ_A − θ_C; absolute θ_A = θ_rel + θ_C.
    th_rel, th_C = com[idx["A.theta_x"]], com[idx["C.theta_x"]]
    assert ICx * th_C + 2 * IA * (th_rel + th_C) == pytest.approx(0.0, abs=1e-9 * abs(th_rel))


def test_lone_spring_mass_pair_all_six_modes(pivot_at_cm):
    """C + A alone, springs symmetric about the CM: every relative DOF decouples; translations √(K/μ)/2π with
    K = 2 k_i (two springs) and μ = m_A m_C/(m_A + m_C); rotations √(K_i (1/I_Ai + 1/I_Ci))/2π with
    K_x = kθx, K_y = kθy + 2 k_z s², K_z = kθz + 2 k_y s² (s: half the spring separation)."""
    d = pivot_at_cm
    dp, lin, modes = _rest_modes(d, proof_masses=("A",))
    s = d.suspension_A
    k = np.asarray(s.spring_stiffness_N_per_m)
    kt = np.asarray(s.torsion_stiffness_Nm_per_rad)
    half = abs(s.attachment_points_m[1][0] - s.attachment_points_m[0][0]) / 2
    mu = d.A.mass_kg * d.C.mass_kg / (d.A.mass_kg + d.C.mass_kg)
    IA, IC = np.asarray(d.A.inertia_kg_m2), np.asarray(d.C.inertia_kg_m2)
    Krot = kt + np.array([0.0, 2 * k[2] * half ** 2, 2 * k[1] * half ** 2])
    expected = sorted(list(np.sqrt(2 * k / mu) / TWO_PI) + list(np.sqrt(Krot * (1 / IA + 1 / IC)) / TWO_PI))
    got = sorted(m.frequency_hz for m in modes if m.kind == "elastic")
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    assert sum(m.kind == "rigid-body" for m in modes) == 6
    assert {m.label for m in modes if m.kind == "elastic"} == {
        "A torsion", "A rocking about y", "A rocking about z", "A axial translation", "A lateral translation y",
        "A lateral translation z"}


def _pin_model(det, dA, dB):
    """Independent reference: proof masses pinned to C on lines parallel to x through (0, 0, d_P) (infinitely
    stiff springs), small planar motion (y, z, rotation about x) of C, A, B; Lagrangian in (u_y, u_z, θ_C, θ_A,
    θ_B).  Returns the two nonzero frequencies [Hz]."""
    M, J = det.C.mass_kg, det.C.inertia_kg_m2[0]
    k = det.suspension_A.torsion_stiffness_Nm_per_rad[0]
    Mm = np.zeros((5, 5))
    Mm[0, 0] = Mm[1, 1] = M
    Mm[2, 2] = J
    for i, (b, d) in enumerate(((det.A, dA), (det.B, dB))):
        T = np.zeros((2, 5))
        T[:, :2] = np.eye(2)
        c = np.array([-d, 0.0])          # x̂ × (d ẑ) = −d ŷ
        T[:, 2] += c                     # u_P = u_C + (θ_C − θ_P) x̂ × q_P
        T[:, 3 + i] -= c
        Mm += b.mass_kg * T.T @ T
        Mm[3 + i, 3 + i] += b.inertia_kg_m2[0]
    K = np.zeros((5, 5))
    for i in (3, 4):
        K[i, i] += k
        K[2, 2] += k
        K[i, 2] -= k
        K[2, i] -= k
    w2 = sla.eigh(K, Mm, eigvals_only=True)
    return np.sqrt(np.clip(w2[-2:], 0, None)) / TWO_PI


@pytest.mark.parametrize("signB", [1.0, -1.0])
def test_offset_pivot_matches_rigid_pin_model(cfg, signB):
    """With the translational springs made 1e5 times stiffer, the Drake torsion frequencies for a pivot offset
    d = 0.06 m converge on the independent rigid-pin model (same side and opposite sides); same side, the
    differential mode is exactly √(kθ/(I + m d²))/2π."""
    d = 0.06
    det = pivot_geometry(_no_cm_offsets(cfg.detector), (0, 0, d), (0, 0, signB * d))
    for p in "AB":
        s = getattr(det, f"suspension_{p}")
        s.spring_stiffness_N_per_m = [1e5 * v for v in s.spring_stiffness_N_per_m]
    f = np.array(torsion_frequencies(det))
    ref = _pin_model(det, d, signB * d)
    np.testing.assert_allclose(f, ref, rtol=1e-7)          # reached: 2e-9 (finite-stiffness residual ∝ 1/k)
    if signB > 0:
        k, I, m = det.suspension_A.torsion_stiffness_Nm_per_rad[0], det.A.inertia_kg_m2[0], det.A.mass_kg
        assert f[0] == pytest.approx(np.sqrt(k / (I + m * d * d)) / TWO_PI, rel=1e-6)


def test_paper_frequencies_default(cfg):
    """Paper "Numerical cases": 2.999 Hz differential torsion, 3.486 Hz common torsion; within 0.1 %."""
    f_diff, f_com = torsion_frequencies(cfg.detector)
    assert f_diff == pytest.approx(2.999, rel=1e-3)
    assert f_com == pytest.approx(3.486, rel=1e-3)
    assert f_diff < f_com


def test_default_geometry_is_the_best_family(cfg):
    """The same-side pivot family fits the paper's pair best; the pivot through the CM misses by > 1 %."""
    through = torsion_frequencies(pivot_geometry(cfg.detector, (0, 0, 0), (0, 0, 0)))
    assert through[0] / 2.999 - 1 > 0.01 and through[1] / 3.486 - 1 > 0.01
    best = {fam: fit_pivot_offset(cfg.detector, fam)["max_rel_error"] for fam in GEOMETRY_FAMILIES}
    assert best["same-side"] < 5e-4
    # "same-side-along-y" is the same geometry turned 90° about x (C and the springs are axisymmetric enough
    # that only the optimiser tolerance separates them).
    assert all(best["same-side"] <= v * (1 + 1e-3) for v in best.values())
    assert best["same-side-along-y"] == pytest.approx(best["same-side"], rel=1e-3)


# ---------------------------------------------------------------------------------------------- rest
def test_six_rigid_body_modes_at_rest(cfg):
    _, lin, modes = _rest_modes(cfg.detector)
    rigid = [m for m in modes if m.kind == "rigid-body"]
    assert len(rigid) == 6 and all(m.frequency_hz == 0.0 for m in rigid)
    assert sorted(m.label for m in rigid) == ["rigid-body rotation"] * 3 + ["rigid-body translation"] * 3
    assert min(m.frequency_hz for m in modes if m.kind == "elastic") > 1.0
    # The first-order matrix gives the same spectrum (12 eigenvalues at 0, ±iω for the 12 elastic modes).
    ev = np.linalg.eigvals(lin.A)
    f_first = np.sort(np.abs(ev.imag[ev.imag > 1e-3])) / TWO_PI
    np.testing.assert_allclose(f_first, sorted(m.frequency_hz for m in modes if m.kind == "elastic"), rtol=1e-9)
    assert np.sum(np.abs(ev) < 1e-4) == 12


def test_quaternion_proof_mass_joints_give_the_same_modes(cfg):
    """A and B on QuaternionFloatingJoints instead of RpyFloatingJoints: same frequencies (tests the
    quaternion tangent map on C-parented joints)."""
    _, _, m1 = _rest_modes(cfg.detector)
    _, _, m2 = _rest_modes(cfg.detector, proof_mass_joint="quaternion")
    np.testing.assert_allclose([m.frequency_hz for m in m1], [m.frequency_hz for m in m2], rtol=1e-9, atol=1e-9)


def test_labels_follow_the_shapes(cfg):
    """Make B's torsion spring 4× stiffer: the two torsion modes localise; the lower is A's, the upper B's."""
    det = copy.deepcopy(cfg.detector)
    det.suspension_B.torsion_stiffness_Nm_per_rad = [4 * 61.68, 1000.0, 1000.0]
    _, _, modes = _rest_modes(det)
    tors = [m for m in modes if m.label.endswith("torsion")]
    assert [m.label for m in tors] == ["A torsion", "B torsion"]
    assert tors[0].frequency_hz < tors[1].frequency_hz


# ---------------------------------------------------------------------------------------------- spin
@pytest.fixture(scope="module")
def spin_lin(cfg):
    dp = build_detector_plant(cfg.detector)
    return dp, linearize_detector(dp, release_state(dp, cfg.release, steady=True))


def test_autodiff_matches_finite_differences(cfg):
    """Drake's AutoDiff ∂ẋ/∂x at the release state (spin + rate error, not an equilibrium) against central
    differences of EvalTimeDerivatives."""
    dp = build_detector_plant(cfg.detector)
    x = release_state(dp, cfg.release)
    ctx = dp.plant.CreateDefaultContext()
    dp.plant.SetPositionsAndVelocities(ctx, x)
    J = drake_jacobian(dp.plant, ctx)
    Jfd = finite_difference_jacobian(dp.plant, x, rel_step=1e-5)
    scale = np.maximum(1.0, np.abs(J).max(axis=1, keepdims=True))
    assert np.max(np.abs(J - Jfd) / scale) < 1e-9          # reached: 3e-12


def test_diagram_linearisation_equals_plant(cfg):
    """The plant inside a Diagram (builder given to the builder): the Diagram's Jacobian is the plant's."""
    from pydrake.systems.framework import DiagramBuilder

    b = DiagramBuilder()
    dp = build_detector_plant(cfg.detector, b)
    diagram = b.Build()
    x = release_state(dp, cfg.release)
    ld = linearize_detector(dp, x, system=diagram)
    lp = linearize_detector(dp, x)
    np.testing.assert_array_equal(ld.A_x, lp.A_x)


def test_no_growing_mode_at_spin(spin_lin):
    """No eigenvalue of the spinning-frame linearisation has a positive real part.  The rigid translations seen
    from the spinning frame form 2×2 Jordan blocks at ±i ω_s, whose eigenvalues round-off splits by
    ~√(ε‖A‖)·… ≈ 1e-7 rad/s, so the bound is 1e-6 rad/s (ω_s = 1.9 rad/s, spectral radius 314 rad/s)."""
    _, lin = spin_lin
    ev = np.linalg.eigvals(lin.A_body)
    assert ev.real.max() < 1e-6
    # Hamiltonian (conservative gyroscopic) structure: the spectrum is symmetric under λ → −λ.
    elastic = np.sort(np.abs(ev.imag[np.abs(ev.imag) > 2.0]))
    np.testing.assert_allclose(elastic[0::2], elastic[1::2], rtol=1e-9)


def test_spinning_frame_jacobian_is_phase_invariant(cfg):
    """The basis of the constant spinning-frame Jacobian: at spin phase φ the minimal-coordinate Jacobian is
    D(φ) A(0) D(φ)⁻¹ with D rotating C's W-expressed blocks about Wx, so A_body has the same spectrum."""
    from eptest_drake.analysis.linearize import _rotation_generators

    dp = build_detector_plant(_no_cm_offsets(cfg.detector))
    phi = 0.7
    l0 = linearize_detector(dp, steady_spin_state(dp, WS))
    l1 = linearize_detector(dp, steady_spin_state(dp, WS, spin_phase_rad=phi))
    GW, _ = _rotation_generators(dp, np.array([1.0, 0.0, 0.0]))
    D = sla.expm(phi * GW)
    np.testing.assert_allclose(l1.A, D @ l0.A @ np.linalg.inv(D), atol=1e-9 * np.abs(l0.A).max())


def test_gyroscopic_splitting_and_labels_at_spin(spin_lin, cfg):
    _, lin = spin_lin
    spin = modes_at_spin(lin, "body")
    _, _, rest = _rest_modes(cfg.detector)
    rest_rock = sorted(m.frequency_hz for m in rest if m.label.startswith("differential rocking"))
    spin_rock = sorted(m.frequency_hz for m in spin if m.label.startswith("differential rocking"))
    # Two nearly degenerate rocking modes with gyroscopic coupling g: the split grows to ≈ √(Δ² + g²) > Δ.
    assert spin_rock[1] - spin_rock[0] > rest_rock[1] - rest_rock[0]
    labels = [m.label for m in spin]
    assert labels.count("rigid-body precession") == 1 and "rigid-body spin" in labels
    assert sum(m.kind == "elastic" for m in spin) == 12


def _mode_rate_by_simulation(dp, lin, label, duration_s=1.5, eps=1e-6):
    """Excite the spinning-frame mode ``label`` (real part of its eigenvector) on top of the steady spin, simulate
    the nonlinear plant, express the deviation in spinning-frame minimal coordinates and measure the phase rate
    of its projection on the mode's left eigenvector.  Returns (measured, predicted) [rad/s]."""
    from pydrake.systems.analysis import Simulator

    from eptest_drake.analysis.linearize import _rotation_generators

    A = lin.A_body
    w, V = sla.eig(A)
    m = next(m for m in modes_at_spin(lin, "body") if m.label == label)
    j = int(np.argmin(np.abs(w - m.eigenvalue)))
    v = V[:, j]
    wl, U = sla.eig(A.T.conj())
    u = U[:, int(np.argmin(np.abs(wl - np.conj(w[j]))))]
    x0 = lin.x0
    T, _, _ = tangent_map(dp, x0)
    sim = Simulator(dp.plant)
    ctx = sim.get_mutable_context()
    dp.plant.SetPositionsAndVelocities(ctx, x0 + T @ (eps * np.real(v / np.abs(v).max())))
    integ = sim.get_mutable_integrator()
    integ.set_target_accuracy(1e-11)
    sim.Initialize()
    GW, _ = _rotation_generators(dp, lin.spin_axis_W)
    ts = np.linspace(0.0, duration_s, 301)
    c = []
    for t in ts:
        sim.AdvanceTo(t)
        xr = steady_spin_state(dp, lin.spin_rate_rad_s, spin_phase_rad=lin.spin_rate_rad_s * t)
        _, Tp, _ = tangent_map(dp, xr)
        dz = Tp @ (dp.plant.GetPositionsAndVelocities(ctx) - xr)
        xi = sla.expm(-lin.spin_rate_rad_s * t * GW) @ dz
        c.append(np.vdot(u, xi))
    ph = np.unwrap(np.angle(np.array(c)))
    return np.polyfit(ts, ph, 1)[0], w[j].imag


@pytest.mark.parametrize("label", ["differential torsion", "differential rocking"])
def test_spin_mode_frequency_by_nonlinear_simulation(cfg, label):
    """The spinning-frame eigenvalue is what the nonlinear plant does: a 1e-6 excitation of the mode on top of
    the steady spin turns at Im λ in the spinning frame (to 1e-6; the rest-frame value differs by 1e-4 for
    torsion and 2e-3 for rocking)."""
    det = _no_cm_offsets(cfg.detector)
    dp = build_detector_plant(det)
    lin = linearize_detector(dp, steady_spin_state(dp, WS))
    measured, predicted = _mode_rate_by_simulation(dp, lin, label)
    assert measured == pytest.approx(predicted, rel=1e-6)


# ---------------------------------------------------------------------------------------------- command
def test_modes_command_outputs(cfg, tmp_path):
    from eptest_drake.app.commands.modes import run

    res = run(cfg, tmp_path)
    for f in ("fig9_modes.png", "modes.json", "modes.csv", "lines.csv"):
        assert (tmp_path / f).stat().st_size > 0
    json.dumps(res)                                   # JSON-able
    assert {"modes", "precession", "commensurability"} <= set(res)
    assert all(set(m) >= {"frequency_hz", "label"} for m in res["modes"])
    p = res["precession"]
    assert p["spinner"] == "minor-axis" and p["direction"] == "prograde"
    assert {"body_frame_hz", "inertial_nutation_hz"} <= set(p)
    assert isinstance(res["commensurability"]["ok"], bool)
    assert res["commensurability"]["closest_bins"] >= 0
    full = json.loads((tmp_path / "modes.json").read_text())
    assert len(full["commensurability"]["lines"]) == full["commensurability"]["num_lines"]


def test_bench_modes(cfg):
    from eptest_drake.app.bench import bench_modes as bench

    b = bench(cfg, repeats=1)  # timings are the bench's output, not asserted
    assert b["ten_detectors"]["num_states"] == 10 * b["default"]["num_states"]
    assert b["default_s"] > 0 and b["ten_detectors_s"] > 0


@pytest.mark.parametrize("yaml_text, field, command", [
    ("detector: {C: {inertia_kg_m2: [1.0, 0.9, 1.46]}}", "detector.C.inertia_kg_m2", "simulate"),
    ("detector: {C: {inertia_kg_m2: [1.0, 0.9, 1.46]}}", "detector.C.inertia_kg_m2", "budget"),
    ("detector: {C: {p_BoBcm_B_m: [0.0, 0.0, 0.28]}}", "detector", "modes"),      # inside C, too far for the modes
    ("detector: {C: {p_BoBcm_B_m: [0.0, 0.0, 0.5]}}", "detector.C.p_BoBcm_B_m", "modes"),   # outside C: at load
])
def test_unusable_packages_give_one_line_errors(cli_errors, yaml_text, field, command):
    """An intermediate-axis package has no precession line: the fall analyses refuse it in one line (the modes
    command gives its divergence instead); a package CM too far from Co is refused by the modes command."""
    err = cli_errors(yaml_text, command)
    assert len(err) == 1 and err[0].startswith(f"error: {field}:")


def test_precession_found_with_the_package_cm_away_from_co():
    # the rigid-body translation label is measured at the package CM: a rotation about a CM 0.19 m from Co
    # is still the precession, at the formula's rate
    from eptest_drake.analysis.linear_analysis import linear_analysis as analyse
    from eptest_drake.config import load_config

    cfg = load_config(text="detector: {C: {p_BoBcm_B_m: [0.0, 0.0, 0.2]}}")
    pre = analyse(cfg)["precession"]
    assert pre["linearized_rigid_package"]["body_frame_hz"] == pytest.approx(pre["body_frame_hz"], rel=1e-6)
    assert pre["linearized_elastic_detector"]["body_frame_hz"] == pytest.approx(pre["body_frame_hz"], rel=1e-3)


DETECTOR_PAGE = Path(__file__).resolve().parent.parent / "docs" / "detector.md"


def _as_quoted(value: float, quoted: str) -> bool:
    """``value`` rounded to the significant digits of ``quoted`` is ``quoted`` (0 only for an exact 0)."""
    if float(quoted) == 0.0:
        return value == 0.0
    digits = len(Decimal(quoted).as_tuple().digits)
    return float(f"{value:.{digits - 1}e}") == float(quoted)


def test_the_detector_page_quotes_the_default_modes(cfg):
    """docs/detector.md's table of the default modes (at rest and at steady spin, spinning frame) and its
    precession rates are what the linear analysis (`eptest-drake modes`) gives, to the digits quoted."""
    from eptest_drake.analysis.linear_analysis import linear_analysis

    res = linear_analysis(cfg)
    text = DETECTOR_PAGE.read_text(encoding="utf-8")
    table = text[text.index("| # | at rest [Hz]"):text.index("At spin, the torsion modes drop")]
    stale, n = [], 0
    for row in [r for r in table.splitlines()[2:] if r.startswith("|")]:
        cells = [c.strip() for c in row.strip().strip("|").split("|")]
        idx = [int(v) - 1 for v in re.findall(r"\d+", cells[0])]
        if "–" in cells[0]:
            idx = list(range(idx[0], idx[1] + 1))
        for col, modes in ((1, res["rest"]), (3, res["spin"])):
            quoted = re.findall(r"\d+(?:\.\d+)?", cells[col])
            quoted = quoted * len(idx) if len(quoted) == 1 else quoted
            assert len(quoted) == len(idx), row
            for i, q in zip(idx, quoted):
                n += 1
                if not _as_quoted(modes[i].frequency_hz, q):
                    stale.append(f"mode {i + 1} ({'rest' if col == 1 else 'spin'}): page {q}, code "
                                 f"{modes[i].frequency_hz!r}")
    assert n == 36
    lam = re.search(r"gives \*\*([\d.]+) Hz\*\* in the body frame", text).group(1)
    nut = re.search(r"I_x ω_s/I_t is\s+\*\*([\d.]+) Hz\*\*", text).group(1)
    for name, q, v in (("λ", lam, res["precession"]["body_frame_hz"]),
                       ("nutation", nut, res["precession"]["inertial_nutation_hz"])):
        if not _as_quoted(v, q):
            stale.append(f"{name}: page {q}, code {v!r}")
    assert not stale, "docs/detector.md is stale:\n" + "\n".join(stale)


def test_intermediate_axis_package_gets_its_divergence_and_modes_with_a_warning(tmp_path):
    """A spin about the intermediate principal axis: the modes command gives the modes at rest (the same
    torsion, set by the suspension) and the divergence rate, which is the closed form
    ω_s √((I_x − I_y)(I_z − I_x)/(I_y I_z)) and the linearisation's largest growth rate, with a warning (in the JSON
    and on stderr) instead of refusing; no commensurability.  A package without axial symmetry reports its
    nutation from the linearisation and says so."""
    import dataclasses

    from eptest_drake.app.commands.modes import run
    from eptest_drake.model.package import package_mass_properties

    cfg = default_config()
    mid = dataclasses.replace(cfg.detector, C=dataclasses.replace(cfg.detector.C, inertia_kg_m2=[1.2, 1.0, 1.46]))
    c = dataclasses.replace(cfg, detector=mid)
    r = run(c, tmp_path / "mid")
    p = r["precession"]
    pkg = package_mass_properties(mid)
    Iy, Iz = pkg.I_transverse
    ws = 2 * np.pi * cfg.release.spin_rate_hz
    expect = ws * np.sqrt((pkg.I_spin - Iy) * (Iz - pkg.I_spin) / (Iy * Iz))
    assert p["spinner"] == "intermediate-axis" and p["body_frame_hz"] is None
    assert p["divergence_rate_1_per_s"] == pytest.approx(expect, rel=1e-12)
    assert p["divergence_rate_linearised_1_per_s"] == pytest.approx(expect, rel=1e-4)
    assert r["commensurability"] is None and "intermediate principal axis" in r["warnings"][0]
    torsion = {m["label"]: m["frequency_hz"] for m in r["modes"]}
    assert torsion["differential torsion"] == pytest.approx(2.9998, rel=1e-4)
    asy = dataclasses.replace(cfg.detector, C=dataclasses.replace(cfg.detector.C, inertia_kg_m2=[0.95, 1.30, 1.46]))
    q = run(dataclasses.replace(cfg, detector=asy), tmp_path / "asy")["precession"]
    assert not q["axisymmetric"] and q["nutation_figure"] == "linearisation"
    assert q["inertial_nutation_hz"] == q["linearized_elastic_detector"]["inertial_nutation_hz"]
    d = run(cfg, tmp_path / "default")["precession"]
    assert d["axisymmetric"] and d["nutation_figure"] == "formula"
