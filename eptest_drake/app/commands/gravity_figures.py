"""Figures 4 and 5 of ``eptest-drake gravity`` and the numerical floor they draw.

Each row is one order k of the expansion; the left panel the body-frame components against the spin angle φ,
the right panel the spin-harmonic amplitudes P0…P8 of the component ``gravity.json`` reports (the acceleration
along the sensitive axis y for Figure 4, ``force_y_harmonics_N``; the torque about the spin axis x for Figure 5,
``torque_x_harmonics_Nm``).  Nothing below the numerical floor of its order is drawn as data: a curve or bar at
or under it is left out and the floor is drawn as a grey level (band) with its value; an exactly zero term says so.
"""

import dataclasses

import numpy as np
from matplotlib.lines import Line2D

from eptest_drake.model.constants import STANDARD_GRAVITY
from eptest_drake.engines.gravity import N_HARMONICS, capsule_field, ordered_gravity
from eptest_drake.model.harmonics import harmonic_coefficients

from ..figures import COLORS, new_figure, save

__all__ = ["numerical_floor", "rounding_twin", "gravity_figure", "ORDER_NAMES"]

ORDER_NAMES = ["monopole", "dipole", "quadrupole", "octupole", "hexadecapole", "32-pole", "64-pole",
               "128-pole", "256-pole", "512-pole"]
#: A value within this factor of the measured floor is not told apart from rounding.
FLOOR_MARGIN = 2.0


def rounding_twin(cfg_gravity, lumps, J_B, T_K):
    """The same ordered gravity computed with the capsule's lumps summed in another (fixed, seeded) order: it
    differs from the original by rounding only, so their difference measures the rounding of the capsule field.
    Returns an :class:`~eptest_drake.engines.gravity.OrderedGravity`."""
    perm = np.random.default_rng(0).permutation(lumps.mass_kg.size)
    shuffled = dataclasses.replace(lumps, p_KL_K=lumps.p_KL_K[perm], mass_kg=lumps.mass_kg[perm])
    T2 = capsule_field(cfg_gravity, shuffled, order=T_K.order)
    return ordered_gravity(T2, J_B, cfg_gravity.spin_angles, cfg_gravity.max_order)


def numerical_floor(samples, twin, order: int) -> tuple[float, float]:
    """The rounding floor of an order-``order`` body-frame quantity sampled over one spin turn.

    ``samples``, ``twin``: (N, 3) the quantity and the same computed with different rounding
    (:func:`rounding_twin`).  Returns ``(amplitude_floor, sample_floor)`` in the samples' unit:
    the largest harmonic amplitude that rounding alone produces, and the largest sample rounding alone produces.

    Two measurements, the larger kept, times :data:`FLOOR_MARGIN`: (1) the order-k term is a polynomial of degree
    k + 1 in cos φ, sin φ (k rotations of the inertia integrals, one back into the body frame), so every harmonic
    above P_{k+1} vanishes in exact arithmetic and what is found there is the rounding of the rotation stage;
    (2) the difference from the twin is the rounding of the summed capsule field, which lands inside the band.

    Source: exact band limit of the rotated inertia integrals (closed form) and a repeated sum in another order.
    Tested in: tests/test_figures.py::test_numerical_floor_finds_added_noise_and_spares_the_signal,
    tests/test_figures.py::test_the_perfect_bodys_quadrupole_force_is_below_the_floor.
    """
    q = np.asarray(samples, dtype=float)
    d = q - np.asarray(twin, dtype=float)
    C = harmonic_coefficients(q)                              # (N//2 + 1, 3)
    band = order + 2
    out_of_band = np.abs(C[band:-1]).max() if C.shape[0] - 1 > band else 0.0
    N = q.shape[0]
    Cb = C.copy()
    Cb[band:] = 0.0
    Cb[1:] /= 2.0                                             # back to rfft normalisation
    q_band = np.fft.irfft(Cb * N, n=N, axis=0)
    amp = max(out_of_band, float(np.abs(harmonic_coefficients(d)).max()))
    smp = max(float(np.abs(q - q_band).max()), float(np.abs(d).max()))
    return FLOOR_MARGIN * amp, FLOOR_MARGIN * smp


def _fmt(v: float) -> str:
    m, e = f"{v:.1e}".split("e")
    return rf"${m}\times10^{{{int(e)}}}$"


def _values(og, tw, k: int, quantity: str):
    """Order-k samples (N, 3) of the body and of its rounding twin: acceleration [g] or torque [N m]."""
    if quantity == "force":
        return og.force_B[:, k] / og.mass_kg / STANDARD_GRAVITY, tw.force_B[:, k] / og.mass_kg / STANDARD_GRAVITY
    return og.torque_B[:, k], tw.torque_B[:, k]


def gravity_figure(pair, quantity: str, out_dir, stem: str, title: str) -> str:
    """Write Figure 4 (``quantity="force"``, as acceleration in g) or 5 (``"torque"``, N m) and return its file name.

    ``pair``: ``[(label, OrderedGravity, twin)]`` for the perfect and the imperfect body (twin from
    :func:`rounding_twin`)."""
    og0 = pair[0][1]
    K = og0.max_order
    deg = np.degrees(og0.phi)
    comp_shown = 1 if quantity == "force" else 0              # the component gravity.json reports
    cname = "xyz"[comp_shown]
    if quantity == "force":
        sym, unit = "a", "g"
    else:
        sym, unit = r"\tau", "N m"
    fig, axes = new_figure(K + 1, 2, figsize=(11, 1.9 * (K + 1) + 0.6), width_ratios=[1.6, 1])
    hatches = {"perfect": None, "imperfect": "////"}
    styles = {"perfect": "-", "imperfect": "--"}
    width = 0.38
    for k in range(K + 1):
        axl, axr = axes[k]
        notes, top = [], 0.0
        vals = [_values(og, tw, k, quantity) for _, og, tw in pair]
        floors = [numerical_floor(v, vt, k) for v, vt in vals]
        fl = max(f[0] for f in floors)                        # the order's amplitude floor (both bodies)
        for j, (lab, _, _) in enumerate(pair):
            v = vals[j][0]
            amp_floor, smp_floor = floors[j]
            hidden = []
            for c, comp in enumerate("xyz"):
                peak = np.abs(v[:, c]).max()
                if peak == 0.0:
                    hidden.append(f"${sym}_{comp}$ = 0")
                elif peak <= smp_floor:
                    hidden.append(f"${sym}_{comp}$ below floor")
                else:
                    axl.plot(deg, v[:, c], styles[lab], color=COLORS[comp], label=f"${sym}_{comp}$ ({lab})")
                    top = max(top, peak)
            if smp_floor > 0:
                axl.axhspan(-smp_floor, smp_floor, color=COLORS["floor"], alpha=0.12 + 0.08 * j, lw=0)
            if hidden:
                notes.append(f"{lab}: " + ", ".join(hidden) + (f" (floor {_fmt(smp_floor)} {unit})"
                                                               if smp_floor > 0 else ""))
            h = np.abs(harmonic_coefficients(v[:, comp_shown], N_HARMONICS))
            x = np.arange(N_HARMONICS) + (j - 0.5) * width
            keep = h > fl
            if keep.any():
                base = fl if fl > 0 else h[keep].min() * 1e-3   # bars rise from the floor
                axr.bar(x[keep], h[keep] - base, bottom=base, width=width, color=COLORS[cname],
                        alpha=1.0 if j == 0 else 0.55, hatch=hatches[lab], edgecolor="0.2", lw=0.4,
                        label=f"{lab}")
        if top == 0.0:
            axl.set_ylim(-1, 1)
            axl.set_yticks([0])
        name = ORDER_NAMES[k] if k < len(ORDER_NAMES) else f"order {k}"
        axl.set_ylabel(f"order {k}: {name}\n[{unit}]", fontsize=8)
        axl.set_xlim(0, 360)
        axl.set_xticks(range(0, 361, 90))
        handles, labels = axl.get_legend_handles_labels()
        for n in notes:                                       # what is not drawn, and why, in the legend
            handles.append(Line2D([], [], color="none"))
            labels.append(n)
        axl.legend(handles, labels, fontsize=6.5, ncol=2 if len(labels) > 3 else 1, loc="best")
        if axr.patches:
            axr.set_yscale("log")
            if fl > 0:
                axr.axhline(fl, color=COLORS["floor"], ls="--", lw=0.8, label=f"numerical floor {_fmt(fl)}")
                axr.set_ylim(bottom=fl / 10)
            axr.legend(fontsize=6.5, loc="upper right")
        else:
            axr.set_yticks([])
            msg = (f"every harmonic of ${sym}_{cname}$ below the numerical floor {_fmt(fl)} {unit}" if fl > 0
                   else f"${sym}_{cname}$ = 0 exactly (every harmonic)")
            axr.text(0.5, 0.5, msg, transform=axr.transAxes, ha="center", va="center", fontsize=7.5, color="0.3")
        axr.set_xticks(range(N_HARMONICS), [f"P{h}" for h in range(N_HARMONICS)])
        axr.set_xlim(-0.6, N_HARMONICS - 0.4)
        axr.set_ylabel(f"$|{sym}_{cname}|$ amplitude [{unit}]", fontsize=8)
    axes[-1][0].set_xlabel(r"spin angle $\varphi$ [deg]")
    axes[-1][1].set_xlabel(f"spin harmonic of ${sym}_{cname}$ (P1: the signal frequency)")
    fig.suptitle(title, fontsize=10)
    return save(fig, out_dir, stem)
