"""``eptest-drake similarity``: Table 1 computed and verified, Figure 6, and the derived proof-mass requirements.

Writes ``table1.csv``, ``fig6_similarity.png``, ``requirements.json`` and ``similarity.json`` (the JSON printed
by ``--json``).
"""

import csv
import json

import numpy as np

from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import Config, pair_proof_masses
from eptest_drake.gravity import capsule_field, imperfect
from eptest_drake.requirements import derive_requirements, imperfection_amplitude
from eptest_drake.similarity import acceleration_ratios, measured_exponents, table1

from ..figures import new_figure, save
from ..outputs import atomic_open, write_text

__all__ = ["run"]


def _figure6(ratios, mass_ratios, max_order, path):
    fig, axes = new_figure(1, 1, figsize=(7, 5))
    ax = axes[0][0]
    M = np.geomspace(mass_ratios.min(), mass_ratios.max(), 50)
    for m in range(max_order + 1):
        (line,) = ax.loglog(M, M ** (m / 3), lw=1, label=f"order {m}: M^{m}/3 (L^{m})")
        col = ratios[:, m]
        ok = np.isfinite(col)
        ax.loglog(mass_ratios[ok], col[ok], "o", color=line.get_color(), ms=4)
    ax.set_xlabel("mass ratio M_B2 / M_B1 (equal density)")
    ax.set_ylabel("acceleration ratio of the order-m term")
    ax.set_title("Figure 6: scaling of the test-mass acceleration (lines: Table 1; dots: computed)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=7)
    save(fig, path)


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
    write_text(out_dir / "requirements.json", json.dumps(req, indent=2))
    write_text(out_dir / "similarity.json", json.dumps(result, indent=2))
    _figure6(ratios, scales**3, g.max_order, out_dir / "fig6_similarity.png")
    progress(f"wrote {out_dir}/table1.csv, fig6_similarity.png, requirements.json")
    return result
