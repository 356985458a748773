"""The figures of ``eptest-drake sweep`` and their captions: one per sweep (rate error, CM offset, package inertia
ratio, Monte Carlo), every series drawn (series that coincide get their own markers and a panel of their
relative differences), the end-of-scale tolerance and the tolerance found marked."""

import numpy as np

from ..figures import COLORS, new_figure, save

__all__ = ["sweep_figures", "figure_captions", "FIGURES"]

#: figure stem → the sweep it shows
FIGURES = {"sweep_rate_error": "rate_error", "sweep_cm_offset": "cm_offset", "sweep_inertia_ratio": "inertia_ratio",
           "sweep_monte_carlo": "monte_carlo"}
_MARKERS = "os^Dv<>p"


def _mag(c):
    return c["overrides"].get("rate_error_deg_s", c["rate_error_deg_s"])


def _ang(c):
    return c["overrides"].get("rate_error_direction_deg", c["rate_error_direction_deg"])


def _rate_series(r):
    """Direction → its cases sorted by magnitude (the zero-rate case, which has no direction, in every series)."""
    dirs = sorted({_ang(c) for c in r["cases"] if _mag(c) > 0})
    zero = [c for c in r["cases"] if _mag(c) == 0]
    return {d: zero + sorted([c for c in r["cases"] if _mag(c) > 0 and _ang(c) == d], key=_mag) for d in dirs}


def _tolerance_text(value, bounded, unit):
    if value is None:
        return "no grid value passes"
    return f"tolerance {value:.3g} {unit}" if bounded else f"whole grid passes (≥ {value:.3g} {unit})"


def _rate_figure(summary, out):
    eos, r = summary["end_of_scale_m"], summary["rate_error"]
    series = _rate_series(r)
    fig, (ax, axd) = new_figure(2, 1, figsize=(7.5, 6.2), squeeze=True, sharex=True, height_ratios=[3, 1.2])
    mean = None
    for k, (d, cs) in enumerate(series.items()):
        x = np.array([_mag(c) for c in cs])
        y = np.array([c["peak_m"] for c in cs])
        ax.plot(x, y, "-", marker=_MARKERS[k % 8], color=f"C{k}", ms=7 - 1.5 * k, mfc="none" if k else None,
                label=f"peak, direction {d:g}° from Cy")
        ax.plot(x, [c["peak_rigid_band_m"] for c in cs], ":", marker=_MARKERS[k % 8], color=f"C{k}", ms=4,
                alpha=0.7, label=f"rigid band (< {summary.get('rigid_band_hz', 1.0):g} Hz), {d:g}°")
        mean = y if mean is None else mean + y
    mean = mean / max(len(series), 1)
    for k, (d, cs) in enumerate(series.items()):
        x = np.array([_mag(c) for c in cs])
        y = np.array([c["peak_m"] for c in cs])
        axd.plot(x[x > 0], (y / mean - 1)[x > 0], "-", marker=_MARKERS[k % 8], color=f"C{k}", ms=5,
                 label=f"{d:g}°")
    ax.axhline(eos, color=COLORS["tolerance"], lw=1.5, label=f"end of scale {eos:g} m (the tolerance)")
    ax.axvline(r["paper_deg_s"], color=COLORS["paper"], ls="--", lw=1,
               label=f"paper's tolerance, about {r['paper_deg_s']:g} deg/s")
    tol = r.get("interpolated_deg_s") or r.get("max_tolerable_deg_s")
    if tol:
        ax.axvline(tol, color=COLORS["tolerance"], ls="-.", lw=1,
                   label="ours: " + _tolerance_text(tol, r.get("bounded"), "deg/s"))
    grid = [v for v in r["tolerance"]["grid"] if v > 0]
    lin = min(grid or [0.01])
    ax.set_xscale("symlog", linthresh=lin)
    ax.set_xlim(-0.1 * lin, 1.5 * max(grid + [r["paper_deg_s"]]))
    ax.set_yscale("log")
    ax.set_ylabel(r"peak $|y_A - y_B|$ [m]")
    ax.legend(fontsize=6.5, loc="lower right", ncol=2)
    axd.set_xlabel(r"release angular-rate error $\perp$ spin axis [deg/s]")
    axd.set_ylabel("peak / mean over\ndirections − 1", fontsize=8)
    axd.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    axd.legend(fontsize=6.5, ncol=len(series), loc="upper right")
    fig.suptitle(f"Release rate error: peak $|y_A - y_B|$ ({summary['duration_s']:g} s fall, "
                 f"{r.get('release_springs')} release)", fontsize=10)
    return save(fig, out, "sweep_rate_error")


def _cm_figure(summary, out):
    eos, c = summary["end_of_scale_m"], summary["cm_offset"]
    fig, axes = new_figure(1, 1, figsize=(7.5, 5))
    ax = axes[0][0]
    for k, p in enumerate(c["directions"]):
        cs = sorted([q for q in c["cases"] if q.get("cm_offset_direction") == p["direction"]],
                    key=lambda q: q["cm_offset_magnitude_m"])
        x = [q["cm_offset_magnitude_m"] for q in cs]
        lab = "(" + ", ".join(f"{v:.2g}" for v in p["direction"]) + ")"
        ax.loglog(x, [q["peak_m"] for q in cs], "-", marker=_MARKERS[k % 8], color=f"C{k}",
                  label=f"peak, direction {lab}")
        ax.loglog(x, [q["peak_rigid_band_m"] for q in cs], ":", marker=_MARKERS[k % 8], color=f"C{k}", ms=3,
                  alpha=0.6, label=f"rigid band, {lab}")
        if p["interpolated_m"]:
            ax.axvline(p["interpolated_m"], color=f"C{k}", ls="-.", lw=1,
                       label=f"tolerance {lab} ≈ {p['interpolated_m']:.3g} m")
    ax.axhline(eos, color=COLORS["tolerance"], lw=1.5, label=f"end of scale {eos:g} m (the tolerance)")
    ax.axvline(c.get("paper_cm_offset_m", 1e-6), color=COLORS["paper"], ls="--", lw=1,
               label=f"paper's CM offsets ({c.get('paper_cm_offset_m', 1e-6):g} m)")
    ax.set_xlabel(f"CM offset of proof mass {c['body']} [m]")
    ax.set_ylabel(r"peak $|y_A - y_B|$ [m]")
    ax.set_title(f"CM offset: peak $|y_A - y_B|$ ({summary['duration_s']:g} s fall)")
    ax.legend(fontsize=6.5, ncol=2, loc="upper left")
    return save(fig, out, "sweep_cm_offset")


def _inertia_figure(summary, out, f_s):
    eos, ir = summary["end_of_scale_m"], summary["inertia_ratio"]
    cs = sorted(ir["cases"], key=lambda c: c["package"]["ratio"])
    x = np.array([c["package"]["ratio"] for c in cs])
    lam = np.array([c["package"]["lambda_over_spin"] for c in cs])
    fig, axes = new_figure(1, 1, figsize=(7.5, 5))
    ax = axes[0][0]
    ax.semilogy(x, [c["peak_m"] for c in cs], "o-", color="C0", label=r"peak $|y_A - y_B|$")
    ax.semilogy(x, [c["amplitude_fs_m"] for c in cs], "s--", color="C1", label=r"amplitude at $f_s$")
    ax.axhline(eos, color=COLORS["tolerance"], lw=1.5, label=f"end of scale {eos:g} m")
    order = np.argsort(lam)
    for k in (2, 3, 4):                               # package ratios where k·λ = f_s (commensurate)
        if lam.min() <= 1 / k <= lam.max():
            xr = float(np.interp(1 / k, lam[order], x[order]))
            ax.axvline(xr, color=COLORS["lines"], ls=":", lw=1.2)
            ax.text(xr, 0.97, rf" ${k}\lambda = f_s$", transform=ax.get_xaxis_transform(), rotation=90,
                    va="top", fontsize=7, color="0.35")
    nominal = [c for c in cs if c["overrides"].get("inertia_scale_Cx") == 1.0]
    if nominal:
        ax.axvline(nominal[0]["package"]["ratio"], color=COLORS["paper"], ls="--", lw=1,
                   label=f"the paper's package ($I_x/I_t$ = {nominal[0]['package']['ratio']:.3g})")
    ax.set_xlabel(r"package inertia ratio $I_x/I_t$ (case's $I_x$ scaled)")
    ax.set_ylabel(r"$|y_A - y_B|$ [m]")
    ax.set_title(f"Package inertia ratio ({summary['duration_s']:g} s fall); $\\lambda/f_s = 1 - I_x/I_t$ "
                 f"(spin {f_s:g} Hz)" if f_s else "Package inertia ratio")
    ax.legend(fontsize=7, loc="lower left")
    return save(fig, out, "sweep_inertia_ratio")


def _mc_figure(summary, out, eta_goal):
    eos, mc = summary["end_of_scale_m"], summary["monte_carlo"]
    cs = mc["cases"]
    x = [c["rate_error_deg_s"] for c in cs]
    fig, (ax, ax2) = new_figure(1, 2, figsize=(10, 4.5), squeeze=True)
    ax.semilogy(x, [c["peak_m"] for c in cs], "o", color="C0", label="one draw")
    ax.axhline(eos, color=COLORS["tolerance"], lw=1.5, label=f"end of scale {eos:g} m")
    ax.set_xlabel("drawn release rate error [deg/s]")
    ax.set_ylabel(r"peak $|y_A - y_B|$ [m]")
    ax.set_title(f"{mc['n']} draws: {100 * (mc['pass_fraction'] or 0):.0f} % within the end of scale", fontsize=9)
    ax.legend(fontsize=7)
    ax2.semilogy(x, [c["eta_equivalent_fs"] for c in cs], "o", color="C1", label="one draw")
    ax2.axhline(eta_goal, color=COLORS["goal"], ls="--", label=rf"$\eta$ goal {eta_goal:g}")
    ax2.set_xlabel("drawn release rate error [deg/s]")
    ax2.set_ylabel(r"content at $f_s$ as $\eta$ ($\omega_0^2 A / g$)")
    ax2.set_title(r"the same draws at the signal frequency", fontsize=9)
    ax2.legend(fontsize=7)
    d = mc["distribution"]
    fig.suptitle(f"Monte Carlo of the release ({summary['duration_s']:g} s falls): rate error σ = "
                 f"{d['rate_error_sigma_deg_s_per_axis']:g} deg/s per axis, CM offsets σ = "
                 f"{d['cm_offset_sigma_m_per_component']:g} m, $I_x$ × (1 ± {d['inertia_scale_Cx_halfwidth']:g})",
                 fontsize=9.5)
    return save(fig, out, "sweep_monte_carlo")


def sweep_figures(summary: dict, out, f_s: float, eta_goal: float) -> list:
    """Write the figure of every sweep present in ``summary``; return the file names."""
    names = [_rate_figure(summary, out), _cm_figure(summary, out)]
    if summary.get("inertia_ratio", {}).get("cases"):
        names.append(_inertia_figure(summary, out, f_s))
    if summary.get("monte_carlo", {}).get("cases"):
        names.append(_mc_figure(summary, out, eta_goal))
    return names


def figure_captions(summary: dict) -> dict:
    """Figure stem → caption, for the figures :func:`sweep_figures` writes for ``summary``."""
    T = summary.get("duration_s")
    r, c = summary["rate_error"], summary["cm_offset"]
    tol = r.get("interpolated_deg_s") or r.get("max_tolerable_deg_s")
    caps = {
        "sweep_rate_error": f"Peak |y_A − y_B| over a {T:g} s fall against the release angular-rate error, one "
                            f"series per direction (they coincide: the lower panel shows their relative "
                            f"differences) and its rigid-body band; the end of scale is the tolerance; ours: "
                            f"{_tolerance_text(tol, r.get('bounded'), 'deg/s')}, the paper's about "
                            f"{r['paper_deg_s']:g} deg/s",
        "sweep_cm_offset": f"Peak |y_A − y_B| against the CM offset of proof mass {c['body']} along each body axis; "
                           f"the tolerance per direction where the end of scale is crossed (most sensitive: "
                           f"{c.get('most_sensitive_direction')}, {c.get('interpolated_m') or 0:.3g} m)",
    }
    if summary.get("inertia_ratio", {}).get("cases"):
        caps["sweep_inertia_ratio"] = ("Peak |y_A − y_B| and its amplitude at f_s against the package inertia ratio "
                                       "I_x/I_t; dotted: ratios where a harmonic of the precession λ lands on f_s")
    if summary.get("monte_carlo", {}).get("cases"):
        mc = summary["monte_carlo"]
        caps["sweep_monte_carlo"] = (f"Monte Carlo of {mc['n']} releases (seeded): the peak against the end of "
                                     f"scale ({100 * (mc['pass_fraction'] or 0):.0f} % pass) and the content at "
                                     "f_s as an equivalent η against the goal, each against the draw's rate error")
    return caps
