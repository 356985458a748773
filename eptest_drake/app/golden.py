"""Golden file of the headline numbers: each paper number, ours, the tolerance, where it comes from.

The file (``eptest_drake/data/golden_headline.json``) is what CI compares against: ``tests/test_golden.py`` recomputes
every number on the embedded default and fails, naming the number, when one drifts beyond its tolerance from
the stored value, or when ours leaves the paper's band.  Regenerate it (and review the diff) with

    eptest-drake golden --write eptest_drake/data/golden_headline.json

Each entry: ``name``, ``unit``, ``ours`` (the stored value), ``drift_rel`` (allowed relative drift of ours),
``allowed_range`` (optional ``[low, high]``: ours is compared within it instead of by ``drift_rel``; for an
integer derived from a noisy statistic), ``paper`` (the paper's value or bound, or null), ``paper_check`` (``"rel"``: |ours/paper − 1| ≤ paper_tol;
``"below"``: ours < paper; ``"above"``: ours > paper; null: no paper comparison), ``paper_tol``, ``source``.
"""

import json
import math
import os
import tempfile
from importlib import resources
from pathlib import Path

from eptest_drake.config import ConfigError, default_config

from .commands.campaign import run as run_campaign
from .commands.gravity import run as run_gravity
from .commands.modes import run as run_modes
from .commands.similarity import run as run_similarity
from .commands.simulate import run as run_simulate
from eptest_drake.analysis.campaign_stats import Z95, falls_needed

from .outputs import probe_writable, write_text

__all__ = ["headline_numbers", "headline_from_results", "compute_results", "write_golden", "compare_to_golden",
           "load_golden", "check_writable", "DEFAULT_PATH"]

#: The golden file, shipped as package data (``eptest_drake/data/golden_headline.json``), so an installed
#: (non-editable) package finds it too.
DEFAULT_PATH = Path(str(resources.files("eptest_drake") / "data" / "golden_headline.json"))


def load_golden(path=None) -> list[dict]:
    """The stored headline numbers (the shipped golden file unless ``path`` is given)."""
    if path is None:
        return json.loads((resources.files("eptest_drake") / "data" / "golden_headline.json").read_text("utf-8"))
    return json.loads(Path(path).read_text(encoding="utf-8"))


def _gravity_numbers(res):
    grav, req = res["gravity"], res["similarity"]["requirements"]
    p1 = [r["P1_accel_g"] for r in grav["orders"]]
    src = "eptest-drake gravity / similarity on the embedded default"
    return [
        dict(name="monopole P1 accel at worst location", unit="g", ours=p1[0], drift_rel=1e-9,
             paper=None, paper_check=None, paper_tol=None, source=src),
        dict(name="hexadecapole P1 accel, 1 kg equal-moment cylinder", unit="g", ours=p1[4],
             drift_rel=1e-9, paper=1e-16, paper_check="below", paper_tol=None,
             source="paper 'Similarity analysis': hexadecapole of a 1 kg proof mass < 1e-16 g"),
        dict(name="differential A-B P1 accel (dumbbell vs hollow cylinder)", unit="g",
             ours=grav["differential_P1_accel_g"], drift_rel=1e-9, paper=None, paper_check=None, paper_tol=None,
             source=src),
        dict(name="largest proof-mass size (bounding diameter)", unit="m",
             ours=req["max_size"]["limiting"]["max_size_m"], drift_rel=1e-9, paper=0.10, paper_check=None,
             paper_tol=None, source="paper Conclusions (a): 'smaller than a characteristic size of about 10 cm'; "
             "ours is 1.5x larger: a documented difference (capsule model, size definition; docs/gravity.md)"),
        dict(name="tolerable delta L / L", unit="1", ours=req["delta_L_over_L"]["tolerance"], drift_rel=1e-6,
             paper=1e-4, paper_check="above", paper_tol=None,
             source="paper Conclusions (b): 1e-4 is sufficient, so our computed limit must be looser"),
        dict(name="tolerable second-moment mismatch (paper's delta M / M)", unit="1",
             ours=req["second_moment_mismatch"]["tolerance"], drift_rel=1e-6, paper=1e-4, paper_check="above",
             paper_tol=None, source="paper Conclusions (c): 1e-4 is sufficient"),
    ]


def _modes_numbers(res):
    modes = res["modes"]
    by_label = {}
    for m in modes["modes"]:
        by_label.setdefault(m["label"], m["frequency_hz"])
    pre = modes["precession"]
    return [
        dict(name="differential torsion mode", unit="Hz", ours=by_label["differential torsion"], drift_rel=1e-6,
             paper=2.999, paper_check="rel", paper_tol=1e-3, source="paper 'Numerical cases', Figure 9"),
        dict(name="common torsion mode", unit="Hz", ours=by_label["common torsion"], drift_rel=1e-6,
             paper=3.486, paper_check="rel", paper_tol=1e-3, source="paper 'Numerical cases', Figure 9"),
        dict(name="body-frame precession frequency", unit="Hz", ours=pre["body_frame_hz"], drift_rel=1e-6,
             paper=None, paper_check=None, paper_tol=None, source="eptest-drake modes (formula = linearisation)"),
        dict(name="inertial nutation frequency", unit="Hz", ours=pre["inertial_nutation_hz"], drift_rel=1e-6,
             paper=None, paper_check=None, paper_tol=None, source="eptest-drake modes"),
    ]


def _simulate_numbers(res):

    sim = res["simulate"]
    per_deg_s = sim["peak_dy_m"] / math.degrees(sim["release_rate_error_rad_s"])
    rows = [
        dict(name="EP estimate of a fall with eta = 0 (all release errors and gravity sources on)", unit="1",
             ours=sim["eta_estimate"], drift_rel=1e-3, paper=None, paper_check=None, paper_tol=None,
             source="eptest-drake simulate; the systematic floor of the design (see docs/budget.md)"),
        dict(name="end of scale for which the paper's 0.1 deg/s is the rate-error limit", unit="m",
             ours=0.1 * per_deg_s, drift_rel=1e-4, paper=None, paper_check=None, paper_tol=None,
             source="paper 'Numerical cases' (rate errors below about 0.1 deg/s); ours: peak |y_A - y_B| of "
             "the default fall per deg/s of rate error (linear, sweeps exponent 1.001) times 0.1 deg/s"),
    ]
    lam = [p for p in sim["peaks"] if p["label"] == "λ"]  # resolved only in records longer than ~1/λ
    if lam:
        rows[:0] = [
            dict(name="simulated precession line frequency", unit="Hz", ours=lam[0]["frequency_hz"],
                 drift_rel=1e-7, paper=None, paper_check=None, paper_tol=None,
                 source=f"eptest-drake simulate ({sim['duration_s']:.3g} s fall), line λ"),
            dict(name="simulated precession line amplitude in y_A - y_B", unit="m", ours=lam[0]["amplitude_m"],
                 drift_rel=1e-4, paper=None, paper_check=None, paper_tol=None,
                 source="eptest-drake simulate; x_CMA = 1e-6 m, omega_y = 1e-2 rad/s"),
        ]
    return rows


def _map_numbers(res):
    grav = res["gravity"]
    m, speed = grav.get("map"), grav.get("max_release_speed")
    rows = []
    if m is not None:
        rows.append(dict(name="worst differential A-B P1 accel over the capsule's interior map", unit="g",
                         ours=m["worst_differential_P1_accel_g"], drift_rel=1e-4, paper=None, paper_check=None,
                         paper_tol=None, source="eptest-drake gravity: map over the accessible volume (the case "
                         "inside the capsule; slices refined by SLSQP); the assumed location's value is the "
                         "differential above"))
    if speed is not None:
        rows.append(dict(name="largest release speed relative to the capsule (the case within the accessible "
                         "volume, term within its allocation)", unit="m/s", ours=speed["min_speed_m_s"], drift_rel=3e-3, paper=None,
                         paper_check=None, paper_tol=None,
                         source="eptest-drake gravity: max_release_speed (bisection to 1e-3, over ±Kx, ±Ky, ±Kz)"))
    return rows


#: Allowed relative drift of the campaign's statistical rows across machines.  Measured: the same commit and
#: seeds on two machines of one kind gave a per-fall σ 4.98 % and an η_95 4.7 % apart; perturbing the drawn rate
#: errors by 1e-15 relative (``campaign.rate_error_deg_s.mean`` × (1 + k·1e-15), k = 1..3) moved them by 1.2-1.3 %
#: on one machine (tests/test_golden.py::test_campaign_rows_hold_under_a_rounding_level_perturbation, slow).
#: 8 noisy falls' Birge-scaled σ amplify rounding-level differences of the forces (each fall's line fit refines
#: its nuisance frequencies); three times the largest measured difference.
CAMPAIGN_STAT_DRIFT = 0.15


def falls_needed_range(cp: dict, drift: float = CAMPAIGN_STAT_DRIFT) -> list:
    """[low, high]: the falls the goal needs (:func:`~eptest_drake.analysis.campaign_stats.falls_needed`) with
    the per-fall σ at (1 − drift) and (1 + drift) times the campaign's, the bias as computed; an integer derived
    from a noisy statistic is compared within that range, not exactly.  0 stands for "not reachable"."""
    sigma_1, bias = cp["statistical"]["per_fall_sigma_eta"], cp["systematic"]["eta_bias"]
    max_falls = max(int(cp.get("max_falls") or 1000), 1)
    q = float(cp.get("eta_95_quantile", Z95))
    out = [falls_needed(cp["goal_eta"], sigma_1 * f, bias, max_falls, q) for f in (1.0 - drift, 1.0 + drift)]
    return [float(n or 0) for n in out]


def _campaign_numbers(res):
    cp = res.get("campaign")
    if cp is None:
        return []
    dur = cp["falls"][0]["duration_s"] if cp.get("falls") else 0.0
    src = (f"eptest-drake campaign ({cp['n_falls']} falls of {dur:.3g} s, the instrument's noise "
           f"{'on' if cp.get('noise_on', True) else 'off'}; docs/noise.md)")
    stat_drift = CAMPAIGN_STAT_DRIFT
    return [
        dict(name="instrument noise of the differential channel at f_s (model)", unit="g/rtHz",
             ours=cp["noise"]["total_g_per_rthz_at_fs"], drift_rel=1e-9, paper=None, paper_check=None,
             paper_tol=None, source="docs/noise.md; the class of GReAT (Iafolla et al., Mem. SAIt 2008): about "
             "1e-14 g/rtHz"),
        dict(name="campaign: per-fall sigma of eta (statistical part)", unit="1",
             ours=cp["statistical"]["per_fall_sigma_eta"], drift_rel=stat_drift, paper=None, paper_check=None,
             paper_tol=None, source=src),
        dict(name="campaign: eta reached at 95 % confidence", unit="1", ours=cp["eta_95"], drift_rel=stat_drift,
             paper=5e-15, paper_check="below", paper_tol=None,
             source=src + "; the goal eta = 5e-15 at 95 % (GiZero, AIP Conf. Proc. 1998)"),
        dict(name="campaign: falls the goal needs", unit="falls", ours=float(cp["falls_needed_for_goal"] or 0),
             drift_rel=1.0, allowed_range=falls_needed_range(cp), paper=None, paper_check=None, paper_tol=None,
             source=src + "; 0: the goal cannot be reached within campaign.max_falls; compared within "
             "allowed_range, the falls needed with the per-fall sigma moved by its allowed drift"),
    ]


#: The groups of headline numbers: each takes the analyses' JSON results ({"gravity": .., "similarity": ..,
#: "modes": ..}) and returns its rows.  The report builds its paper-vs-ours table from the same functions.
GROUPS = {"gravity": _gravity_numbers, "modes": _modes_numbers, "simulate": _simulate_numbers, "map": _map_numbers,
          "campaign": _campaign_numbers}

#: The commands whose results the headline numbers need, in the order they run.
NEEDS = ("gravity", "similarity", "modes", "simulate", "campaign")


def headline_from_results(results: dict) -> list[dict]:
    """Headline rows from already computed results (the JSON dicts the commands return)."""
    out = []
    for group in GROUPS.values():
        out.extend(group(results))
    return out


def compute_results(cfg, out_dir, needs=NEEDS) -> dict:
    """Run the commands ``needs`` (default :data:`NEEDS`) on ``cfg`` into ``out_dir``; their JSON results by
    name."""
    runners = {"gravity": run_gravity, "similarity": run_similarity, "modes": run_modes,
               "simulate": lambda c, d: run_simulate(c, d, progress=lambda m: None),
               "campaign": lambda c, d: run_campaign(c, d, progress=None)}
    unknown = sorted(set(needs) - set(NEEDS))
    if unknown:
        raise ValueError(f"headline numbers: no command {unknown[0]!r} (known: {', '.join(NEEDS)})")
    return {name: runners[name](cfg, Path(out_dir)) for name in NEEDS if name in needs}


def headline_numbers(cfg=None, needs=NEEDS) -> list[dict]:
    """Recompute the headline numbers of the commands ``needs`` (default: all of :data:`NEEDS`) on ``cfg``
    (default: the embedded default)."""
    cfg = default_config() if cfg is None else cfg
    with tempfile.TemporaryDirectory() as tmp:
        return headline_from_results(compute_results(cfg, tmp, needs))


def check_writable(path) -> Path:
    """``golden --write PATH`` is checked before the (minutes-long) computation: PATH must not be a directory
    and its directory must exist and be writable.  Raises :class:`ConfigError` naming ``--write``."""
    p = Path(str(path))
    if not str(path).strip():
        raise ConfigError("--write: must name a file, got an empty path")
    if p.is_dir():
        raise ConfigError(f"--write: {p} is a directory; name the JSON file to write")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"--write: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"--write: the directory {parent} is not writable")
    probe_writable(parent, option="--write")
    return p


def write_golden(path=DEFAULT_PATH, cfg=None) -> list[dict]:
    """Recompute and write the golden file (sorted, one entry per line block, for a readable diff), through a
    temporary file in the same directory and a rename."""
    p = check_writable(path)
    rows = headline_numbers(cfg)
    write_text(p, json.dumps(rows, indent=1, sort_keys=True) + "\n", option="--write")
    return rows


def compare_to_golden(current: list[dict], golden: list[dict]) -> list[str]:
    """Messages for every number that drifted beyond its tolerance, left the paper's band, or is missing."""
    msgs = []
    cur = {r["name"]: r for r in current}
    for gold in golden:
        name = gold["name"]
        if name not in cur:
            msgs.append(f"{name}: no longer computed")
            continue
        ours = cur[name]["ours"]
        ref = gold["ours"]
        rng = gold.get("allowed_range")
        if rng is not None:
            if not rng[0] <= ours <= rng[1]:
                shown = "unreachable (0)" if gold["unit"] == "falls" and ours == 0 else f"{ours:.10g} {gold['unit']}"
                msgs.append(f"{name}: {shown} is outside the golden range [{rng[0]:g}, {rng[1]:g}]")
        elif abs(ours - ref) > gold["drift_rel"] * abs(ref):
            msgs.append(f"{name}: {ours:.10g} {gold['unit']} drifted from the golden {ref:.10g} "
                        f"(allowed {gold['drift_rel']:g} relative)")
        check, paper = gold["paper_check"], gold["paper"]
        if check == "rel" and abs(ours / paper - 1) > gold["paper_tol"]:
            msgs.append(f"{name}: {ours:.6g} is not within {gold['paper_tol']:g} of the paper's {paper:g}")
        elif check == "below" and not ours < paper:
            msgs.append(f"{name}: {ours:.6g} is not below the paper's bound {paper:g}")
        elif check == "above" and not ours > paper:
            msgs.append(f"{name}: {ours:.6g} is not above the paper's {paper:g}")
    return msgs
