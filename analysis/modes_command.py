"""``eptest-drake modes``: natural frequencies (Figure 9), gyroscopic spectrum at spin, precession and
commensurability of the default (or configured) detector; ``eptest-drake bench modes``: timings.

Outputs in ``out_dir``: ``fig9_modes.png`` (modes at rest and at steady spin, with labels; f_s, 2 f_s and λ
marked), ``modes.json`` (everything, including mode shapes and every line), ``modes.csv`` (one row per mode,
rest and spin), ``lines.csv`` (the commensurability table).
"""

from __future__ import annotations

import csv
import json
import pathlib
import time

import numpy as np

from eptest_drake.config import ConfigError

__all__ = ["run", "bench", "analyse"]

TWO_PI = 2.0 * np.pi


def analyse(cfg) -> dict:
    """Compute everything ``run`` reports (no files): plant, linearisations at rest and at steady spin, modes,
    precession (formula, rigid-package and elastic linearisations), commensurability, checks."""
    from eptest_drake.analysis.commensurability import commensurability
    from eptest_drake.analysis.linearize import linearize_detector
    from eptest_drake.analysis.modes import PAPER_TORSION_HZ, modes_at_rest, modes_at_spin, stiffness_matrix, torsion_pair
    from eptest_drake.analysis.precession import (package_precession, precession_from_linearization,
                                                  rigid_package_precession)
    from eptest_drake.systems.plant import build_detector_plant, release_state, steady_spin_state

    f_s = float(cfg.release.spin_rate_hz)
    ws = TWO_PI * f_s
    dp = build_detector_plant(cfg.detector)
    lin0 = linearize_detector(dp, steady_spin_state(dp, 0.0))
    rest = modes_at_rest(lin0)
    lin = linearize_detector(dp, release_state(dp, cfg.release, steady=True))
    spin = modes_at_spin(lin, "body")

    formula = package_precession(dp, ws)
    if formula.spinner == "intermediate-axis":
        raise ConfigError(f"detector.C.inertia_kg_m2: the package spins about its intermediate principal axis "
                          f"(I_x = {formula.I_x:.4g} kg m^2 between the transverse moments): unstable, no precession")
    try:
        rigid = rigid_package_precession(cfg.detector, ws)
        elastic = precession_from_linearization(lin)
    except RuntimeError:
        from eptest_drake.systems.plant import package_inertia

        c = float(np.linalg.norm(package_inertia(dp).p_CoScm_C_m))
        raise ConfigError(f"detector: no rigid-body precession mode could be told apart in the linearisation at "
                          f"spin; the package CM is {c:.3g} m from Co, where rigid and elastic shapes mix (tested "
                          f"to 0.19 m; see detector.C.p_BoBcm_B_m)") from None
    elastic_lines = [(m.label, m.frequency_hz) for m in spin if m.kind == "elastic"]
    comm = commensurability(f_s, elastic["body_frame_rad_s"] / TWO_PI, elastic_lines, cfg.modes,
                            exact_precession_hz=formula.body_frame_hz)

    pair = torsion_pair(rest)
    _, asym = stiffness_matrix(lin0)
    ev = np.linalg.eigvals(lin.A_body)
    checks = {
        "rigid_body_modes_at_rest": sum(m.kind == "rigid-body" for m in rest),
        "stiffness_asymmetry_rel": asym,
        "max_real_part_at_spin_1_per_s": float(ev.real.max()),
        "spectral_radius_at_spin_1_per_s": float(np.abs(ev).max()),
        "paper_torsion_hz": {"differential torsion": PAPER_TORSION_HZ[0], "common torsion": PAPER_TORSION_HZ[1]},
        "torsion_rel_error": {k: pair[k] / p - 1.0 for k, p in zip(("differential torsion", "common torsion"),
                                                                   PAPER_TORSION_HZ) if k in pair},
    }
    prec = {
        "body_frame_hz": formula.body_frame_hz,
        "inertial_nutation_hz": formula.inertial_nutation_hz,
        "spinner": formula.spinner,
        "direction": formula.direction,
        "spin_hz": f_s,
        "I_x_kg_m2": formula.I_x, "I_t_kg_m2": formula.I_t,
        "ratio_to_fs": formula.body_frame_hz / f_s,
        "linearized_rigid_package": {"body_frame_hz": rigid["body_frame_rad_s"] / TWO_PI,
                                     "inertial_nutation_hz": rigid["inertial_nutation_rad_s"] / TWO_PI,
                                     "direction": rigid["direction"]},
        "linearized_elastic_detector": {"body_frame_hz": elastic["body_frame_rad_s"] / TWO_PI,
                                        "inertial_nutation_hz": elastic["inertial_nutation_rad_s"] / TWO_PI,
                                        "direction": elastic["direction"]},
    }
    return {"dp": dp, "lin_rest": lin0, "lin_spin": lin, "rest": rest, "spin": spin, "precession": prec,
            "commensurability": comm, "checks": checks, "torsion": pair}


def _summary(res: dict) -> dict:
    comm = res["commensurability"]
    short = {k: v for k, v in comm.items() if k not in ("lines",)}
    short["flagged"] = comm["flagged"][:20]
    return {
        "modes": [{"frequency_hz": m.frequency_hz, "label": m.label} for m in res["rest"]],
        "modes_at_spin": [{"frequency_hz": m.frequency_hz, "label": m.label, "growth_rate_1_per_s":
                           float(m.eigenvalue.real)} for m in res["spin"]],
        "precession": res["precession"],
        "commensurability": short,
        "torsion_hz": res["torsion"],
        "checks": res["checks"],
    }


def _figure(res: dict, path: pathlib.Path, f_s: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lam = res["precession"]["body_frame_hz"]
    panels = [("at rest", res["rest"]), (f"at steady spin {f_s:g} Hz (spinning frame)", res["spin"])]
    fig, axes = plt.subplots(1, 2, figsize=(13, 7), constrained_layout=True)
    for ax, (title, modes) in zip(axes, panels):
        shown = [m for m in modes if m.frequency_hz > 1e-6]
        n0 = len(modes) - len(shown)
        ys = np.arange(len(shown))
        cols = ["tab:blue" if m.kind == "elastic" else "tab:gray" for m in shown]
        ax.scatter([m.frequency_hz for m in shown], ys, c=cols, zorder=3)
        for y, m in zip(ys, shown):
            ax.hlines(y, 1e-2, m.frequency_hz, color="0.85", lw=0.8, zorder=1)
        ax.set_yticks(ys, [f"{m.label}  ({m.frequency_hz:.5g} Hz)" for m in shown], fontsize=8)
        ax.set_xscale("log")
        ax.set_xlim(2e-2, 100)
        for f, name, ls in ((f_s, "f_s", "--"), (2 * f_s, "2 f_s", ":"), (lam, "λ", "-.")):
            ax.axvline(f, color="tab:red", ls=ls, lw=1)
            ax.text(f, 0.5, f" {name} = {f:.4g} Hz", color="tab:red", fontsize=8, rotation=90, va="center",
                    ha="right", transform=ax.get_xaxis_transform())
        ax.set_xlabel("frequency [Hz]")
        ax.set_title(f"Natural frequencies {title}\n(+{n0} rigid-body modes at 0 Hz)", fontsize=10)
        ax.grid(True, which="both", axis="x", alpha=0.3)
    fig.suptitle("Figure 9 — detector natural frequencies (paper: 2.999 Hz differential, 3.486 Hz common torsion)")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(cfg, out_dir: pathlib.Path, analysis: dict | None = None) -> dict:
    """Compute modes, precession and commensurability for ``cfg`` (a :class:`~eptest_drake.config.Config`),
    write ``fig9_modes.png``, ``modes.json``, ``modes.csv`` and ``lines.csv`` in ``out_dir``, and return the
    JSON-able summary ``{"modes": [{"frequency_hz", "label"}, ...] (at rest), "modes_at_spin": [...],
    "precession": {"body_frame_hz", "inertial_nutation_hz", "spinner", "direction", ...},
    "commensurability": {"ok", "closest_bins", "paper_condition", ...}, "torsion_hz", "checks"}``."""
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    res = analyse(cfg) if analysis is None else analysis
    summary = _summary(res)
    full = dict(summary)
    full["modes"] = [m.to_dict() for m in res["rest"]]
    full["modes_at_spin"] = [m.to_dict() for m in res["spin"]]
    full["commensurability"] = res["commensurability"]
    (out_dir / "modes.json").write_text(json.dumps(full, indent=1, default=float, ensure_ascii=False),
                                        encoding="utf-8")
    with open(out_dir / "modes.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["state", "index", "frequency_hz", "label", "kind", "growth_rate_1_per_s", "relative_energy"])
        for state, modes in (("rest", res["rest"]), ("spin", res["spin"])):
            for i, m in enumerate(modes):
                w.writerow([state, i, f"{m.frequency_hz:.9g}", m.label, m.kind, f"{m.eigenvalue.real:.3g}",
                            f"{m.energy['relative']:.3g}"])
    with open(out_dir / "lines.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["name", "frequency_hz", "order", "dist_fs_hz", "bins_fs", "dist_2fs_hz", "bins_2fs", "flagged"])
        for l in res["commensurability"]["lines"]:
            w.writerow([l["name"], f"{l['frequency_hz']:.9g}", l["order"], f"{l['dist_fs_hz']:.6g}",
                        f"{l['bins_fs']:.4g}", f"{l['dist_2fs_hz']:.6g}", f"{l['bins_2fs']:.4g}", l["flagged"]])
    _figure(res, out_dir / "fig9_modes.png", float(cfg.release.spin_rate_hz))
    return summary


def _time_once(cfg, copies: int) -> dict:
    from eptest_drake.analysis.linearize import linearize_detector
    from eptest_drake.analysis.modes import modes_at_rest, modes_at_spin
    from eptest_drake.systems.plant import build_detector_plant, steady_spin_state

    t0 = time.perf_counter()
    dp = build_detector_plant(cfg.detector, copies=copies)
    t1 = time.perf_counter()
    lin0 = linearize_detector(dp, steady_spin_state(dp, 0.0))
    lin = linearize_detector(dp, steady_spin_state(dp, TWO_PI * cfg.release.spin_rate_hz))
    t2 = time.perf_counter()
    rest = modes_at_rest(lin0)
    spin = modes_at_spin(lin, "body")
    t3 = time.perf_counter()
    return {"build_s": t1 - t0, "linearize_s": t2 - t1, "eigen_s": t3 - t2, "total_s": t3 - t1,
            "num_states": int(dp.plant.num_multibody_states()), "num_modes": len(rest) + len(spin)}


def bench(cfg, repeats: int = 3) -> dict:
    """Time linearisation (at rest and at spin) plus eigen-analysis of the default plant and of a plant holding
    10 detectors (30 bodies), best of ``repeats``; plant building is timed separately.  Returns
    ``{"default_s", "ten_detectors_s", "ratio_ten_vs_default", "target_default_s": 1.0, "default": {...},
    "ten_detectors": {...}}`` (seconds)."""
    _time_once(cfg, 1)                                     # warm-up: imports, first AutoDiff conversion
    best = {}
    for name, copies in (("default", 1), ("ten_detectors", 10)):
        runs = [_time_once(cfg, copies) for _ in range(repeats)]
        best[name] = min(runs, key=lambda r: r["total_s"])
    d, t = best["default"]["total_s"], best["ten_detectors"]["total_s"]
    return {"default_s": d, "ten_detectors_s": t, "ratio_ten_vs_default": t / d, "target_default_s": 1.0,
            "default_ok": d < 1.0, "default": best["default"], "ten_detectors": best["ten_detectors"]}
