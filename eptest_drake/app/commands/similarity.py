"""``eptest-drake similarity``: Table 1 computed and verified, Figure 6, and the derived proof-mass requirements.

Writes ``table1.csv``, ``fig6_similarity.png``, ``requirements.json`` and ``similarity.json`` (the JSON printed
by ``--json``).
"""

import csv
from fractions import Fraction

import numpy as np
from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import Config, pair_proof_masses
from eptest_drake.engines.gravity import capsule_field, imperfect
from eptest_drake.engines.requirements import derive_requirements, imperfection_amplitude
from eptest_drake.engines.similarity import acceleration_ratios, measured_exponents, table1

from .. import jsonio
from ..figures import new_figure, save
from ..outputs import atomic_open

__all__ = ["run"]


def _power(base: str, num: int, den: int = 1) -> str:
    """``base`` to the simplified exponent num/den as math text: 1, M, M^{1/3}, M^{4/3}, L^{2}."""
    f = Fraction(num, den)
    if f == 0:
        return "1"
    if f == 1:
        return f"${base}$"
    return f"${base}^{{{f.numerator}/{f.denominator}}}$" if f.denominator != 1 else f"${base}^{{{f.numerator}}}$"


def _figure6(ratios, mass_ratios, max_order, out_dir):
    """Acceleration ratio of each order against the mass ratio (equal density), the length ratio on top."""
    fig, axes = new_figure(1, 1, figsize=(7, 5))
    ax = axes[0][0]
    M = np.geomspace(mass_ratios.min(), mass_ratios.max(), 50)
    for m in range(max_order + 1):
        law = "independent of size" if m == 0 else f"{_power('M', m, 3)} = {_power('L', m)}"
        (line,) = ax.loglog(M, M ** (m / 3), lw=1, label=f"order {m}: {law}")
        col = ratios[:, m]
        ok = np.isfinite(col)
        ax.loglog(mass_ratios[ok], col[ok], "o", color=line.get_color(), ms=4)
    ax.xaxis.set_major_locator(FixedLocator([0.125, 0.25, 0.5, 1, 2, 4, 8]))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{Fraction(v).limit_denominator(64)}"))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.set_xlim(mass_ratios.min() / 1.2, mass_ratios.max() * 1.2)
    top = ax.secondary_xaxis("top", functions=(np.cbrt, lambda L: L ** 3))
    top.xaxis.set_major_locator(FixedLocator(np.cbrt(ax.xaxis.get_major_locator().locs)))
    top.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.3g}"))
    top.xaxis.set_minor_locator(NullLocator())
    top.set_xlabel(r"length ratio $L_{B2}/L_{B1} = (M_{B2}/M_{B1})^{1/3}$")
    ax.set_xlabel(r"mass ratio $M_{B2}/M_{B1}$ (equal density)")
    ax.set_ylabel(r"acceleration ratio $a^{(m)}_{B2}/a^{(m)}_{B1}$ of the order-$m$ term")
    ax.set_title("Figure 6: scaling of the test-mass acceleration (lines: Table 1; dots: computed)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=7.5)
    return save(fig, out_dir, "fig6_similarity")


def run(cfg: Config, out_dir, progress=lambda m: None) -> dict:
    """Compute Table 1 (laws and measured exponents), Figure 6 and the requirements; return the JSON."""
    g = cfg.gravity
    progress("capsule field at the worst location")
    T_K = capsule_field(g, capsule_lumps(g.capsule))
    # every order present: the paper's imperfect body (ΔL/L and a density gradient about the geometric centre)
    body = imperfect(g.proof_mass, imperfection_amplitude(g))
    progress("rescaled bodies at equal density")
    measured = measured_exponents(g, body, T_K)
    scales = np.geomspace(0.5, 2.0, 7)
    ratios = acceleration_ratios(g, body, T_K, scales)
    progress("requirements from the allocation")
    req = derive_requirements(g, T_K, pair=pair_proof_masses(cfg.detector))
    rows = table1(g.max_order)
    for r, ie, ae in zip(rows, measured["inertia_exponent_L"], measured["accel_exponent_L"]):
        r["measured_inertia_exponent_L"] = ie
        r["measured_accel_exponent_L"] = ae
    result = {"table1": rows, "verification": measured, "requirements": req}
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_open(out_dir / "table1.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    jsonio.write(out_dir / "requirements.json", req, cfg)
    jsonio.write(out_dir / "similarity.json", result, cfg)
    fig = _figure6(ratios, scales**3, g.max_order, out_dir)
    progress(f"wrote {out_dir}/table1.csv, {fig}, requirements.json")
    return result
