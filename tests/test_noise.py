"""The instrument's noise: the damping the springs apply against the configured Q (modal analysis), the Brownian
force samples against their PSD (Welch), the model ASD of the differential channel against a long simulated
noise record (Welch, within 10 %), and the noise-off fall against the previous code's output, bit for bit."""

from pathlib import Path

import numpy as np
import pytest
from scipy.signal import csd, welch

from eptest_drake.analysis.fall import run_fall
from eptest_drake.config import ConfigError, load_config
from eptest_drake.model.noise import differential_mode_hz, instrument_config, thermal_force_psd
from eptest_drake.model.rest_modes import rest_modal_damping
from eptest_drake.systems.diagram import build_fall_diagram
from eptest_drake.model.noise import differential_noise_asd
from eptest_drake.systems.instrument_noise import thermal_force_samples


def test_damping_gives_the_configured_q():
    """Stiffness-proportional damping β K with β = 1/(Q ω_1): the modal analysis of the damped detector (its own
    computation, ζ_k = φᵀDφ/(2 ω φᵀMφ)) gives Q at the differential mode and Q f_1/f_k at mode k."""
    cfg = load_config(text="noise: {active: true, quality_factor: [2.0e4, 2.0e4]}\n")
    f, zeta, _ = rest_modal_damping(instrument_config(cfg).detector)
    Q = 0.5 / zeta
    assert f[0] == pytest.approx(differential_mode_hz(cfg), rel=1e-12)
    assert Q == pytest.approx(2.0e4 * f[0] / f, rel=1e-6)
    # noise off: the suspensions keep their own (zero) damping
    assert instrument_config(load_config()).detector.suspension_A.spring_damping_N_s_per_m == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("loss", ["viscous", "structural"])
def test_thermal_samples_have_the_model_psd(loss):
    """The drawn generalized forces' Welch PSD (each of the six components, and the cross term of force y and
    torque x) against :func:`thermal_force_psd`, averaged over 0.1-5 Hz, within 5 % (the Welch average's own
    error there is about 1.5 %)."""
    cfg = load_config(text=f"noise: {{active: true, loss: {loss}}}\n")
    fs, n = 100.0, 400_000
    F = thermal_force_samples(cfg, n, fs, seed=11)["A"]
    f, P = welch(F.T, fs=fs, nperseg=4000)
    sel = (f > 0.1) & (f < 5.0)
    S = thermal_force_psd(cfg, "A", f[sel])
    for j in range(6):
        assert np.mean(P[j, sel] / S[:, j, j]) == pytest.approx(1.0, rel=0.05), j
    _, C = csd(F[:, 1], F[:, 3], fs=fs, nperseg=4000)
    assert np.mean(C.real[sel] / S[:, 1, 3]) == pytest.approx(1.0, rel=0.1)


def _noise_record(text: str, duration_s: float):
    """The differential reading's noise: a noisy fall minus the same fall without noise (the system is linear
    at this scale, so the difference is the noise's response alone)."""
    cfg = load_config(text=f"simulation: {{duration_s: {duration_s}, include_capsule_gravity: false, "
                                   f"include_earth_gradient: false}}\n" + text)
    quiet = load_config(text=f"simulation: {{duration_s: {duration_s}, include_capsule_gravity: false, "
                                     f"include_earth_gradient: false}}\n")
    noisy, ref = run_fall(cfg, progress=None), run_fall(quiet, progress=None)
    return cfg, noisy.measured[:, 2] - ref.measured[:, 2], noisy


def _welch_ratio(cfg, d, lo=0.1, hi=1.2):
    f, P = welch(d, fs=cfg.simulation.sample_rate_hz, nperseg=2000)
    sel = (f > lo) & (f < hi)
    model = differential_noise_asd(instrument_config(cfg), f[sel])
    return float(np.sqrt(np.mean(P[sel] / model["total_m"] ** 2)))


def test_model_asd_matches_a_long_simulated_record():
    """A 60 s noise record of the full Diagram (readout + Brownian force through the dynamics): its Welch ASD
    over 0.1-1.2 Hz (below the 3 Hz torsion) within 10 % of the model's (Welch's own error there ~6 %)."""
    cfg, d, _ = _noise_record("noise: {active: true}\n", 60.0)
    assert _welch_ratio(cfg, d) == pytest.approx(1.0, rel=0.10)
    # the default instrument is of the class the issue names: about 1e-14 g/rtHz at f_s
    g = differential_noise_asd(instrument_config(cfg), [cfg.release.spin_rate_hz])["total_g"][0]
    assert 0.5e-14 < g < 2e-14


@pytest.mark.slow
@pytest.mark.parametrize("text", ["noise: {active: true, readout_white_m_per_rthz: 0.0}\n",
                                  "noise: {active: true, readout_white_m_per_rthz: 0.0, loss: structural}\n",
                                  "noise: {active: true, temperature_K: [1.0e-6, 1.0e-6]}\n"])
def test_model_asd_parts_match_a_300_s_record(text):
    """Each part alone (thermal viscous, thermal structural, readout) over 300 s, within 10 % in 0.05-0.6 Hz."""
    cfg, d, _ = _noise_record(text, 300.0)
    assert _welch_ratio(cfg, d, 0.05, 0.6) == pytest.approx(1.0, rel=0.10)


def test_noise_off_reproduces_the_noise_free_fall():
    """With ``noise.active`` false (the default) a fall is today's noise-free one: the configuration a fall runs
    is the configuration itself (no damping or readout noise substituted), the Diagram holds no Brownian-force
    source, and a 2 s fall whose noise section holds other (unused) values gives the same samples bit for bit.
    (The headline numbers of the noise-free fall are the golden file's, checked by ``eptest-drake golden``.)"""
    base = load_config(text="simulation: {duration_s: 2.0}\n")
    other = load_config(text="simulation: {duration_s: 2.0}\nnoise: {active: false, temperature_K: [300.0, 77.0], "
                             "quality_factor: [10.0, 1.0e3], readout_white_m_per_rthz: 1.0e-15, loss: structural}\n")
    assert instrument_config(base) is base and instrument_config(other) is other
    fd = build_fall_diagram(other)
    names = {system.get_name() for system in fd.diagram.GetSystems()}
    assert "brownian_force" not in names and "brownian_force_sum" not in names
    r1, r2 = run_fall(base, progress=None), run_fall(other, fd=fd, progress=None)
    for a1, a2 in ((r1.t, r2.t), (r1.gap, r2.gap), (r1.measured, r2.measured), (r1.accel, r2.accel), (r1.x, r2.x)):
        np.testing.assert_array_equal(a1, a2)


@pytest.mark.parametrize("text, field", [
    ("noise: {quality_factor: [0.0, 1.0e6]}", "noise.quality_factor"),
    ("noise: {temperature_K: [4.2, 0.0]}", "noise.temperature_K"),
    ("noise: {loss: hysteretic}", "noise.loss"),
    ("noise: {readout_white_m_per_rthz: -1.0e-18}", "noise.readout_white_m_per_rthz"),
    ("noise: {active: true}\ndetector: {suspension_B: {torsion_damping_Nm_s_per_rad: [1.0e-3, 0.0, 0.0]}}",
     "detector.suspension_B.spring_damping_N_s_per_m"),
    ("campaign: {falls: 0}", "campaign.falls"),
    ("campaign: {falls: -3}", "campaign.falls"),
    ("campaign: {cm_offset_m: {kind: normal, width: -1.0e-6}}", "campaign.cm_offset_m.width"),
    ("campaign: {spin_phase_deg: {kind: gaussian}}", "campaign.spin_phase_deg.kind"),
    ("campaign: {rate_error_deg_s: {kind: uniform, mean: 600.0, width: 1.0}}", "campaign.rate_error_deg_s"),
])
def test_bad_noise_and_campaign_input_names_the_field(text, field):
    with pytest.raises(ConfigError) as e:
        load_config(text=text)
    assert str(e.value).startswith(field) and "\n" not in str(e.value)


def test_docs_quote_the_model_numbers():
    """docs/noise.md's numbers at f_s are the model's, recomputed."""
    doc = " ".join((Path(__file__).resolve().parent.parent / "docs" / "noise.md").read_text(encoding="utf-8").split())
    m = differential_noise_asd(instrument_config(load_config(text="noise: {active: true}\n")), [0.3])
    assert (f"{m['total_g'][0]:.3g} g/√Hz in total ({m['total_m_s2'][0]:.3g} m/s²/√Hz), the readout "
            f"{m['readout_m_s2'][0]:.3g} m/s²/√Hz and each proof mass's Brownian part {m['thermal_A_m_s2'][0]:.3g} "
            f"m/s²/√Hz") in doc
    assert m["thermal_A_m_s2"][0] == m["thermal_B_m_s2"][0]


def _damped_rest_eigenvalues(det):
    """The eigenvalues (12,) of the damped 18-coordinate rest model's state matrix [[0, I], [−M⁻¹K, −M⁻¹D]]
    (one per pair, ascending |λ|), the damping D assembled here from each suspension's own 6×6 law."""
    import scipy.linalg

    from eptest_drake.model.rest_modes import _rest_matrices
    from eptest_drake.model.suspension import suspension_damping

    K, M, _ = _rest_matrices(det)
    D = np.zeros((18, 18))
    for j, s in ((1, det.suspension_A), (2, det.suspension_B)):
        D6, P = suspension_damping(s), slice(6 * j, 6 * j + 6)
        D[P, P] += D6
        D[:6, :6] += D6
        D[P, :6] -= D6
        D[:6, P] -= D6
    Minv = scipy.linalg.inv(M)
    A = np.block([[np.zeros((18, 18)), np.eye(18)], [-Minv @ K, -Minv @ D]])
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 1e-3]
    return lam[np.argsort(np.abs(lam))]


@pytest.mark.parametrize("q", [2.0e3, 7.0e7])
def test_effective_q_of_each_mode_against_the_damped_eigenvalues(q):
    """The effective Q of each elastic mode under the stiffness-proportional damping (reported 1/(β ω_k), and the
    modal damping the springs apply) against an independent computation: Q = |λ|/(2|Re λ|) from the eigenvalues
    of the damped rest model's state matrix.  Q = 2e3 to 1e-6 relative; the default 7e7 (Re λ ≈ 1e-7 1/s
    against eigenvalues up to 300 1/s) to 1e-3."""
    from eptest_drake.model.noise import effective_quality_factors

    cfg = load_config(text=f"noise: {{quality_factor: [{q}, {q}]}}\n")          # noise off: Q stated all the same
    eq = effective_quality_factors(cfg)
    lam = _damped_rest_eigenvalues(instrument_config(load_config(
        text=f"noise: {{active: true, quality_factor: [{q}, {q}]}}\n")).detector)
    Q_eig = np.abs(lam) / (2.0 * np.abs(lam.real))
    rtol = 1e-6 if q < 1e4 else 1e-3
    np.testing.assert_allclose([m["q"] for m in eq["modes"]], Q_eig, rtol=rtol)
    np.testing.assert_allclose([m["q_springs"] for m in eq["modes"]], Q_eig, rtol=rtol)
    np.testing.assert_allclose([m["frequency_hz"] for m in eq["modes"]], np.abs(lam) / (2 * np.pi), rtol=1e-9)
    assert eq["modes"][0]["q"] == pytest.approx(q, rel=rtol) and eq["configured"]["A"] == q
    # structural: the loss angle 1/Q at every mode; the springs still apply β K
    st = effective_quality_factors(load_config(text=f"noise: {{loss: structural, quality_factor: [{q}, {q}]}}\n"))
    assert all(m["q"] == q for m in st["modes"])
    np.testing.assert_allclose([m["q_springs"] for m in st["modes"]], Q_eig, rtol=rtol)


@pytest.mark.parametrize("loss", ["viscous", "structural"])
def test_brownian_q_gives_back_the_model_level(loss):
    """The Q that sets the Brownian level at f_s (computed from each proof mass's own modes on a fixed case) in the
    textbook S_F = 4 k_B T m ω0/Q (as an acceleration, S_a = 4 k_B T ω0/(m Q), ω0 the accelerometer's) gives back
    the noise model's Brownian level of A and B (its linear solve through the static compliance) to 1e-9; the
    configured Q in the same formula at ω_1 falls short by the reported ratio."""
    from eptest_drake.model.constants import BOLTZMANN
    from eptest_drake.model.noise import accelerometer_omega0_sq, effective_quality_factors

    cfg = load_config(text=f"noise: {{active: true, loss: {loss}, temperature_K: [4.2, 6.0], "
                           f"quality_factor: [7.0e7, 3.0e7]}}\n")
    eq = effective_quality_factors(cfg)
    m = differential_noise_asd(instrument_config(cfg), [0.3])
    w0 = np.sqrt(accelerometer_omega0_sq(instrument_config(cfg))[0])
    assert eq["brownian_at_fs"]["omega0_rad_s"] == pytest.approx(w0, rel=1e-12)
    for i, P in enumerate("AB"):
        T, mass = cfg.noise.temperature_K[i], getattr(cfg.detector, P).mass_kg
        level = np.sqrt(4.0 * BOLTZMANN * T * w0 / (mass * eq["brownian_at_fs"][P]))
        assert level == pytest.approx(m[f"thermal_{P}_m_s2"][0], rel=1e-9)
    w1 = 2 * np.pi * differential_mode_hz(cfg)
    textbook = np.sqrt(4.0 * BOLTZMANN * 4.2 * w1 / (cfg.detector.A.mass_kg * 7.0e7))
    assert eq["level_ratio_configured_q"] == pytest.approx(m["thermal_A_m_s2"][0] / textbook, rel=1e-9)


def test_docs_quote_the_effective_q():
    """docs/noise.md's effective Q numbers are the model's, recomputed (:func:`effective_quality_factors`)."""
    from eptest_drake.model.noise import effective_quality_factors

    doc = " ".join((Path(__file__).resolve().parent.parent / "docs" / "noise.md").read_text(encoding="utf-8").split())
    r = effective_quality_factors(load_config())
    m = r["modes"]
    assert (f"With the defaults: Q = {r['configured']['A']:.3g} at f_1 = {r['configured']['mode_hz']:.5g} Hz; the "
            f"second mode ({m[1]['frequency_hz']:.4g} Hz) has Q = {m[1]['q']:.3g}, the highest "
            f"({m[-1]['frequency_hz']:.4g} Hz) {m[-1]['q']:.3g}; the Q that sets the Brownian level at f_s is "
            f"{r['brownian_at_fs']['A']:.3g} for each proof mass (ω0/2π = "
            f"{r['brownian_at_fs']['omega0_rad_s'] / (2 * np.pi):.4g} Hz). The configured Q in the textbook "
            f"formula at ω_1 gives a level {r['level_ratio_configured_q']:.2g} times below the model's") in doc
    assert r["brownian_at_fs"]["A"] == pytest.approx(r["brownian_at_fs"]["B"], rel=1e-6)   # A: its 1 µm CM offset


def test_noise_command_json(tmp_path, capsys):
    """``noise --json`` (no fall): the readout, Brownian and total levels at f_s as the model's (the total their
    quadrature sum, 1e-12), the Q that sets the Brownian level giving back each proof mass's level through the
    textbook law (1e-9), each mode's Q = Q_1 f_1/f_k (the stiffness-proportional law, 1e-9), the configured Q
    beside them, its files; a bad noise field is refused in one line with exit 2."""
    import json
    import math

    from eptest_drake.app.cli import main
    from eptest_drake.model.constants import BOLTZMANN

    assert main(["--out", str(tmp_path / "o"), "--json", "-q", "noise"]) == 0
    out = json.loads(capsys.readouterr().out)
    cfg = load_config()
    assert out["noise_active"] is False and out["f_s_hz"] == cfg.release.spin_rate_hz
    m = differential_noise_asd(instrument_config(load_config(text="noise: {active: true}\n")), [0.3])
    assert out["thermal_A_m_s2_per_rthz_at_fs"] == pytest.approx(m["thermal_A_m_s2"][0], rel=1e-12)
    assert out["total_m_s2_per_rthz_at_fs"] == pytest.approx(math.sqrt(
        out["readout_m_s2_per_rthz_at_fs"] ** 2 + out["thermal_A_m_s2_per_rthz_at_fs"] ** 2
        + out["thermal_B_m_s2_per_rthz_at_fs"] ** 2), rel=1e-12)
    q = out["quality_factors"]
    for P, T in zip("AB", cfg.noise.temperature_K):
        b = q["brownian_at_fs"]
        level = math.sqrt(4 * BOLTZMANN * T * b["omega0_rad_s"] / (b["mass_kg"][P] * b[P]))
        assert level == pytest.approx(out[f"thermal_{P}_m_s2_per_rthz_at_fs"], rel=1e-9)
    assert q["configured"]["A"] == cfg.noise.quality_factor[0]
    f1 = q["configured"]["mode_hz"]
    for mode in q["modes"]:
        P = mode["label"][-1]
        assert mode["q"] == pytest.approx(q["configured"][P] * f1 / mode["frequency_hz"], rel=1e-9)
    assert (tmp_path / "o" / "noise.json").stat().st_size > 0 and (tmp_path / "o" / "fig_noise_asd.png").stat().st_size > 0
    bad = tmp_path / "bad.yaml"
    bad.write_text("noise: {quality_factor: [1.0, 1.0]}\n")
    assert main(["--config", str(bad), "--out", str(tmp_path / "b"), "noise"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: noise.quality_factor") and not (tmp_path / "b").exists()
