"""Error budget at the signal frequency f_s (paper "Conclusions" and "Numerical cases"; docs/budget.md).

Each term is given as a differential acceleration at f_s [m/s² and g] and as the equivalent η (the EP signal
is η g_local along W's vertical, so η_equiv = a / g_local):

1. **capsule gravity**: the differential A − B P1 acceleration of the proof-mass pair from the gravity engine
   (:mod:`eptest_drake.gravity`), and, independently, the EP fit of the Diagram's response to the
   MultipoleGravity system (the difference of falls with it on and off);
2. **dynamics**: the EP estimate of a fall with η = 0 and no gravity sources (release errors and CM offsets
   only) — what the rigid-body and elastic lines leave in the f_s fit — and, line by line, what each spectral
   line of that fall would leak into a plain windowed lock-in at f_s for the record length and window;
3. **Earth's gravity gradient**: the EP fit of the response to EarthGravityGradient (difference of falls), beside
   a closed-form upper bound: the tidal tensor (GM/r³)(3 ẑẑ − 1) acting on the A–B CM separation Δp_AB gives
   P0 and 2 f_s in the spinning frame (its closed form 1.5 (GM/r³) z_CMA |H(2 f_s)|); it reaches
   f_s only through the tilt of the spin axis out of the horizontal, at most the nutation half-angle θ, so the
   f_s content is at most 3 (GM/r³)|Δp_AB| sin θ (how much of it lands on f_s itself rather than in the
   f_s ± λ sidebands depends on the release attitude);
4. **sensor noise**: σ_η of the EP fit for readout noise of ASD s [m/√Hz] on each of the two electrode
   channels (the reading y_A − y_B carries √2 s), by Monte Carlo of the sensor's noise through the estimator
   on the η = 0 fall (:func:`~eptest_drake.analysis.ep_estimate.noise_sigma_mc`); beside it the single-line
   least-squares bound σ_a = sqrt(S f_samp Σw²)/Σw (S = 2 s², f_samp the sample rate, w the window) through
   the accelerometer response; also the largest per-channel s that fits in what the goal leaves.

The capsule's term belongs to the detector's path when the capsule moves relative to it
(``simulation.capsule_motion``): the engine's term is then the EP fit of the pair's differential along the path
(:mod:`eptest_drake.analysis.capsule_path`), the Diagram's fall follows the path by itself, and ``capsule_path``
holds both beside their fixed-location values (one more fall with the capsule at rest) and the largest release
speed relative to the capsule for which the path's term fits in what the goal leaves after the other terms.

Totals: the linear sum of the systematic terms' magnitudes (worst case) and the RSS with the noise, against
``budget.eta_goal`` (paper: 5e-15).  Terms from simulations use linear superposition: each source is a small
perturbation, so its response is the difference of two falls that are otherwise identical, and fitting that
difference keeps the large dynamics lines (and the fit's own floor on them) out of the term.
"""

import dataclasses

import numpy as np

from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import pair_proof_masses
from eptest_drake.constants import EARTH_GM, EARTH_RADIUS, STANDARD_GRAVITY
from eptest_drake.gravity import capsule_field, differential_P1, proof_mass_gravity
from eptest_drake.systems.ep_violation import local_gravity

from .accelerometer import accelerometer_response
from .capsule_path import max_release_speed, path_term
from .ep_estimate import estimate_eta, noise_sigma_mc
from .fall import run_fall
from .fall_analysis import analyse_record
from .linear_analysis import linear_analysis as analyse
from .spectra import window

__all__ = ["leakage_factor", "noise_sigma_amplitude", "earth_gradient_estimate", "error_budget", "g_local"]


def g_local(altitude_m: float) -> float:
    """Earth's gravity GM/(R+h)² at the release altitude ``altitude_m`` [m], in m/s² (the EpViolation system's
    own value).

    Source: textbook closed form (Newton's law of gravitation).
    Tested in: tests/test_budget.py::test_earth_gradient_numbers
    """

    return local_gravity(altitude_m)


def leakage_factor(delta_f_hz, T_s: float, win: str = "hann", n: int = 4096) -> np.ndarray:
    """Fraction of a line's amplitude that a lock-in at f with window ``win`` over ``T_s`` picks up from a line
    at f + Δf: |Σ w_k e^{i 2π Δf t_k}| / Σ w_k (1 at Δf = 0), with n samples of the window over [0, T_s].
    ``delta_f_hz`` [Hz]: scalar or (m,); returns the same shape [1].

    Source: textbook closed form (spectral leakage of a window; continuous limits |sinc(ΔfT)| for the
    rectangular window, |sinc(d)|/|1 − d²| for Hann).
    Tested in: tests/test_budget.py::test_leakage_factor_closed_forms
    """

    w = window(win, n)
    t = np.linspace(0.0, T_s, n)
    d = np.atleast_1d(np.asarray(delta_f_hz, dtype=float))
    val = np.abs(np.exp(2j * np.pi * d[:, None] * t[None, :]) @ w) / w.sum()
    return val if np.ndim(delta_f_hz) else float(val[0])


def noise_sigma_amplitude(asd: float, sample_rate_hz: float, T_s: float, win: str = "hann2") -> float:
    """Standard error of one quadrature amplitude of a windowed least-squares sinusoid fit to white noise of
    one-sided ASD ``asd`` [unit/√Hz] sampled at ``sample_rate_hz`` [Hz] over ``T_s`` [s]: sqrt(S fs Σw²)/Σw
    [unit], S = asd² the one-sided PSD, w the window's n = T_s fs + 1 weights.

    Source: textbook closed form (covariance of weighted least squares in white noise).
    Tested in: tests/test_budget.py::test_noise_sigma_matches_monte_carlo
    """

    n = int(round(T_s * sample_rate_hz)) + 1
    w = window(win, n)
    return float(np.sqrt(asd**2 * sample_rate_hz * np.sum(w**2)) / np.sum(w))


def earth_gradient_estimate(cfg, package_I_x: float, package_I_t: float) -> dict:
    """Upper bound of the Earth-gradient content at f_s, 3 (GM/r³)|Δp_AB| sin θ [m/s²], with Δp_AB the CM
    separation of A and B and tan θ = I_t |ω_⊥| / (I_x ω_s) the nutation half-angle of the spin axis; also the
    2 f_s line's acceleration 1.5 (GM/r³)|Δp_⊥| (Δp_⊥: the part of Δp_AB across the spin axis).
    ``package_I_x``, ``package_I_t`` [kg m²]: the package moments about its CM; Δp_AB from the configured CM
    offsets in C [m]; ω_⊥ from ``release.rate_error_rad_s``.  Returns the numbers in SI (``theta`` in rad).

    Source: textbook closed form (the tidal tensor (GM/r³)(3 ẑẑᵀ − 1) of a point mass; the nutation
    half-angle of a torque-free axisymmetric body).
    Tested in: tests/test_budget.py::test_earth_gradient_numbers,
    tests/test_budget.py::test_earth_gradient_response_at_2fs_matches_closed_form (the 2 f_s line from two falls)
    and tests/test_budget.py::test_budget_short_fall_is_consistent (the fitted Earth term stays below the bound).
    """
    r = EARTH_RADIUS + cfg.simulation.altitude_m
    gm_r3 = EARTH_GM / r**3
    dp = np.asarray(cfg.detector.A.p_BoBcm_B_m) - np.asarray(cfg.detector.B.p_BoBcm_B_m)
    ws = 2 * np.pi * cfg.release.spin_rate_hz
    w_perp = float(np.hypot(cfg.release.rate_error_rad_s[1], cfg.release.rate_error_rad_s[2]))
    theta = float(np.arctan2(package_I_t * w_perp, package_I_x * ws))
    bound = 3.0 * gm_r3 * float(np.linalg.norm(dp)) * np.sin(theta)
    return {"gradient_1_per_s2": gm_r3, "cm_separation_m": float(np.linalg.norm(dp)), "nutation_angle_rad": theta,
            "accel_m_s2": bound, "accel_2fs_m_s2": 1.5 * gm_r3 * float(np.hypot(dp[1], dp[2]))}


def _term(name, accel_m_s2, gl, source, sigma_eta=None):
    return {"term": name, "accel_m_s2": float(accel_m_s2), "accel_g": float(accel_m_s2 / STANDARD_GRAVITY),
            "eta_equiv": float(accel_m_s2 / gl), "sigma_eta": sigma_eta, "source": source}


def pair_differential(cfg) -> dict:
    """The gravity engine's differential A − B P1 of the configured pair, as the gravity command reports it
    (``{"differential_P1_accel_g"}`` in g; :func:`eptest_drake.gravity.differential_P1`)."""
    g = cfg.gravity
    lumps = capsule_lumps(g.capsule)
    T = capsule_field(g, lumps)
    pair = pair_proof_masses(cfg.detector)
    a = proof_mass_gravity(g, pair["A"], "detector.A.shape", lumps, T)
    b = proof_mass_gravity(g, pair["B"], "detector.B.shape", lumps, T)
    return {"differential_P1_accel_g": differential_P1(a, b)[0]}


def error_budget(cfg, gravity_result: dict, progress=lambda m: None, modes=None) -> dict:
    """The budget on ``cfg``: runs three η = 0 falls (no gravity sources; + Earth gradient; + capsule gravity), and
    a fourth when the capsule moves relative to the detector (capsule gravity with the capsule at rest).

    ``gravity_result``: the JSON of ``eptest-drake gravity`` (for the differential P1 of the pair).
    Returns {"terms": [...], "leakage": [...], "total_linear_eta", "total_rss_eta", "goal_eta", "ok", ...}:
    accelerations in m/s² and g, η's dimensionless, the sensor noise in m/√Hz per channel.

    Source: paper "Conclusions" (the goal η = 5e-15 in ``budget.eta_goal``).
    Tested in: tests/test_budget.py::test_budget_short_fall_is_consistent (the totals, the noise term against a
    Monte Carlo of a plain sinusoid fit) and tests/test_budget.py::test_the_budget_page_quotes_the_default_budget
    (the 28 s default, against docs/budget.md).
    """

    sim = cfg.simulation
    gl = g_local(sim.altitude_m)
    f_s = cfg.release.spin_rate_hz
    T = sim.duration_s
    modes = analyse(cfg) if modes is None else modes
    response = accelerometer_response(cfg, f_s)

    lam = float(modes["precession"]["linearized_elastic_detector"]["body_frame_hz"])
    elastic = [(m.label, m.frequency_hz) for m in modes["spin"] if m.kind == "elastic"]

    def fall(label, capsule, earth):
        c = dataclasses.replace(cfg, simulation=dataclasses.replace(
            sim, eta=0.0, include_capsule_gravity=capsule, include_earth_gradient=earth))
        progress(f"budget: fall with {label}")
        return run_fall(c, progress=None)

    rec0 = fall("dynamics only", False, False)
    # the dynamics term and its lines are read from the noise-free differential (the noise is its own term)
    ana0 = analyse_record(cfg, dataclasses.replace(rec0, measured=rec0.gap), modes=modes, response=response)
    e0 = ana0["estimate"]

    def source_term(rec_on):
        # superposition: the difference of the two falls is the source's response alone, free of the large
        # dynamics lines; the same EP fit is applied to it
        diff = rec_on.measured[:, 2] - rec0.measured[:, 2]
        return estimate_eta(rec_on, response, f_s, lam, elastic=elastic, signal=diff)

    ee = source_term(fall("Earth's gravity gradient", False, True))
    ec = source_term(fall("capsule gravity", True, False))
    path = gravity_result.get("path") or path_term(cfg)
    moving = not path["at_rest"]
    ec_fixed = ec
    if moving:          # the same fall with the capsule at rest relative to the detector: the fixed-location term
        still = dataclasses.replace(sim.capsule_motion, profile="constant", table_times_s=[], table_accel_W_m_s2=[],
                                    release_velocity_K_m_s=[0.0, 0.0, 0.0], angular_velocity_W_rad_s=[0.0, 0.0, 0.0])
        cfg_still = dataclasses.replace(cfg, simulation=dataclasses.replace(
            sim, eta=0.0, include_capsule_gravity=True, include_earth_gradient=False, capsule_motion=still,
            capsule_accel_W_m_s2=[0.0, 0.0, 0.0]))
        progress("budget: fall with capsule gravity, the capsule at rest relative to the detector")
        rec_still = run_fall(cfg_still, progress=None)
        ec_fixed = estimate_eta(rec_still, response, f_s, lam, elastic=elastic,
                                signal=rec_still.measured[:, 2] - rec0.measured[:, 2])

    pre = modes["precession"]
    earth_cf = earth_gradient_estimate(cfg, pre["I_x_kg_m2"], pre["I_t_kg_m2"])
    a_grav = gravity_result["differential_P1_accel_g"] * STANDARD_GRAVITY
    s = cfg.sensor.white_noise_m_per_rthz
    resp_y = abs(response["y"])  # [m per m/s²]
    # the noise term through the estimator itself (Monte Carlo of the sensor's noise on the η = 0 fall); the
    # single-line formula is its lower bound
    s_ref = s if s > 0 else 1e-15
    progress("budget: readout-noise Monte Carlo through the EP fit")
    mc_ref = noise_sigma_mc(rec0, response, f_s, lam, s_ref, elastic=elastic,
                            corner_hz=cfg.sensor.flicker_corner_hz, seed=cfg.sensor.noise_seed)
    sigma_noise_eta = mc_ref if s > 0 else 0.0
    naive_eta_per_asd = noise_sigma_amplitude(np.sqrt(2.0), sim.sample_rate_hz, T) / resp_y / gl

    engine = (_term("capsule gravity (gravity engine, differential P1 of the pair)", a_grav, gl,
                    "eptest-drake gravity: differential_P1_accel_g") if not moving else
              _term("capsule gravity (gravity engine, differential P1 of the pair along the detector's path)",
                    path["path_accel_g"] * STANDARD_GRAVITY, gl,
                    "eptest-drake gravity: path.path_accel_g (EP fit of the differential along the path)"))
    terms = [
        engine,
        _term("capsule gravity in the Diagram (EP fit of its response, detector bodies)", ec.eta * gl, gl,
              "fall with MultipoleGravity on minus fall without, fitted", sigma_eta=float(ec.sigma)),
        _term("dynamics: release errors and CM offsets (EP fit of a fall with η = 0)", e0.eta * gl, gl,
              "fall with no gravity sources, η = 0", sigma_eta=float(e0.sigma)),
        _term("Earth's gravity gradient (EP fit of its response)", ee.eta * gl, gl,
              "fall with EarthGravityGradient on minus fall without, fitted", sigma_eta=float(ee.sigma)),
        _term("sensor noise (1 σ)", sigma_noise_eta * gl, gl,
              f"white readout noise {s:g} m/√Hz per channel, window hann2, T = {T:g} s",
              sigma_eta=float(sigma_noise_eta)),
    ]
    # the Diagram's capsule term duplicates the engine's for the detector bodies: count the larger once
    systematic = [abs(terms[0]["eta_equiv"]) if abs(terms[0]["eta_equiv"]) > abs(terms[1]["eta_equiv"])
                  else abs(terms[1]["eta_equiv"]), abs(terms[2]["eta_equiv"]), abs(terms[3]["eta_equiv"])]
    total_lin = float(sum(systematic) + sigma_noise_eta)
    total_rss = float(np.sqrt(sum(v**2 for v in systematic) + sigma_noise_eta**2))
    goal = cfg.budget.eta_goal
    remaining = goal - sum(systematic)
    # the fit adapts its nuisance lines to what it sees, so σ_η is not linear in the ASD: find the noise that
    # uses up what the goal leaves by a few fixed-point steps s ← s · remaining / σ_η(s)
    s_max, sig_at_max = s_ref, mc_ref
    if remaining > 0:
        for _ in range(3):
            s_max *= remaining / sig_at_max
            sig_at_max = noise_sigma_mc(rec0, response, f_s, lam, s_max, elastic=elastic,
                                        corner_hz=cfg.sensor.flicker_corner_hz, seed=cfg.sensor.noise_seed)
    else:
        s_max = 0.0

    # the capsule's term along the path against the fixed location, and the release speed the goal leaves room for
    others = sum(systematic[1:]) + sigma_noise_eta
    capsule_path = {
        "moving": moving, "profile": path["profile"], "travel_m": path["travel_m"],
        "engine_fixed_location_eta": float(a_grav / gl), "engine_path_eta": float(path["path_accel_g"] * STANDARD_GRAVITY / gl),
        "engine_path_max_eta": float(path["max_along_path_accel_g"] * STANDARD_GRAVITY / gl),
        # the engine's part along the EP template (signed, what the Diagram's fit estimates)
        "engine_fixed_location_in_phase_eta": float(path["fixed_location_fit"]["in_phase_g"] * STANDARD_GRAVITY / gl),
        "engine_path_in_phase_eta": float(path["path_fit"]["in_phase_g"] * STANDARD_GRAVITY / gl),
        "diagram_path_eta": float(ec.eta), "diagram_fixed_location_eta": float(ec_fixed.eta),
        "diagram_path_sigma_eta": float(ec.sigma), "diagram_fixed_location_sigma_eta": float(ec_fixed.sigma),
        "capsule_allowance_eta": float(goal - others),
        "max_release_speed": max_release_speed(cfg, limit_g=max(goal - others, 0.0) * gl / STANDARD_GRAVITY),
    }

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
        "noise_sigma_eta_at_max": float(sig_at_max), "noise_eta_per_asd_single_line": naive_eta_per_asd,
        "response_y_m_per_m_s2": resp_y, "capsule_path": capsule_path,
    }
