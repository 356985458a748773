"""Error budget at the signal frequency f_s (paper "Conclusions" and "Numerical cases"; docs/budget.md).

Each term is a differential acceleration at f_s [m/s² and g] and its equivalent η (the EP signal is η g_local
along W's vertical, so η_equiv = a / g_local), with its uncertainty σ and a stable ``key``:

1. ``capsule_engine``: the differential A − B P1 acceleration of the proof-mass pair from the gravity engine
   (:mod:`eptest_drake.engines.gravity`); σ: the series' truncation, the change when two more orders are included;
2. ``capsule_diagram``: the EP fit of the Diagram's response to the capsule's gravity (the difference of falls
   with it on and off, fitted with the dynamics fall's line frequencies);
3. ``dynamics``: the EP estimate of a fall with η = 0 and no gravity sources (release errors and CM offsets
   only) — what the rigid-body and elastic lines leave in the f_s fit;
4. ``earth_gradient``: the EP fit of the response to Earth's tidal field (difference of falls, frequencies
   pinned), its part independent of the spin phase (the 2 f_s line's and the nutation's leakage), beside its
   closed-form bound 3 (GM/r³)|Δp_AB| sin θ (θ: the nutation half-angle);
5. ``earth_gradient_tilt``: its first harmonic in the spin phase: Earth's gradient on the axial CM separation Δx
   once the release rate error tilts the spin axis by θ_v, closed form −3kΔx sin θ_v/g
   (:mod:`eptest_drake.model.earth_tilt`); zero at a release whose rate error is horizontal (the default);
6. ``noise``: σ_η of the EP fit for readout noise of ASD s [m/√Hz] on each electrode channel, by Monte Carlo of
   the sensor's own noise through the estimator on the η = 0 fall, beside the single-line bound;
7. ``common_mode``: the common-mode accelerations at f_s (the capsule's pull on the case relative to the proof
   masses, the residual drag) times the detector's common-mode-to-differential transfer, nominal and its 95 %
   over the ``common_mode.mismatch`` draws (:mod:`.common_mode`; a magnitude, counted as |Σ others| + it); the
   ``common_mode`` section holds the transfer, the Diagram's measurement of it at f_s (one more fall, a force
   on the case) and the matching each mismatch needs.

The simulated terms' σ combine the fit's σ (the noise at f_s, :func:`~eptest_drake.analysis.ep_estimate.
estimate_eta`) with their numerical error, the change of the term when the integrator step is halved (all three
falls are run at both steps).  A term below 3σ is not resolved: its value is its 95 % upper bound.

The capsule's term belongs to the detector's path when the capsule moves relative to it
(``simulation.capsule_motion``): the engine's term is then the EP fit of the pair's differential along the path
(:mod:`eptest_drake.analysis.capsule_path`), the Diagram's fall follows the path by itself, and ``capsule_path``
holds both beside their fixed-location values (one more fall with the capsule at rest) and the largest release
speed relative to the capsule for which the path's term fits in what the goal leaves after the other terms.

Over the releases (:mod:`.budget_releases`): the three falls run at three spin phases, which gives each simulated
term's first harmonic in the phase; with the terms' structure that gives every term at each of
``budget.release_draws`` draws of the campaign's release distribution, its 95 % quantile, its maximum and its
spread (a term's σ is never below that spread).

Totals: the signed sum of the systematic terms at the nominal release (the capsule counted once, the larger of
its two terms), its σ (the terms' fit and numerical σ and the noise in quadrature); the 95 % quantile over the
releases of the systematic sum, and the upper bound that decides the goal ``budget.eta_goal`` (paper: 5e-15):
that quantile + 1.96 σ; also the worst-case linear sum of the magnitudes and the RSS at the nominal release.
Terms from simulations use linear superposition: each source is a small perturbation, so its response is the
difference of two falls that are otherwise identical, and fitting that difference keeps the large dynamics lines
(and the fit's own floor on them) out of the term.
"""

import dataclasses

import numpy as np

from eptest_drake.config import ConfigError
from eptest_drake.model.constants import STANDARD_GRAVITY

from .accelerometer import template_response
from .budget_terms import (  # noqa: F401  (re-exported: the budget's closed forms)
    TERM_KEYS,
    Z95,
    earth_gradient_estimate,
    g_local,
    leakage_factor,
    make_term,
    noise_sigma_amplitude,
    pair_differential,
)
from .budget_releases import PHASE_OFFSETS_DEG, over_releases, tilt_requirement
from .capsule_path import max_release_speed, path_term
from .common_mode import common_mode_budget, diagram_transfer
from .ep_estimate import estimate_eta, noise_sigma_mc
from .fall import run_fall
from .fall_analysis import analyse_record, precession_line_hz, record_length_refusal
from .linear_analysis import linear_analysis as analyse

__all__ = ["leakage_factor", "noise_sigma_amplitude", "earth_gradient_estimate", "error_budget", "g_local",
           "pair_differential", "TERM_KEYS", "totals"]

#: the end of the budget's one-line refusal of a record too short to tell λ from f_s
BUDGET_REFUSAL = ": the budget would mean nothing"


def _phased(cfg, offset_deg: float):
    """``cfg`` with the spin phase moved by ``offset_deg`` [deg]."""
    return dataclasses.replace(cfg, release=dataclasses.replace(
        cfg.release, spin_phase_deg=float(cfg.release.spin_phase_deg) + float(offset_deg)))


def totals(terms: list, goal: float, rel: dict = None) -> dict:
    """The budget's totals from its ``terms`` (:func:`~eptest_drake.analysis.budget_terms.make_term` records,
    keyed as :data:`TERM_KEYS`): ``total_eta`` (signed sum of the capsule term of larger magnitude, dynamics,
    Earth's gradient's two parts and the common-mode term's magnitude), ``total_sigma_eta`` (their σ and the noise σ in quadrature), ``total_upper_95_eta``
    (|total| + 1.96 σ; with ``rel``, :func:`~.budget_releases.over_releases`, the 95 % quantile of the systematic
    sum over the releases + 1.96 σ, beside ``total_95_over_releases_eta``, ``nominal_total_upper_95_eta`` and the
    ``binding_term``), ``ok`` (that bound below ``goal``), the worst-case ``total_linear_eta`` (Σ |η̂| + σ_noise)
    and ``total_rss_eta``, and ``capsule_term_counted``.

    Source: textbook (independent errors in quadrature; the two-sided 95 % quantile of a Gaussian).
    Tested in: tests/test_budget.py::test_budget_short_fall_is_consistent
    """
    t = {x["key"]: x for x in terms}
    caps = max((t["capsule_engine"], t["capsule_diagram"]), key=lambda x: abs(x["eta_equiv"]))
    syst = [caps, t["dynamics"], t["earth_gradient"]] + [t[k] for k in ("earth_gradient_tilt", "common_mode") if k in t]
    noise = t["noise"]["sigma_eta"]
    total = float(sum(x["eta_equiv"] for x in syst))
    sig_key = "sigma_eta_fit_and_numerical" if rel is not None else "sigma_eta"
    sigma = float(np.sqrt(sum(x[sig_key] ** 2 for x in syst) + noise ** 2))
    upper = abs(total) + Z95 * sigma
    out = {}
    if rel is not None:          # the systematic sum at every drawn release: its 95 % quantile decides
        per = np.sum([rel["values"][x["key"]] for x in syst if x["key"] != "common_mode"], axis=0)
        if "common_mode" in t:   # a magnitude at independent mismatch draws: added to the others' magnitude
            per = np.abs(per) + rel["values"]["common_mode"]
        q95 = float(np.quantile(np.abs(per), 0.95))
        out = {"nominal_total_eta": total, "nominal_total_upper_95_eta": upper,
               "total_95_over_releases_eta": q95, "total_max_over_releases_eta": float(np.abs(per).max()),
               "binding_term": max(syst, key=lambda x: x["eta_95_over_releases"])["key"]}
        upper = q95 + Z95 * sigma
    return {"total_eta": total, "total_sigma_eta": sigma, "total_upper_95_eta": upper, "goal_eta": float(goal),
            "ok": bool(upper < goal), "capsule_term_counted": caps["key"], **out,
            "total_linear_eta": float(sum(abs(x["eta_equiv"]) for x in syst) + noise),
            "total_rss_eta": float(np.sqrt(sum(x["eta_equiv"] ** 2 for x in syst) + noise ** 2))}


def _falls(cfg, step_s, progress, phase_offset_deg=0.0):
    """The three η = 0 falls (no gravity sources; + Earth's gradient; + capsule gravity) at ``step_s``, the spin
    phase moved by ``phase_offset_deg``."""
    if phase_offset_deg:
        cfg = dataclasses.replace(cfg, release=dataclasses.replace(
            cfg.release, spin_phase_deg=float(cfg.release.spin_phase_deg) + float(phase_offset_deg)))
    sim = cfg.simulation
    out = {}
    for key, label, capsule, earth in (("dynamics", "dynamics only", False, False),
                                       ("earth", "Earth's gravity gradient", False, True),
                                       ("capsule", "capsule gravity", True, False)):
        c = dataclasses.replace(cfg, simulation=dataclasses.replace(
            sim, eta=0.0, include_capsule_gravity=capsule, include_earth_gradient=earth))
        at = f", phase +{phase_offset_deg:g} deg" if phase_offset_deg else ""
        progress(f"budget: fall with {label} (step {1e3 * step_s:g} ms{at})")
        out[key] = run_fall(c, progress=None, step_s=step_s)
    return out


def _estimates(cfg, recs, modes, response):
    """η estimates of the dynamics fall and of the two differences, the differences fitted with the dynamics
    fall's lines at its fitted frequencies."""
    f_s = cfg.release.spin_rate_hz
    rec0 = recs["dynamics"]
    # the dynamics term is read from the noise-free differential (the noise is its own term)
    ana0 = analyse_record(cfg, dataclasses.replace(rec0, measured=rec0.gap), modes=modes, response=response)
    e0 = ana0["estimate"]
    out = {"dynamics": e0, "analysis": ana0, "record": rec0}
    for key in ("earth", "capsule"):
        diff = recs[key].gap[:, 2] - rec0.gap[:, 2]
        out[key] = estimate_eta(recs[key], response, f_s, e0.precession_hz, signal=diff, pinned=e0)
    return out


def error_budget(cfg, gravity_result: dict, progress=lambda m: None, modes=None) -> dict:
    """The budget on ``cfg``: three η = 0 falls (no gravity sources; + Earth gradient; + capsule gravity), each at
    the configured step and at half of it, and a seventh when the capsule moves relative to the detector (capsule
    gravity with the capsule at rest).

    ``gravity_result``: the JSON of ``eptest-drake gravity`` (for the differential P1 of the pair).
    Returns ``{"terms": [...], "leakage": [...], "total_eta", "total_sigma_eta", "total_upper_95_eta",
    "goal_eta", "ok", ...}``: accelerations in m/s² and g, η's dimensionless, the sensor noise in m/√Hz per
    channel.  Raises :class:`~eptest_drake.config.ConfigError` if the record cannot tell λ from f_s
    (:func:`~eptest_drake.analysis.fall_analysis.record_length_refusal`).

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
    lam = precession_line_hz(cfg, modes)
    refusal = record_length_refusal(cfg, T, lam)
    if refusal:
        raise ConfigError(refusal + BUDGET_REFUSAL)
    response = template_response(cfg, f_s, lam)
    elastic = [(m.label, m.frequency_hz) for m in modes["spin"] if m.kind == "elastic"]
    # the nutation puts sidebands at f_s ± λ on every f_s signal: closer than 2 bins, the fit cannot hold them
    # apart from f_s and a term with sidebands (Earth's gradient) can be off by more than its σ
    sideband_warning = [] if T * lam >= 2.0 else [
        f"simulation.duration_s: in a {T:g} s record the sidebands f_s ± λ are {T * lam:.2g} bins from f_s (fewer "
        f"than 2, i.e. T < 2/λ = {2 / lam:.3g} s): the terms with sidebands (Earth's gradient) can be off by more "
        f"than their σ"]
    h = float(sim.simulator.max_step_size)
    E = _estimates(cfg, _falls(cfg, h, progress), modes, response)
    Eh = _estimates(cfg, _falls(cfg, 0.5 * h, progress), modes, response)
    # the same three falls at two more spin phases: each term's first harmonic in the phase (budget_releases)
    E_ph = [E] + [_estimates(_phased(cfg, off), _falls(cfg, h, progress, off), modes, response)
                  for off in PHASE_OFFSETS_DEG[1:]]
    e0, ana0 = E["dynamics"], E["analysis"]
    path = gravity_result.get("path") or path_term(cfg)
    moving = not path["at_rest"]
    ec_fixed = E["capsule"]
    if moving:          # the same fall with the capsule at rest relative to the detector: the fixed-location term
        still = dataclasses.replace(sim.capsule_motion, profile="constant", table_times_s=[], table_accel_W_m_s2=[],
                                    release_velocity_K_m_s=[0.0, 0.0, 0.0], angular_velocity_W_rad_s=[0.0, 0.0, 0.0])
        cfg_still = dataclasses.replace(cfg, simulation=dataclasses.replace(
            sim, eta=0.0, include_capsule_gravity=True, include_earth_gradient=False, capsule_motion=still,
            capsule_accel_W_m_s2=[0.0, 0.0, 0.0]))
        progress("budget: fall with capsule gravity, the capsule at rest relative to the detector")
        rec_still = run_fall(cfg_still, progress=None, step_s=h)
        ec_fixed = estimate_eta(rec_still, response, f_s, e0.precession_hz,
                                signal=rec_still.gap[:, 2] - E["record"].gap[:, 2], pinned=e0)

    pre = modes["precession"]
    earth_cf = earth_gradient_estimate(cfg, pre["I_x_kg_m2"], pre["I_t_kg_m2"])
    p1 = gravity_result["differential_P1_accel_g"]
    progress("budget: the gravity engine two orders further (its truncation)")
    p1_more = pair_differential(cfg, cfg.gravity.max_order + 2)["differential_P1_accel_g"]
    s = cfg.sensor.white_noise_m_per_rthz
    resp_y = abs(response["y"])  # [m per m/s²]
    # the noise term through the estimator itself (Monte Carlo of the sensor's noise on the η = 0 fall); the
    # single-line formula is its lower bound
    s_ref = s if s > 0 else 1e-15
    progress("budget: readout-noise Monte Carlo through the EP fit")
    rec_dyn = E["record"]
    mc_ref = noise_sigma_mc(rec_dyn, response, f_s, lam, s_ref, elastic=elastic,
                            corner_hz=cfg.sensor.flicker_corner_hz, seed=cfg.sensor.noise_seed)
    sigma_noise_eta = mc_ref if s > 0 else 0.0
    naive_eta_per_asd = noise_sigma_amplitude(np.sqrt(2.0), sim.sample_rate_hz, T) / resp_y / gl

    def sim_term(key, name, est, est_h, source):
        t = make_term(key, name, est.eta, gl, source, fit_sigma=est.sigma, numerical=abs(est.eta - est_h.eta))
        t["quadrature_eta"] = float(est.eta_quadrature)      # the part in quadrature with the EP signal
        return t

    terms = [
        make_term("capsule_engine", "capsule gravity (gravity engine, differential P1 of the pair)",
                  p1 * STANDARD_GRAVITY / gl, gl, "eptest-drake gravity: differential_P1_accel_g",
                  numerical=abs(p1_more - p1) * STANDARD_GRAVITY / gl) if not moving else
        make_term("capsule_engine",
                  "capsule gravity (gravity engine, differential P1 of the pair along the detector's path)",
                  path["path_accel_g"] * STANDARD_GRAVITY / gl, gl,
                  "eptest-drake gravity: path.path_accel_g (EP fit of the differential along the path); numerical "
                  "error: the fixed location's truncation scaled to the path's term",
                  numerical=abs(p1_more - p1) / max(abs(p1), 1e-300) * path["path_accel_g"] * STANDARD_GRAVITY / gl),
        sim_term("capsule_diagram", "capsule gravity in the Diagram (EP fit of its response, detector bodies)",
                 E["capsule"], Eh["capsule"], "fall with capsule gravity minus fall without, fitted with the "
                 "dynamics fall's line frequencies"),
        sim_term("dynamics", "dynamics: release errors and CM offsets (EP fit of a fall with η = 0)", e0,
                 Eh["dynamics"], "fall with no gravity sources, η = 0"),
        sim_term("earth_gradient", "Earth's gravity gradient, phase-independent part (EP fit of its response)",
                 E["earth"], Eh["earth"], "fall with Earth's gradient minus fall without, fitted with the dynamics "
                 "fall's line frequencies; its mean over three spin phases (the 2 f_s line's and the nutation's "
                 "leakage)"),
        make_term("earth_gradient_tilt", "Earth's gradient on the axial CM separation, release tilt of the spin axis",
                  0.0, gl, "the first harmonic in the spin phase of the Earth term (three falls), at the nominal "
                  "release; closed form -3 k dx sin(theta_v)/g in earth_gradient_tilt_closed_form"),
        make_term("noise", "sensor noise (1 σ)", sigma_noise_eta, gl,
                  f"white readout noise {s:g} m/√Hz per channel, window hann2, T = {T:g} s", sigma=sigma_noise_eta),
    ]
    progress("budget: common-mode rejection (closed form, its mismatch draws, one fall with a force on the case)")
    cm = common_mode_budget(cfg, gl, cfg.budget.release_draws)
    cm_diagram = diagram_transfer(cfg, reference=E["record"])
    cm.update({"diagram_cmrr_at_fs": abs(cm_diagram["transfer"][0]),
               "diagram_transfer_at_fs": [cm_diagram["transfer"][0].real, cm_diagram["transfer"][0].imag]})
    terms.append(make_term("common_mode", "common mode: the case's capsule pull and residual drag through the A/B "
                           "mismatch (nominal detector)", cm["eta_equiv"], gl,
                           "|T(f_s)| (m_C/M case pull + drag), T the closed-form common-mode transfer; 95 % over the "
                           "common_mode.mismatch draws in eta_95_over_releases", sigma=0.0))
    rel = over_releases(cfg, terms, E_ph, gl, mismatch_values=cm.pop("values"))
    tot = totals(terms, cfg.budget.eta_goal, rel)
    # the largest tolerable noise: q95 + 1.96 √(σ_syst² + σ_n²) = goal (q95: the systematic total's 95 % over the
    # releases); the fit adapts its nuisance lines to what it sees, so σ_η is not linear in the ASD: a few
    # fixed-point steps s ← s · σ_target / σ_η(s)
    sig_syst = float(np.sqrt(max(tot["total_sigma_eta"] ** 2 - sigma_noise_eta ** 2, 0.0)))
    room = (cfg.budget.eta_goal - tot["total_95_over_releases_eta"]) / Z95
    s_max, sig_at_max = s_ref, mc_ref
    if room > sig_syst:
        target = float(np.sqrt(room ** 2 - sig_syst ** 2))
        for _ in range(3):
            s_max *= target / sig_at_max
            sig_at_max = noise_sigma_mc(rec_dyn, response, f_s, lam, s_max, elastic=elastic,
                                        corner_hz=cfg.sensor.flicker_corner_hz, seed=cfg.sensor.noise_seed)
    else:
        s_max = 0.0

    # the capsule's term along the path against the fixed location, and the release speed the goal leaves room
    # for: the goal less the 95 % upper bound of the other terms (over the releases)
    t = {x["key"]: x for x in terms}
    oth = ("dynamics", "earth_gradient", "earth_gradient_tilt")
    per = np.abs(np.sum([rel["values"][k] for k in oth], axis=0)) + rel["values"]["common_mode"]
    others = float(np.quantile(per, 0.95)) + Z95 * float(np.sqrt(
        sum(t[k]["sigma_eta_fit_and_numerical"] ** 2 for k in oth) + sigma_noise_eta ** 2))
    goal = cfg.budget.eta_goal
    ec = E["capsule"]
    capsule_path = {
        "moving": moving, "profile": path["profile"], "travel_m": path["travel_m"],
        "engine_fixed_location_eta": float(p1 * STANDARD_GRAVITY / gl),
        "engine_path_eta": float(path["path_accel_g"] * STANDARD_GRAVITY / gl),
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
        "terms": terms, **tot, "verdict": ("met" if tot["ok"] else "NOT met"), "releases": rel["summary"],
        "earth_gradient_tilt_closed_form": rel["tilt_closed_form"], "tilt_requirement": tilt_requirement(cfg),
        "warnings": sideband_warning + list(ana0["warnings"]), "integrator_damping": ana0["integrator_damping"],
        "leakage": leak, "leakage_window": win, "record_length_s": T,
        "step_s": {"coarse": h, "fine": 0.5 * h},
        "earth_gradient_closed_form": {**earth_cf, "eta_equiv": earth_cf["accel_m_s2"] / gl},
        "max_sensor_noise_m_per_rthz": float(s_max), "g_local_m_s2": gl,
        "noise_sigma_eta_at_max": float(sig_at_max), "noise_eta_per_asd_single_line": naive_eta_per_asd,
        "response_y_m_per_m_s2": resp_y, "capsule_path": capsule_path, "common_mode": cm,
    }
