"""A recording of the fall as one self-contained static HTML page (Drake's Meshcat viewer, works offline).

No Meshcat server is started: the page is Drake's own viewer (``drake/geometry/meshcat.html`` and
``meshcat.js``, inlined) fed with the scene and the animation as viewer commands (``set_object``,
``set_transform``, ``set_property``, ``set_animation``) embedded in the page.  It draws the capsule (a
translucent closed cylinder with a wire cage, moving with ``simulation.capsule_accel_W_m_s2``) around the
detector: the case C as a translucent cylinder along its spin axis Cx (a red rod marks Cx), proof mass A and B
from their configured shapes (dumbbell, hollow cylinder, …), all from the recorded plant states.  The camera
opens on the detector, inside the capsule; there is no ground grid (W falls freely).  The relative
displacements of A and B are nanometres and invisible at this scale: the animation shows the spin and the
precession/nutation of the package (what the release errors do), not the signal.
"""

import json
import uuid
from pathlib import Path

import numpy as np
from pydrake.common import FindResourceOrThrow
from pydrake.math import RigidTransform, RotationMatrix

from eptest_drake.config import pair_proof_masses
from eptest_drake.shapes.from_config import body_parameters
from eptest_drake.systems.plant import build_detector_plant

from .outputs import write_text

__all__ = ["body_poses", "write_animation", "scene_commands", "CAMERA_p_WCam_W"]

#: Where the camera opens, in W [m] (it looks at the detector, at Wo): 0.55 m away, inside the capsule.
CAMERA_p_WCam_W = (0.3, -0.42, 0.2)
_CASE = {"radius_m": 0.15, "length_m": 0.40}       # the case C as drawn (it has no shape in the configuration)
_R_Y_TO_X = RotationMatrix.MakeZRotation(-np.pi / 2)   # three.js cylinders lie along their y axis
_R_Y_TO_Z = RotationMatrix.MakeXRotation(np.pi / 2)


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


def _mesh(path, radius, height, color, opacity=1.0, X=RigidTransform(), inner=False, segments=48):
    """``set_object`` of a cylinder (three.js: along its y axis; ``inner``: open-ended) placed by ``X``."""
    g, m = str(uuid.uuid4()), str(uuid.uuid4())
    mat = {"uuid": m, "type": "MeshPhongMaterial", "color": int(color), "transparent": opacity < 1.0,
           "opacity": opacity, "side": 2, "depthWrite": opacity >= 1.0}
    geo = {"uuid": g, "type": "CylinderGeometry", "radiusTop": radius, "radiusBottom": radius, "height": height,
           "radialSegments": segments, "heightSegments": 1, "openEnded": inner}
    obj = {"uuid": str(uuid.uuid4()), "type": "Mesh", "geometry": g, "material": m,
           "matrix": X.GetAsMatrix4().T.reshape(-1).tolist()}            # three.js: column-major
    return {"type": "set_object", "path": path,
            "object": {"metadata": {"version": 4.5, "type": "Object"}, "geometries": [geo], "materials": [mat],
                       "object": obj}}


def _proof_mass(name, pm, color) -> list:
    """The shape of proof mass ``name`` (body frame: x the symmetry axis) as cylinders along Bx."""
    p = body_parameters(pm, f"detector.{name}.shape")
    d, kind, base = p["dims"], p["kind"], f"/fall/{name}"
    along_x = RigidTransform(_R_Y_TO_X)
    if kind == "dumbbell":
        r, L, rr, rl = d["radius_m"], d["length_m"], d["rod_radius_m"], d["rod_length_m"]
        off = (rl + L) / 2
        return [_mesh(f"{base}/end+", r, L, color, X=RigidTransform(_R_Y_TO_X, [off, 0, 0])),
                _mesh(f"{base}/end-", r, L, color, X=RigidTransform(_R_Y_TO_X, [-off, 0, 0])),
                _mesh(f"{base}/rod", rr, rl, color, X=along_x)]
    if kind == "hollow_cylinder":
        return [_mesh(f"{base}/outer", d["radius_m"], d["length_m"], color, 0.55, along_x, inner=True),
                _mesh(f"{base}/inner", d["inner_radius_m"], d["length_m"], color, 0.55, along_x, inner=True)]
    if kind == "cylinder":
        return [_mesh(f"{base}/body", d["radius_m"], d["length_m"], color, X=along_x)]
    size = max(p["extent_m"], 1e-3)
    return [_mesh(f"{base}/body", size / 2, size, color, X=along_x)]   # box or sphere: a stand-in of its size


def _cage(path, radius, height, color, rings=5, posts=12, n=64):
    """``set_object`` of line segments outlining a vertical cylinder (rings and posts), centred on its frame."""
    pts = []
    th = np.linspace(0.0, 2 * np.pi, n + 1)
    for z in np.linspace(-height / 2, height / 2, rings):
        c = np.column_stack([radius * np.cos(th), radius * np.sin(th), np.full_like(th, z)])
        pts += [p for i in range(n) for p in (c[i], c[i + 1])]
    for a in np.linspace(0.0, 2 * np.pi, posts, endpoint=False):
        pts += [np.array([radius * np.cos(a), radius * np.sin(a), -height / 2]),
                np.array([radius * np.cos(a), radius * np.sin(a), height / 2])]
    g, m = str(uuid.uuid4()), str(uuid.uuid4())
    geo = {"uuid": g, "type": "BufferGeometry", "data": {"attributes": {"position": {
        "itemSize": 3, "type": "Float32Array", "array": np.asarray(pts).reshape(-1).tolist(), "normalized": False}}}}
    mat = {"uuid": m, "type": "LineBasicMaterial", "color": int(color), "transparent": True, "opacity": 0.5}
    obj = {"uuid": str(uuid.uuid4()), "type": "LineSegments", "geometry": g, "material": m,
           "matrix": np.eye(4).reshape(-1).tolist()}
    return {"type": "set_object", "path": path,
            "object": {"metadata": {"version": 4.5, "type": "Object"}, "geometries": [geo], "materials": [mat],
                       "object": obj}}


def _track(frames, X_list, fps):
    pos = [{"time": k, "value": X[:3, 3].tolist()} for k, X in zip(frames, X_list)]
    quat = []
    for k, X in zip(frames, X_list):
        q = RotationMatrix(X[:3, :3]).ToQuaternion()
        quat.append({"time": k, "value": [q.x(), q.y(), q.z(), q.w()]})
    return {"fps": fps, "name": "default", "tracks": [{"name": ".position", "type": "vector3", "keys": pos},
                                                      {"name": ".quaternion", "type": "quaternion", "keys": quat}]}


def scene_commands(cfg, t, poses: dict, fps: float) -> list:
    """The viewer commands of the recording: scene, camera, animation (plain JSON-able dicts).

    ``t``: (n,) frame times [s]; ``poses``: :func:`body_poses` at those times."""
    cap = cfg.gravity.capsule
    p0 = np.asarray(cfg.gravity.p_KB_K_m, float)              # the detector's place in K at release
    a = np.asarray(cfg.simulation.capsule_accel_W_m_s2, float)
    pair = pair_proof_masses(cfg.detector)
    cmds = [{"type": "set_property", "path": "/Grid", "property": "visible", "value": False},
            {"type": "set_property", "path": "/Axes", "property": "visible", "value": False},
            _mesh("/capsule/shell", cap.radius_m, cap.height_m, 0x8899AA, 0.12, RigidTransform(_R_Y_TO_Z)),
            _cage("/capsule/cage", cap.radius_m, cap.height_m, 0x445566),
            _mesh("/fall/C/shape", _CASE["radius_m"], _CASE["length_m"], 0x9999B3, 0.25, RigidTransform(_R_Y_TO_X)),
            _mesh("/fall/C/axis", 0.004, 2 * _CASE["length_m"], 0xE61A1A, X=RigidTransform(_R_Y_TO_X))]
    cmds += _proof_mass("A", pair["A"], 0xD9731A) + _proof_mass("B", pair["B"], 0x3380D9)
    c = np.asarray(CAMERA_p_WCam_W, float)
    cmds += [{"type": "set_property", "path": "/Cameras/default/rotated/<object>", "property": "position",
              "value": [c[0], c[2], -c[1]]},                   # the camera's parent frame is W turned y-up
             {"type": "set_target", "value": [0.0, 0.0, 0.0]}]
    frames = list(range(len(t)))
    anims = [{"path": f"/fall/{n}", "clip": _track(frames, poses[n], fps)} for n in ("C", "A", "B")]
    X_WK = [RigidTransform(-p0 + 0.5 * a * (tk - t[0]) ** 2).GetAsMatrix4() for tk in t]
    anims.append({"path": "/capsule", "clip": _track(frames, X_WK, fps)})
    cmds.append({"type": "set_animation", "animations": anims, "options": {"play": True, "repetitions": 1}})
    return cmds


def _page(cmds: list) -> str:
    """Drake's viewer page with its script inlined and the server connection replaced by ``cmds``."""
    page = Path(FindResourceOrThrow("drake/geometry/meshcat.html")).read_text(encoding="utf-8")
    js = Path(FindResourceOrThrow("drake/geometry/meshcat.js")).read_text(encoding="utf-8")
    tag = '<script type="text/javascript" src="meshcat.js"></script>'
    begin, end = "<!-- CONNECTION BLOCK BEGIN -->", "<!-- CONNECTION BLOCK END -->"
    if tag not in page or begin not in page or end not in page:
        raise RuntimeError("Drake's meshcat.html has an unexpected layout; cannot write a static page")
    feed = (f"const recorded_commands = {json.dumps(cmds)};\n"
            "for (const cmd of recorded_commands) { viewer.handle_command(cmd); }\n")
    page = page[:page.index(begin)] + feed + page[page.index(end) + len(end):]
    return page.replace(tag, "<script>" + js.replace("</script", "<\\/script") + "</script>")


def write_animation(cfg, t, x, path, fps: float = 25.0, max_seconds: float | None = None) -> Path:
    """Record the fall sampled at times ``t`` (n,) with plant states ``x`` (n, nx) and write ``path`` (HTML)."""
    t = np.asarray(t)
    if max_seconds is not None:
        keep = t <= t[0] + max_seconds
        t, x = t[keep], x[keep]
    dt = np.median(np.diff(t))
    stride = max(1, int(round(1.0 / (fps * dt))))
    poses = body_poses(cfg, x, stride)
    path = Path(path)
    write_text(path, _page(scene_commands(cfg, t[::stride], poses, 1.0 / (stride * dt))))
    return path
