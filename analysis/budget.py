"""Error budget at the signal frequency f_s (issue 5; paper Conclusions and "Numerical cases").

Each term is given as a differential acceleration at f_s [m/s² and g] and as the equivalent η (the EP signal
is η g_local along W's vertical, so η_equiv = a / g_local):

1. **capsule gravity**: the differential A − B P1 acceleration of the proof-mass pair from the gravity engine
   (:mod:`eptest_drake.gravity`), and, independently, the shift of the in-Diagram EP estimate when the
   MultipoleGravity system is switched on;
2. **dynamics**: the EP estimate of a fall with η = 0 and no gravity sources (release errors and CM offsets
   only) — what the rigid-body and elastic lines leave in the f_s fit — and, line by line, what each spectral
   line of that fall would leak into a plain windowed lock-in at f_s for the record length and window;
3. **Earth's gravity gradient**: the shift of the EP estimate when EarthGravityGradient is switched on, beside
   an order-of-magnitude estimate: the tidal tensor (GM/r³)(3 ẑẑ − 1) acting on the A–B CM separation Δp_AB
   gives P0 and 2 f_s in the spinning frame; the nutation half-angle θ of the spin axis mixes in sidebands
   f_s ± λ at ~3 (GM/r³)|Δp_AB| θ (fitted as nuisance lines) and leaves ~3 (GM/r³)|Δp_AB| θ² at f_s itself;
4. **sensor noise**: σ_η of the windowed least-squares fit for white readout noise of ASD s [m/√Hz]:
   σ_a = sqrt(S f_s Σw²)/Σw for the amplitude (S = s², f_s the sample rate, w the window), converted
   through the accelerometer response; also the largest s that fits in what the goal leaves.

Totals: the linear sum of the systematic terms' magnitudes (worst case) and the RSS with the noise, against
``budget.eta_goal`` (paper: 5e-15).  Terms from simulations use linear superposition: each source is a small
perturbation, so its effect on the estimate is the difference of two falls.
"""

import dataclasses

import numpy as np

from eptest_drake.constants import EARTH_GM, EARTH_RADIUS, STANDARD_GRAVITY

__all__ = ["leakage_factor", "noise_sigma_amplitude", "earth_gradient_estimate", "error_budget", "g_local"]


def g_local(altitude_m: float) -> float:
    """Earth's gravity GM/(R+h)² at the release altitude [m/s²] (spherical Earth, IERS GM and radius)."""
    return EARTH_GM / (EARTH_RADIUS + altitude_m) ** 2


def leakage_factor(delta_f_hz, T_s: float, win: str = "hann", n: int = 4096) -> np.ndarray:
    """Fraction of a line's amplitude that a lock-in at f with window ``win`` over ``T_s`` picks up from a line
    at f + Δf: |Σ w_k e^{i 2π Δf t_k}| / Σ w_k (1 at Δf = 0).  ``delta_f_hz``: scalar or (m,)."""
    from .spectra import window

    w = window(win, n)
    t = np.linspace(0.0, T_s, n)
    d = np.atleast_1d(np.asarray(delta_f_hz, dtype=float))
    val = np.abs(np.exp(2j * np.pi * d[:, None] * t[None, :]) @ w) / w.sum()
    return val if np.ndim(delta_f_hz) else float(val[0])


def noise_sigma_amplitude(asd: float, sample_rate_hz: float, T_s: float, win: str = "hann2") -> float:
    """Standard error of one quadrature amplitude of a windowed least-squares sinusoid fit to white noise of
    one-sided ASD ``asd`` [unit/√Hz] sampled at ``sample_rate_hz`` over ``T_s``: sqrt(S fs Σw²)/Σw."""
    from .spectra import window

    n = int(round(T_s * sample_rate_hz)) + 1
    w = window(win, n)
    return float(np.sqrt(asd**2 * sample_rate_hz * np.sum(w**2)) / np.sum(w))


def earth_gradient_estimate(cfg, package_I_x: float, package_I_t: float) -> dict:
    """Order-of-magnitude size of the Earth-gradient lines: sidebands f_s ± λ at 3 (GM/r³)|Δp_AB| sin θ and the
    residue at f_s at 3 (GM/r³)|Δp_AB| sin²θ, with Δp_AB the CM separation of A and B and
    tan θ = I_t |ω_⊥| / (I_x ω_s) the nutation half-angle of the spin axis [m/s²]."""
    r = EARTH_RADIUS + cfg.simulation.altitude_m
    gm_r3 = EARTH_GM / r**3
    dp = np.asarray(cfg.detector.A.p_BoBcm_B_m) - np.asarray(cfg.detector.B.p_BoBcm_B_m)
    ws = 2 * np.pi * cfg.release.spin_rate_hz
    w_perp = float(np.hypot(cfg.release.rate_error_rad_s[1], cfg.release.rate_error_rad_s[2]))
    theta = float(np.arctan2(package_I_t * w_perp, package_I_x * ws))
    a1 = 3.0 * gm_r3 * float(np.linalg.norm(dp)) * np.sin(theta)
    return {"gradient_1_per_s2": gm_r3, "cm_separation_m": float(np.linalg.norm(dp)), "nutation_angle_rad": theta,
            "sideband_accel_m_s2": a1, "accel_m_s2": a1 * np.sin(theta)}


def _term(name, accel_m_s2, gl, source, sigma_eta=None):
    return {"term": name, "accel_m_s2": float(accel_m_s2), "accel_g": float(accel_m_s2 / STANDARD_GRAVITY),
            "eta_equiv": float(accel_m_s2 / gl), "sigma_eta": sigma_eta, "source": source}


def error_budget(cfg, gravity_result: dict, progress=lambda m: None, modes=None) -> dict:
    """The budget on ``cfg``: runs three η = 0 falls (no gravity sources; + Earth gradient; + capsule gravity).

    ``gravity_result``: the JSON of ``eptest-drake gravity`` (for the differential P1 of the pair).
    Returns {"terms": [...], "leakage": [...], "total_linear_eta", "total_rss_eta", "goal_eta", "ok", ...}.
    """
    from .modes_command import analyse
    from .simulate import accelerometer_response, run_fall
    from .simulate_command import analyse_record

    sim = cfg.simulation
    gl = g_local(sim.altitude_m)
    f_s = cfg.release.spin_rate_hz
    T = sim.duration_s
    modes = analyse(cfg) if modes is None else modes
    response = accelerometer_response(cfg, f_s)

    def fall(label, capsule, earth):
        c = dataclasses.replace(cfg, simulation=dataclasses.replace(
            sim, eta=0.0, include_capsule_gravity=capsule, include_earth_gradient=earth))
        progress(f"budget: fall with {label}")
        rec = run_fall(c, progress=None)
        ana = analyse_record(c, rec, modes=modes, response=response)
        return rec, ana

    rec0, ana0 = fall("dynamics only", False, False)
    _, ana_e = fall("Earth's gravity gradient", False, True)
    _, ana_c = fall("capsule gravity", True, False)
    e0, ee, ec = ana0["estimate"], ana_e["estimate"], ana_c["estimate"]

    pre = modes["precession"]
    earth_cf = earth_gradient_estimate(cfg, pre["I_x_kg_m2"], pre["I_t_kg_m2"])
    a_grav = gravity_result["differential_P1_accel_g"] * STANDARD_GRAVITY
    s = cfg.sensor.white_noise_m_per_rthz
    resp_y = abs(response["y"])  # [m per m/s²]
    sig_amp = noise_sigma_amplitude(s, sim.sample_rate_hz, T) if s > 0 else 0.0
    sigma_noise_eta = sig_amp / resp_y / gl

    terms = [
        _term("capsule gravity (gravity engine, differential P1 of the pair)", a_grav, gl,
              "eptest-drake gravity: differential_P1_accel_g"),
        _term("capsule gravity in the Diagram (shift of the EP fit, detector bodies)", (ec.eta - e0.eta) * gl, gl,
              "fall with MultipoleGravity on minus fall without"),
        _term("dynamics: release errors and CM offsets (EP fit of a fall with η = 0)", e0.eta * gl, gl,
              "fall with no gravity sources, η = 0", sigma_eta=float(e0.sigma)),
        _term("Earth's gravity gradient (shift of the EP fit)", (ee.eta - e0.eta) * gl, gl,
              "fall with EarthGravityGradient on minus fall without"),
        _term("sensor noise (1 σ)", sigma_noise_eta * gl, gl,
              f"white readout noise {s:g} m/√Hz, window hann2, T = {T:g} s", sigma_eta=float(sigma_noise_eta)),
    ]
    # the Diagram's capsule term duplicates the engine's for the detector bodies: count the larger once
    systematic = [abs(terms[0]["eta_equiv"]) if abs(terms[0]["eta_equiv"]) > abs(terms[1]["eta_equiv"])
                  else abs(terms[1]["eta_equiv"]), abs(terms[2]["eta_equiv"]), abs(terms[3]["eta_equiv"])]
    total_lin = float(sum(systematic) + sigma_noise_eta)
    total_rss = float(np.sqrt(sum(v**2 for v in systematic) + sigma_noise_eta**2))
    goal = cfg.budget.eta_goal
    remaining = goal - sum(systematic)
    s_max = (remaining * gl * resp_y / noise_sigma_amplitude(1.0, sim.sample_rate_hz, T)) if remaining > 0 else 0.0

    win = cfg.budget.leakage_window
    leak = []
    for p in ana0["peaks"]:
        df = p["frequency_hz"] - f_s
        L = leakage_factor(df, T, win)
        leak.append({"label": p["label"], "frequency_hz": p["frequency_hz"], "amplitude_m": p["amplitude_m"],
                     "bins_from_fs": df * T, "leakage_factor": L,
                     "leaked_eta_equiv": p["amplitude_m"] * L / resp_y / gl})
    return {
        "terms": terms, "leakage": leak, "leakage_window": win, "record_length_s": T,
        "earth_gradient_closed_form": {**earth_cf, "eta_equiv": earth_cf["accel_m_s2"] / gl},
        "total_linear_eta": total_lin, "total_rss_eta": total_rss, "goal_eta": goal, "ok": total_lin < goal,
        "max_sensor_noise_m_per_rthz": float(s_max), "g_local_m_s2": gl,
        "response_y_m_per_m_s2": resp_y,
    }
