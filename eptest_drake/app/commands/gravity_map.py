"""The gravity command's designer outputs: the interior map, the detector's path through the capsule, the
largest release speed relative to the capsule and the compensation masses
(:func:`eptest_drake.analysis.capsule_design.capsule_design`).

Writes into the output directory: ``fig_map.png`` (the pair's differential P1 on every slice with the η goal as a
contour), ``fig_map_orders.png`` (the single proof mass per order), ``map.npz`` (the slices' grids and values),
``fig_path.png`` (the differential along the path), and with candidates ``fig_compensation.png``.
"""


from eptest_drake.analysis.capsule_design import capsule_design

from ..map_figures import compensation_figure, map_figure, orders_figure, path_figure
from ..outputs import save_npz

__all__ = ["run", "write"]


def _write_npz(path, m):
    arrays = {}
    for i, sl in enumerate(m["slices"]):
        for key in ("u_m", "v_m", "points_K", "mapped", "allowed", "differential_P1_g", "differential_P1_per_order_g",
                    "proof_mass_P1_per_order_g", "pair_C1_g"):
            arrays[f"slice{i}_{key}"] = sl[key]
    save_npz(path, **arrays)


def run(cfg, out_dir, lumps, progress=lambda m: None) -> dict:
    """Compute and write the designer outputs; return their JSON part (keys ``map``, ``map_checks``, ``path``,
    ``max_release_speed``, ``compensation``)."""
    return write(cfg, capsule_design(cfg, lumps, progress=progress), out_dir, progress)


def write(cfg, d: dict, out_dir, progress=lambda m: None) -> dict:
    """Write the designer outputs of :func:`~eptest_drake.analysis.capsule_design.capsule_design`'s ``d`` (its
    ``_arrays`` taken out) into ``out_dir``; returns the JSON part."""
    d = dict(d)
    arrays = d.pop("_arrays")
    written = ["fig_path.png"]
    path_figure(cfg, d["path"], out_dir / "fig_path.png")
    m = arrays.get("map")
    if m is not None:
        map_figure(cfg, m, d["path"]["p_KB_m"], out_dir / "fig_map.png")
        orders_figure(cfg, m, out_dir / "fig_map_orders.png")
        _write_npz(out_dir / "map.npz", m)
        written += ["fig_map.png", "fig_map_orders.png", "map.npz"]
    if d["compensation"] is not None:
        compensation_figure(cfg, m, d["compensation"], arrays["compensation"], out_dir / "fig_compensation.png")
        written.append("fig_compensation.png")
    progress("wrote " + ", ".join(written))
    return d
