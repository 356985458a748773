"""``eptest-drake noise``: the instrument's noise model at the signal frequency, no fall run (``docs/noise.md``):
the differential channel's ASD at f_s with its parts (readout, each proof mass's Brownian force), and the Q as it
acts — the configured Q of the mode f_1, each elastic mode's Q under the stiffness-proportional damping and the
Q that sets the Brownian level at f_s.  The noise section is taken as active (the levels a noisy fall would have,
whatever ``noise.active`` says).

Writes ``noise.json`` (what ``--json`` prints) and ``fig_noise_asd.png`` (the model ASD and its parts).
"""

from __future__ import annotations

import copy
from pathlib import Path

from eptest_drake.model.noise import differential_noise_asd, effective_quality_factors, instrument_config

from .. import jsonio
from .campaign_figures import asd_figure

__all__ = ["compute", "run"]


def compute(cfg) -> tuple:
    """``{"f_s_hz", "noise_active", "total_m_s2_per_rthz_at_fs", "total_g_per_rthz_at_fs",
    "readout_m_s2_per_rthz_at_fs", "thermal_A_m_s2_per_rthz_at_fs", "thermal_B_m_s2_per_rthz_at_fs",
    "quality_factors"}`` (the campaign's ``noise`` section's keys; :func:`~eptest_drake.model.noise.
    effective_quality_factors`) and the configuration the levels are for, writing nothing."""
    c = cfg
    if not cfg.noise.active:
        c = copy.deepcopy(cfg)
        c.noise.active = True
        c.sensor.white_noise_m_per_rthz = 0.0          # the noise section's readout is the one home when active
    icfg = instrument_config(c)
    f_s = float(cfg.release.spin_rate_hz)
    asd = differential_noise_asd(icfg, [f_s])
    return {"f_s_hz": f_s, "noise_active": bool(cfg.noise.active),
            "total_m_s2_per_rthz_at_fs": float(asd["total_m_s2"][0]),
            "total_g_per_rthz_at_fs": float(asd["total_g"][0]),
            "readout_m_s2_per_rthz_at_fs": float(asd["readout_m_s2"][0]),
            "thermal_A_m_s2_per_rthz_at_fs": float(asd["thermal_A_m_s2"][0]),
            "thermal_B_m_s2_per_rthz_at_fs": float(asd["thermal_B_m_s2"][0]),
            "quality_factors": effective_quality_factors(c, f_s)}, icfg


def run(cfg, out_dir, progress=lambda m: None) -> dict:
    """Compute (:func:`compute`), write ``noise.json`` and ``fig_noise_asd``, return the JSON-able dict."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    res, icfg = compute(cfg)
    jsonio.write(out_dir / "noise.json", res, cfg)
    fig = asd_figure(icfg, out_dir)
    q = res["quality_factors"]
    progress(f"noise: {res['total_g_per_rthz_at_fs']:.3g} g/rtHz at f_s; Q {q['configured']['A']:.3g} at "
             f"f_1 = {q['configured']['mode_hz']:.4g} Hz, the Brownian level's Q {q['brownian_at_fs']['A']:.3g}; "
             f"wrote {out_dir}/noise.json, {fig}")
    return res
