"""The report's section on the capsule's interior: the map of the f_s error and its worst location, the capsule
term along the detector's path against the fixed location (engine and Diagram), the largest release speed
relative to the capsule, and the compensation masses."""

from eptest_drake.model.constants import STANDARD_GRAVITY

from .report_sections import figure

__all__ = ["map_section"]


def _fmt(v, digits=4):
    if v is None:
        return "—"
    if isinstance(v, (int, float)):
        return f"{v:.{digits}g}"
    return str(v)


def _vec(v):
    return "(" + ", ".join(f"{x:.3f}" for x in v) + ")"


def map_section(page, results: dict) -> None:
    """Add the section to ``page`` (a :class:`eptest_drake.app.report.Page`) from the gravity (and budget) results."""
    g = results["gravity"]
    page.h(1, "The detector's path through the capsule: interior map, path term, compensation")
    m, chk = g.get("map"), g.get("map_checks")
    if m is not None:
        page.p(f"The differential A − B P1 acceleration on {m['n_points']} points of {len(m['slices'])} slices "
               f"(grid step {_fmt(m['spacing_m'])} m; a point is mapped where every proof mass fits and its "
               f"bounding radius {_fmt(m['bounding_radius_m'])} m is at most {_fmt(m['max_series_ratio'])} of the "
               f"distance to the nearest lump), in {_fmt(m['wall_time_s'], 3)} s.")
        page.table(["location", "p_KB [m]", "differential P1 [g]", "note"], [
            ["assumed (gravity.p_KB_K_m)", _vec(m["assumed_location_m"]), _fmt(m["assumed_differential_P1_accel_g"]),
             "the paper's worst location"],
            ["worst over the allowed volume", _vec(m["worst_location_m"]), _fmt(m["worst_differential_P1_accel_g"]),
             f"{_fmt(m['ratio_worst_to_assumed'])} × the assumed; series ratio {_fmt(m['series_ratio_at_worst'], 3)}"],
            ["worst grid point", _vec(m["worst_on_grid_m"]), _fmt(m["worst_on_grid_differential_P1_accel_g"]), ""],
            ["η goal as an acceleration", "—", _fmt(m["goal_accel_g"]), "the contour on the map"],
        ])
        if chk is not None:
            page.p(f"At the worst location: {_fmt(chk['n_nodes_fine'])} lumps change the value by "
                   f"{_fmt(chk['discretisation_rel_change'], 2)} (discretisation), orders up to "
                   f"{chk['max_order_check']} by {_fmt(chk['truncation_rel_change'], 2)} (truncation of the series).")
        figure(page, "gravity", "fig_map", "Differential P1 of the pair over the interior, η goal and allocation "
                   "as contours, the path, the assumed and the worst locations")
        figure(page, "gravity", "fig_map_orders", "The single proof mass's P1 per order on the first slice")
    p = g["path"]
    rows = [["engine, at the release location", _fmt(p["fixed_location_accel_g"]), ""],
            ["engine, EP fit along the path", _fmt(p["path_accel_g"]),
             f"{p['profile']} profile, travel {_fmt(p['travel_m'], 3)} m"],
            ["engine, largest along the path", _fmt(p["max_along_path_accel_g"]),
             f"at t = {_fmt(p['time_of_max_s'], 3)} s, {_vec(p['location_of_max_m'])} m"]]
    cp = (results.get("budget") or {}).get("capsule_path")
    if cp is not None:
        gl = results["budget"]["g_local_m_s2"] / STANDARD_GRAVITY
        rows += [["Diagram fall, along the path (EP fit)", _fmt(cp["diagram_path_eta"] * gl),
                  f"σ {_fmt(cp['diagram_path_sigma_eta'] * gl, 2)} g"],
                 ["Diagram fall, capsule at rest", _fmt(cp["diagram_fixed_location_eta"] * gl),
                  "" if cp["moving"] else "the same fall: no relative motion configured"]]
    page.p("The capsule's term along the detector's path against the fixed location [g]:")
    page.table(["term", "differential at f_s [g]", "note"], rows)
    figure(page, "gravity", "fig_path", "The pair's differential P1 along the path, the fixed-location level and "
               "the EP fit of the path's signal")
    s = g["max_release_speed"]
    srows = [[_vec(d["direction_K"]), _fmt(d["speed_m_s"], 3), d["limited_by"], _fmt(d["path_accel_g"])]
             for d in s["directions"]]
    page.p(f"Largest release velocity relative to the capsule for the path to stay where the map trusts the series "
           f"and its term below {_fmt(s['limit_g'])} g (the goal): {_fmt(s['min_speed_m_s'], 3)} m/s, along "
           f"{_vec(s['worst_direction_K'])}.")
    if cp is not None:
        page.p(f"With what the goal leaves after the budget's other terms ({_fmt(cp['capsule_allowance_eta'])} in η): "
               f"{_fmt(cp['max_release_speed']['min_speed_m_s'], 3)} m/s.")
    page.table(["direction in K", "speed [m/s]", "limited by", "path term there [g]"], srows)
    c = g.get("compensation")
    if c is not None:
        page.p(f"Compensation masses (bounded least squares over the {c['objective']}, {c['n_samples']} samples): "
               f"the largest differential falls from {_fmt(c['before']['max_g'])} to {_fmt(c['after']['max_g'])} g "
               f"(margin to the goal × {_fmt(c['margin_gain_max'], 3)}), the path's EP-fit term from "
               f"{_fmt(c['path_accel_g_before'])} to {_fmt(c['path_accel_g_after'])} g.")
        names = [f"ring z = {_fmt(d['z_m'])} m, r = {_fmt(d['radius_m'])} m" if d["kind"] == "ring"
                 else f"point {_vec(d['p_KM_K_m'])} m" for d in c["candidates"]]
        page.table(["candidate", "mass [kg]", "bounds [kg]"],
                   [[n, _fmt(mk), f"{_fmt(b[0])} … {_fmt(b[1])}"]
                    for n, mk, b in zip(names, c["masses_kg"], c["bounds_kg"])])
        figure(page, "gravity", "fig_compensation", "The differential along the path with and without the "
                   "compensation masses, and the compensated map")
