"""A recording of the fall as one self-contained static HTML page, made by Drake's own Meshcat.

A :class:`pydrake.geometry.Meshcat` (no browser needed: its server only listens on the loopback interface while
the page is made) is given the scene with ``SetObject``/``SetLineSegments``, the camera with
``SetCameraPose`` and the motion as a :class:`pydrake.geometry.MeshcatAnimation`; ``Meshcat.StaticHtml()`` then
returns the page with the viewer and every command inlined (works offline).  It draws the capsule (a
translucent closed cylinder with a wire cage, moving with ``simulation.capsule_accel_W_m_s2``) around the
detector: the case C as a translucent cylinder along its spin axis Cx (a red rod marks Cx), proof mass A and B
from their configured shapes (dumbbell, hollow cylinder, …), all from the recorded plant states.  The camera
opens on the detector, inside the capsule; there is no ground grid (W falls freely).  A legend names every part,
a read-out gives the fall's time, and a note says what the scale hides: the relative displacements of A and B
are nanometres, drawn at 1:1 and so invisible; the animation shows the spin and the precession/nutation of the
package (what the release errors do), not the signal.
"""

import html
from pathlib import Path

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, MeshcatAnimation, MeshcatParams, Rgba
from pydrake.math import RigidTransform, RotationMatrix

from eptest_drake.config import pair_proof_masses
from eptest_drake.shapes.from_config import body_parameters
from eptest_drake.systems.plant import build_detector_plant

from .outputs import write_text

__all__ = ["body_poses", "write_animation", "build_scene", "static_page", "CAMERA_p_WCam_W", "COLORS"]

#: Where the camera opens, in W [m] (it looks at the detector, at Wo): 0.55 m away, inside the capsule.
CAMERA_p_WCam_W = (0.3, -0.42, 0.2)
_CASE = {"radius_m": 0.15, "length_m": 0.40}       # the case C as drawn (it has no shape in the configuration)
_Z_TO_X = RigidTransform(RotationMatrix.MakeYRotation(np.pi / 2))   # Drake's cylinders lie along their z axis
#: Colour (r, g, b, alpha) and legend text of every part drawn.
COLORS = {"capsule": ((0.53, 0.60, 0.67, 0.12), "capsule (translucent, wire cage), falling with the elevator"),
          "case": ((0.60, 0.60, 0.70, 0.25), "case C (translucent)"),
          "axis": ((0.90, 0.10, 0.10, 1.0), "spin axis Cx of the case"),
          "A": ((0.85, 0.45, 0.10, 1.0), "proof mass A"),
          "B": ((0.20, 0.50, 0.85, 1.0), "proof mass B")}


def body_poses(cfg, x, stride: int = 1) -> dict:
    """World poses X_WB (as 4x4 arrays) of C, A, B for every ``stride``-th row of the plant states ``x`` (n, nx).

    The states are those of the detector plant built by :func:`eptest_drake.systems.plant.build_detector_plant`
    with its default joints (the Diagram's plant has the same layout).
    """
    dp = build_detector_plant(cfg.detector)
    plant = dp.plant
    if x.shape[1] != plant.num_multibody_states():
        raise ValueError(f"x: expected {plant.num_multibody_states()} plant states per row, got {x.shape[1]}")
    ctx = plant.CreateDefaultContext()
    names = ("C", "A", "B")
    bodies = {n: plant.GetBodyByName(n) for n in names}
    out = {n: [] for n in names}
    for row in x[::stride]:
        plant.SetPositionsAndVelocities(ctx, row)
        for n, b in bodies.items():
            out[n].append(plant.EvalBodyPoseInWorld(ctx, b).GetAsMatrix4())
    return {n: np.array(v) for n, v in out.items()}


def _rgba(part: str) -> Rgba:
    return Rgba(*COLORS[part][0])


def _cylinder(mc, path, radius, length, part, X=_Z_TO_X):
    mc.SetObject(path, Cylinder(radius, length), _rgba(part))
    mc.SetTransform(path, X)


def _proof_mass(mc, name, pm):
    """The shape of proof mass ``name`` (body frame: x the symmetry axis) as cylinders along Bx."""
    p = body_parameters(pm, f"detector.{name}.shape")
    d, kind, base = p["dims"], p["kind"], f"/fall/{name}"
    if kind == "dumbbell":
        off = (d["rod_length_m"] + d["length_m"]) / 2
        for end, sign in (("end+", 1), ("end-", -1)):
            _cylinder(mc, f"{base}/{end}", d["radius_m"], d["length_m"], name,
                      RigidTransform(_Z_TO_X.rotation(), [sign * off, 0, 0]))
        _cylinder(mc, f"{base}/rod", d["rod_radius_m"], d["rod_length_m"], name)
    elif kind == "hollow_cylinder":
        r, g, b, _ = COLORS[name][0]
        mc.SetObject(f"{base}/outer", Cylinder(d["radius_m"], d["length_m"]), Rgba(r, g, b, 0.55))
        mc.SetTransform(f"{base}/outer", _Z_TO_X)
        mc.SetObject(f"{base}/inner", Cylinder(d["inner_radius_m"], d["length_m"]), Rgba(r, g, b, 0.55))
        mc.SetTransform(f"{base}/inner", _Z_TO_X)
    elif kind == "cylinder":
        _cylinder(mc, f"{base}/body", d["radius_m"], d["length_m"], name)
    else:
        size = max(p["extent_m"], 1e-3)                  # box or sphere: a stand-in of its size
        _cylinder(mc, f"{base}/body", size / 2, size, name)


def _cage(mc, path, radius, height, rings=5, posts=12, n=64):
    """Line segments outlining a vertical cylinder (rings and posts), centred on its frame."""
    start, end = [], []
    th = np.linspace(0.0, 2 * np.pi, n + 1)
    for z in np.linspace(-height / 2, height / 2, rings):
        c = np.column_stack([radius * np.cos(th), radius * np.sin(th), np.full_like(th, z)])
        start.append(c[:-1])
        end.append(c[1:])
    a = np.linspace(0.0, 2 * np.pi, posts, endpoint=False)
    start.append(np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full_like(a, -height / 2)]))
    end.append(np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full_like(a, height / 2)]))
    r, g, b, _ = COLORS["capsule"][0]
    mc.SetLineSegments(path, np.vstack(start).T, np.vstack(end).T, 1.0, Rgba(r * 0.5, g * 0.5, b * 0.5, 0.5))


def build_scene(mc, cfg, t, poses: dict, fps: float) -> MeshcatAnimation:
    """Give ``mc`` (a :class:`~pydrake.geometry.Meshcat`) the scene, the camera and the animation of the
    recording; ``t``: (n,) frame times [s]; ``poses``: :func:`body_poses` at those times; ``fps``: frames per
    second of the animation (1 / the frames' spacing plays the fall in real time).  Returns the animation."""
    cap = cfg.gravity.capsule
    p0 = np.asarray(cfg.gravity.p_KB_K_m, float)              # the detector's place in K at release
    a = np.asarray(cfg.simulation.capsule_accel_W_m_s2, float)
    pair = pair_proof_masses(cfg.detector)
    mc.SetProperty("/Grid", "visible", False)
    mc.SetProperty("/Axes", "visible", False)
    mc.SetObject("/capsule/shell", Cylinder(cap.radius_m, cap.height_m), _rgba("capsule"))
    _cage(mc, "/capsule/cage", cap.radius_m, cap.height_m)
    _cylinder(mc, "/fall/C/shape", _CASE["radius_m"], _CASE["length_m"], "case")
    _cylinder(mc, "/fall/C/axis", 0.004, 2 * _CASE["length_m"], "axis")
    _proof_mass(mc, "A", pair["A"])
    _proof_mass(mc, "B", pair["B"])
    mc.SetCameraPose(np.asarray(CAMERA_p_WCam_W, float), np.zeros(3))
    anim = MeshcatAnimation(fps)
    anim.set_loop_mode(MeshcatAnimation.LoopMode.kLoopOnce)
    anim.set_clamp_when_finished(True)
    for k, tk in enumerate(t):
        for n in ("C", "A", "B"):
            anim.SetTransform(k, f"/fall/{n}", RigidTransform(poses[n][k]))
        anim.SetTransform(k, "/capsule", RigidTransform(-p0 + 0.5 * a * (tk - t[0]) ** 2))
    mc.SetAnimation(anim)
    return anim


def _overlay(t0: float, t1: float) -> str:
    """The legend, the time read-out and the note on scale, as HTML over the viewer."""
    def swatch(part):
        r, g, b, _ = COLORS[part][0]
        return (f"<li><span style='display:inline-block;width:1em;height:1em;margin-right:.4em;vertical-align:"
                f"middle;background:rgb({r * 255:.0f},{g * 255:.0f},{b * 255:.0f})'></span>"
                f"{html.escape(COLORS[part][1])}</li>")
    items = "".join(swatch(p) for p in COLORS)
    return (
        "<div id='eptest-legend' style='position:fixed;left:8px;top:8px;max-width:330px;background:rgba(255,255,255,"
        ".85);font:12px sans-serif;padding:6px 8px;border-radius:4px;z-index:10'>"
        f"<strong>The free fall</strong> <span id='eptest-time'>t = {t0:.2f} s</span> of {t1:.2f} s"
        f"<ul style='list-style:none;padding:0;margin:.4em 0'>{items}</ul>"
        "<div id='eptest-scale'>Scale 1:1.  The motions of A and B relative to the case are nanometres and so "
        "invisible here; what moves is the spin of the package and its precession and nutation (the release "
        "errors), not the EP signal.  Play, pause and scrub under Animations (top right).</div></div>"
        "<script>setInterval(function () { if (typeof viewer !== 'undefined' && viewer.animator) {"
        f"document.getElementById('eptest-time').textContent = 't = ' + ({t0!r} + viewer.animator.time)"
        ".toFixed(2) + ' s'; } }, 100);</script>")


def static_page(mc, t0: float, t1: float) -> str:
    """``mc.StaticHtml()`` with :func:`_overlay` (legend, time of the fall from ``t0`` to ``t1`` [s], scale)."""
    page = mc.StaticHtml()
    if "</body>" not in page:
        raise RuntimeError("Meshcat.StaticHtml() returned a page without </body>; cannot add the legend")
    i = page.rindex("</body>")
    return page[:i] + _overlay(t0, t1) + page[i:]


def write_animation(cfg, t, x, path, fps: float = 25.0, max_seconds: float | None = None) -> Path:
    """Record the fall sampled at times ``t`` (n,) with plant states ``x`` (n, nx) and write ``path`` (HTML)."""
    t = np.asarray(t)
    if max_seconds is not None:
        keep = t <= t[0] + max_seconds
        t, x = t[keep], x[keep]
    dt = np.median(np.diff(t))
    stride = max(1, int(round(1.0 / (fps * dt))))
    poses = body_poses(cfg, x, stride)
    mc = Meshcat(MeshcatParams(host="localhost"))
    try:
        ts = t[::stride]
        build_scene(mc, cfg, ts, poses, 1.0 / (stride * dt))
        text = static_page(mc, float(ts[0]), float(ts[-1]))
    finally:
        del mc
    path = Path(path)
    write_text(path, text)
    return path
