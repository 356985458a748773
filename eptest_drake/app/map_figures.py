"""Figures of the capsule's interior map, the detector's path and the compensation masses (``gravity``).

Every map panel shows log10 of the differential P1 acceleration [g] on one slice, the η goal (as an
acceleration at the release altitude) and the per-term allocation as contours, the capsule's outline, the
detector's path projected on the slice, the assumed location and the worst location.
"""

import math

import numpy as np

from eptest_drake.capsule.interior_map import goal_accel_g

from .figures import new_figure, save

__all__ = ["map_figure", "orders_figure", "path_figure", "compensation_figure"]


def _axes_coords(sl, P):
    """Slice coordinates (u, v) of points P (n, 3) [m]."""
    P = np.asarray(P, dtype=float).reshape(-1, 3)
    if sl["kind"] == "axial":
        psi = math.radians(sl["azimuth_deg"])
        return P[:, 0] * math.cos(psi) + P[:, 1] * math.sin(psi), P[:, 2]
    return P[:, 0], P[:, 1]


#: Decades of the colour scale below each panel's largest value (rounding-level zeros would otherwise set it).
DECADES = 5.0


def _off_plane(sl, p) -> float:
    """Distance [m] of the point p from the slice's plane."""
    p = np.asarray(p, dtype=float)
    if sl["kind"] == "axial":
        psi = math.radians(sl["azimuth_deg"])
        return abs(-p[0] * math.sin(psi) + p[1] * math.cos(psi))
    return abs(p[2] - sl["z_m"])


def _panel(ax, fig, sl, values, cfg, title, path=None, marks=()):
    c = cfg.gravity.capsule
    with np.errstate(divide="ignore", invalid="ignore"):
        L = np.log10(values)
    L[~np.isfinite(L)] = np.nan
    top = np.nanmax(L)
    im = ax.pcolormesh(sl["u_m"], sl["v_m"], L, shading="nearest", cmap="viridis", vmin=top - DECADES, vmax=top)
    fig.colorbar(im, ax=ax, label=r"$\log_{10}$ differential P1 [g]")
    for level, style, name in ((goal_accel_g(cfg), "-", r"$\eta$ goal"), (cfg.gravity.allocation_g, "--", "allocation")):
        if np.nanmin(values) < level < np.nanmax(values):
            cs = ax.contour(sl["u_m"], sl["v_m"], np.nan_to_num(values, nan=np.nanmin(values)), levels=[level],
                            colors="w", linestyles=style, linewidths=1.2)
            ax.clabel(cs, fmt={level: name}, fontsize=7)
    R, H = c.radius_m, 0.5 * c.height_m
    if sl["kind"] == "axial":
        ax.plot([-R, R, R, -R, -R], [-H, -H, H, H, -H], "k-", lw=1)
        c_, s_ = (round(f(math.radians(sl["azimuth_deg"])), 3) + 0.0 for f in (math.cos, math.sin))
        ax.set_xlabel(f"s along ({c_:g}, {s_:g}, 0) [m]")
        ax.set_ylabel("z [m]")
    else:
        th = np.linspace(0, 2 * np.pi, 200)
        ax.plot(R * np.cos(th), R * np.sin(th), "k-", lw=1)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    if path is not None and len(path) > 1:
        u, v = _axes_coords(sl, path)
        ax.plot(u, v, "r-", lw=1.2, label="path")
    for p, m, lab in marks:
        if _off_plane(sl, p) > 2.0 * cfg.gravity.map.spacing_m:
            continue                                   # only the marks near this slice's plane
        u, v = _axes_coords(sl, [p])
        if m.startswith("w"):                          # white on the map, black-edged to show in the legend too
            ax.plot(u, v, m[1:], ms=7, mfc="white", mec="black", mew=1.2, label=lab)
        else:
            ax.plot(u, v, m, ms=7, mfc="none", mew=1.5, label=lab)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6, loc="upper right")


def _title(sl):
    return (f"axial slice, azimuth {sl['azimuth_deg']:g}°" if sl["kind"] == "axial"
            else f"cross slice z = {sl['z_m']:g} m")


def map_figure(cfg, m, path_m, out_path):
    """One panel per slice of the pair's differential P1 (module docstring)."""
    n = len(m["slices"])
    fig, axes = new_figure(1, n, figsize=(4.6 * n, 6.2))
    marks = [(m["assumed_location_m"], "ws", "assumed"), (m["worst_location_m"], "r^", "worst")]
    for ax, sl in zip(axes[0], m["slices"]):
        _panel(ax, fig, sl, sl["differential_P1_g"], cfg, _title(sl), path_m, marks)
    fig.suptitle(f"Differential A − B P1 acceleration over the interior ({m['n_points']} points); worst "
                 f"{m['worst_differential_P1_accel_g']:.3g} g vs {m['assumed_differential_P1_accel_g']:.3g} g at "
                 f"the assumed location", fontsize=10)
    save(fig, out_path.parent, out_path.stem)


def orders_figure(cfg, m, out_path):
    """The single proof mass's P1 per order on the first slice."""
    sl = m["slices"][0]
    K = sl["proof_mass_P1_per_order_g"].shape[0]
    fig, axes = new_figure(1, K, figsize=(3.4 * K, 5.6))
    for k, ax in enumerate(axes[0]):
        v = sl["proof_mass_P1_per_order_g"][k]
        if not np.any(v[np.isfinite(v)] > 0):
            ax.set_title(f"order {k}: zero", fontsize=9)
            ax.axis("off")
            continue
        _panel(ax, fig, sl, v, cfg, f"order {k}", None, [(m["assumed_location_m"], "ws", "assumed")])
    fig.suptitle(f"Single proof mass: P1 acceleration on y per order, {_title(sl)}", fontsize=10)
    save(fig, out_path.parent, out_path.stem)


def path_figure(cfg, path, out_path):
    """|C₁(t)| along the path with the fixed-location level, the path's EP-fit term and the goal; the path."""
    fig, axes = new_figure(2, 1, figsize=(8, 6.5))
    t, a, p = np.asarray(path["t_s"]), np.asarray(path["accel_g"]), np.asarray(path["p_KB_m"])
    ax = axes[0][0]
    ax.semilogy(t, a, "b.-" if t.size < 3 else "b-", label="differential P1 along the path")
    ax.axhline(path["fixed_location_accel_g"], color="k", ls=":", label="at the release location (fixed)")
    ax.axhline(path["path_accel_g"], color="b", ls="--", label="EP fit of the path's signal")
    ax.axhline(goal_accel_g(cfg), color="r", ls="-", label=r"$\eta$ goal")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[g]")
    ax.legend(fontsize=7)
    ax.set_title(f"Capsule gravity along the detector's path ({path['profile']} profile, travel "
                 f"{path['travel_m']:.3g} m)", fontsize=9)
    ax = axes[1][0]
    for i, name in enumerate("xyz"):
        ax.plot(t, p[:, i], label=f"{name} in K")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("p_KB [m]")
    ax.legend(fontsize=7)
    save(fig, out_path.parent, out_path.stem)


def compensation_figure(cfg, m, comp, arrays, out_path):
    """Before/after along the path and, on the first slice, the compensated map with the candidates."""
    fig, axes = new_figure(1, 2 if m is not None else 1, figsize=(11 if m is not None else 6, 5.6))
    ax = axes[0][0]
    t = np.asarray(arrays["t_s"])
    ax.semilogy(t, arrays["before_g"], "k.-" if t.size < 3 else "k-", label="capsule alone")
    ax.semilogy(t, np.maximum(arrays["after_g"], 1e-40), "g.-" if t.size < 3 else "g-", label="with compensation")
    ax.axhline(goal_accel_g(cfg), color="r", label=r"$\eta$ goal")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("differential P1 along the path [g]")
    ax.legend(fontsize=7)
    ax.set_title("masses: " + ", ".join(f"{v:.3g}" for v in comp["masses_kg"]) + " kg", fontsize=9)
    if m is not None:
        sl = m["slices"][0]
        marks = [(m["assumed_location_m"], "ws", "assumed")]
        for c in cfg.gravity.compensation.candidates:
            if c.kind == "point":
                marks.append((c.p_KM_K_m, "m*", "candidate"))
            else:
                psi = math.radians(sl.get("azimuth_deg", 0.0))
                marks.append(([c.radius_m * math.cos(psi), c.radius_m * math.sin(psi), c.z_m], "mo", "ring"))
        _panel(axes[0][1], fig, sl, arrays["after_map"][0], cfg, "with compensation, " + _title(sl), None, marks)
    save(fig, out_path.parent, out_path.stem)
