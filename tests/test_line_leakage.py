"""The design objective's base amplitudes (analysis/line_leakage.py) against the sensor reading, the exact
solution of the linear model and a fall of the Diagram."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg as sla
from pydrake.systems.analysis import SimulatorConfig

from eptest_drake.analysis.accelerometer import default_electrodes, reading_row
from eptest_drake.analysis.fall import run_fall
from eptest_drake.analysis.line_leakage import _drift, _release_coordinates, base_amplitudes
from eptest_drake.analysis.linearize import linearize_detector, tangent_map
from eptest_drake.analysis.modes import modes_at_spin
from eptest_drake.analysis.spectra import fit_lines
from eptest_drake.config import default_config
from eptest_drake.systems.capacitive_sensor import rotation_minus_identity
from eptest_drake.systems.plant import build_detector_plant, release_state

#: |ω_⊥| / ω_s of the default release (1e-2 rad/s against 2π · 0.3 rad/s): the relative size of the terms second
#: order in the rate error, which the first-order (linear) response leaves out.
EPS = 1e-2 / (2 * np.pi * 0.3)


def _setup(cfg):
    dp = build_detector_plant(cfg.detector)
    lin = linearize_detector(dp, release_state(dp, cfg.release, steady=True))
    spin = modes_at_spin(lin, "body")
    prec = [m for m in spin if m.label == "rigid-body precession"][0]
    elastic = [m for m in spin if m.kind == "elastic"]
    return dp, lin, spin, prec, elastic


def test_reading_row_is_the_sensor_reading_at_first_order():
    # the row read against the sensor's own y_A − y_B (its rotation-minus-identity form) for a small random
    # perturbation of the proof masses' joint coordinates: agreement to first order (error ∝ δ²)
    cfg = default_config()
    dp, lin, *_ = _setup(cfg)
    E = default_electrodes(cfg)
    row = reading_row(lin, E)
    T, _, _ = tangent_map(dp, lin.x0)
    nv = lin.num_dof
    blocks = {b.body: b for b in dp.joint_blocks()}
    rng = np.random.default_rng(3)
    u = np.zeros(2 * nv)
    for i, k in enumerate(lin.keys[:nv]):
        if k[1] in ("A", "B"):
            u[i] = rng.standard_normal()
    errs = []
    for d in (1e-4, 1e-5):
        z = d * u
        x = lin.x0 + T @ z
        y = []
        for P in ("A", "B"):
            b = blocks[P]
            q = x[b.q_start:b.q_start + 3]
            p = x[b.q_start + 3:b.q_start + 6]
            y.append((p + rotation_minus_identity(b.kind, q) @ E[P])[1])
        errs.append(abs(row @ z - (y[0] - y[1])) / abs(y[0] - y[1]))
    assert errs[1] < 1e-4 and errs[1] == pytest.approx(errs[0] / 10, rel=0.05)       # the error is O(δ²)


def test_spectral_projection_reproduces_the_linear_response():
    # the exact solution of ξ̇ = A_body ξ + b from the release's ξ₀ (matrix exponential of the augmented system),
    # read through the sensor row and fitted at the modes' frequencies: the lines base_amplitudes predicts, for
    # both release conditions (an independent check of the projection on each mode, whatever the eigenvector
    # matrix's conditioning)
    cfg = default_config()
    dp, lin, spin, prec, elastic = _setup(cfg)
    b = _drift(dp, lin.x0)
    row = reading_row(lin, default_electrodes(cfg))
    n = lin.A_body.shape[0]
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n], Aa[:n, n] = lin.A_body, b
    dt, N = 0.01, 2800
    step = sla.expm(Aa * dt)
    t = dt * np.arange(N)
    freqs = [prec.frequency_hz] + [m.frequency_hz for m in elastic]
    for springs in ("relaxed", "equilibrium"):
        c = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, release_springs=springs))
        amp = base_amplitudes(c, dp, lin, spin)
        s = np.concatenate([_release_coordinates(dp, lin, c.release, springs, b), [1.0]])
        y = np.empty(N)
        for k in range(N):
            y[k] = row @ s[:n]
            s = step @ s
        fit = fit_lines(t, y, freqs, poly=3)
        pred = np.array([amp["precession_m"]] + amp["elastic_m"])
        big = pred > 1e-9 * pred.max()       # above the fit's rounding floor of this record
        assert big.sum() >= 5, springs
        np.testing.assert_allclose(fit.amplitudes[big], pred[big], rtol=1e-3, err_msg=springs)
        assert np.all(fit.amplitudes[~big] < 1e-8 * pred.max()), springs


def _fall_config(**sim):
    cfg = default_config()
    sim = dataclasses.replace(cfg.simulation, include_capsule_gravity=False, include_earth_gradient=False, eta=0.0,
                              simulator=SimulatorConfig(integration_scheme="runge_kutta5", max_step_size=0.001,
                                                        accuracy=1e-10, use_error_control=False), **sim)
    return dataclasses.replace(cfg, simulation=sim)


def test_relaxed_release_lines_match_a_short_fall():
    # The relaxed release (springs unstretched at the rigid spin): the CM offsets' centrifugal drift of the
    # linearisation excites the lateral modes to 2e-11 m (without it, 5e-14 and 2e-13 m).  A 4 s fall, RK5 at 1 ms,
    # resolves the elastic lines (≥ 3 Hz); every line predicted above 1e-15 m within 1 % (second-order terms:
    # EPS = 5e-3 of first order).
    cfg = _fall_config(release_springs="relaxed", duration_s=4.0)
    dp, lin, spin, prec, elastic = _setup(cfg)
    amp = base_amplitudes(cfg, dp, lin, spin)
    rec = run_fall(cfg, progress=None)
    freqs = [m.frequency_hz for m in elastic]
    fit = fit_lines(rec.t, rec.measured[:, 2], freqs + [prec.frequency_hz, 2 * prec.frequency_hz], poly=3)
    pred = np.array(amp["elastic_m"])
    big = pred > 1e-15
    lateral = np.array(["differential lateral" in m.label for m in elastic])
    assert big.sum() >= 5 and np.all(big[lateral]) and lateral.sum() == 2
    np.testing.assert_allclose(np.asarray(fit.amplitudes[:len(freqs)])[big], pred[big], rtol=1e-2)


def test_base_amplitudes_match_a_falls_fitted_lines():
    # One fall of the Diagram (default configuration: equilibrium release, no gravity sources, η = 0), RK5 at
    # 1 ms (faithful up to the 50 Hz modes: the fitted amplitudes of the two record halves agree to 2e-3), 28 s.
    # Lines of the first-order response (λ and the elastic modes it excites above 1e-20 m): the fitted amplitude
    # within 1 %, the size of the second-order terms (EPS = 5e-3 of first order).  Lines predicted below 1e-20 m:
    # fitted below 1e-19 m (the equilibrium release leaves them at the second order in the rate error, which the
    # linear response leaves out: the common torsion's 1.9e-20 m falls 4.0× with half the rate error; bounded
    # here).  The old formula (the joints' p_y alone, the relaxed release, no centrifugal drift, one ill-conditioned
    # eigenvector matrix) predicted 7.8e-13 m at the differential torsion and 2.1e-13 m at the differential lateral
    # translation where this fall has 4.2e-16 m and 8.5e-19 m.
    cfg = _fall_config()
    assert cfg.simulation.release_springs == "equilibrium" and cfg.simulation.duration_s == 28.0
    assert abs(np.hypot(*cfg.release.rate_error_rad_s[1:]) / (2 * np.pi * cfg.release.spin_rate_hz) - EPS) < 1e-12
    dp, lin, spin, prec, elastic = _setup(cfg)
    amp = base_amplitudes(cfg, dp, lin, spin)
    rec = run_fall(cfg, progress=None)
    freqs = [prec.frequency_hz] + [m.frequency_hz for m in elastic]
    fit = fit_lines(rec.t, rec.measured[:, 2], freqs + [2 * prec.frequency_hz], poly=3)
    got = np.asarray(fit.amplitudes[:len(freqs)])
    pred = np.array([amp["precession_m"]] + amp["elastic_m"])
    first = pred >= 1e-20
    names = ["λ"] + [m.label for m in elastic]
    assert first[0] and first.sum() >= 6, list(zip(names, pred))
    for name, p, g in zip(np.array(names)[first], pred[first], got[first]):
        assert p == pytest.approx(g, rel=1e-2), name
    for name, p, g in zip(np.array(names)[~first], pred[~first], got[~first]):
        assert g < 1e-19, name


def test_design_page_quotes_the_margin_tones_amplitude():
    # docs/design.md quotes the amplitude the objective gives the tone closest to f_s at the default design (the
    # difference of the two differential rocking modes) and those modes' base amplitudes: the tone's amplitude is
    # the larger base amplitude times the smaller's modulation depth a/ℓ (closed form of the counting rule), and
    # the page's one-digit numbers match what the evaluation computes
    import re
    from pathlib import Path

    from eptest_drake.analysis.design import default_point, design_line_sets, evaluate_design
    from eptest_drake.analysis.line_leakage import line_amplitudes

    cfg = default_config()
    ev = evaluate_design(cfg, default_point(cfg))
    lines, _ = design_line_sets(cfg, len(ev.elastic))
    labels = [lab for lab, _ in ev.elastic]
    bases = np.array([ev.point.spin_rate_hz, ev.precession_hz] + [f for _, f in ev.elastic])
    names = [lines.line(i, bases, labels).name for i in range(len(lines.rows))]
    i = names.index(ev.closest_line["name"])
    n = np.asarray(lines.rows[i])
    assert np.count_nonzero(n[2:]) == 2 and np.abs(n).sum() == 2 and not n[:2].any()
    el = np.array(ev.base_amplitudes_m["elastic"])
    pair = el[np.nonzero(n[2:])[0]]
    assert all("differential rocking" in labels[k] for k in np.nonzero(n[2:])[0])
    ell = cfg.design.nonlinearity_length_m
    b = ev.base_amplitudes_m
    base_m = np.array([b["f_s"], b["precession"]] + list(el))
    depth = np.array([b["f_s"] / ell, 1e-3] + list(el / ell))
    tone = float(line_amplitudes(lines, base_m, depth)[i])
    assert tone == pytest.approx(pair.max() * pair.min() / ell, rel=1e-12)
    text = (Path(__file__).resolve().parent.parent / "docs" / "design.md").read_text()
    m = re.search(r"about ([\d.e+-]+) m for the tone that bound the old bin margin.*?leaves at ([\d.e+-]+) and "
                  r"([\d.e+-]+) m", text, re.S)
    assert m, "docs/design.md: the tone's sentence"
    assert float(m.group(1)) == pytest.approx(tone, rel=0.1)
    np.testing.assert_allclose([float(m.group(2)), float(m.group(3))], sorted(pair), rtol=0.05)
