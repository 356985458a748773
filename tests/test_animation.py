"""The animation of the fall: poses from the recorded states, a self-contained HTML file from Drake's
Meshcat.StaticHtml(), the capsule drawn, the camera on the detector, no grid, a legend, a time read-out and a
note on scale."""

import base64
import dataclasses
import re

import msgpack
import numpy as np
import pytest

from eptest_drake.analysis.simulate import run_fall
from eptest_drake.app.animation import CAMERA_p_WCam_W, COLORS, body_poses, write_animation
from eptest_drake.config import default_config


@pytest.fixture(scope="module")
def rec_cfg():
    cfg = default_config()
    cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, duration_s=1.0,
                                                                   include_capsule_gravity=False))
    return run_fall(cfg, progress=None), cfg


def test_case_attitude_matches_the_diagrams_record(rec_cfg):
    rec, cfg = rec_cfg
    P = body_poses(cfg, rec.x, 5)
    np.testing.assert_allclose(P["C"][:, :3, :3], rec.R_WC[::5], atol=1e-12)
    # spin about Cx at 0.3 Hz: after 1 s the case has turned by ~2π·0.3 about its x axis
    R = P["C"][-1, :3, :3] @ P["C"][0, :3, :3].T
    assert np.arccos((np.trace(R) - 1) / 2) == pytest.approx(2 * np.pi * 0.3 * rec.t[::5][-1], rel=2e-2)


def test_static_html_is_self_contained(rec_cfg, tmp_path):
    rec, cfg = rec_cfg
    p = write_animation(cfg, rec.t, rec.x, tmp_path / "anim.html")
    text = p.read_text()
    assert text.startswith("<!DOCTYPE html>") or text.lstrip().lower().startswith("<html")
    assert "<script src=" not in text  # the viewer is inlined: works offline
    # the scene and the animation are embedded (msgpack): more frames make a larger file
    short = write_animation(cfg, rec.t, rec.x, tmp_path / "short.html", max_seconds=0.2).stat().st_size
    assert p.stat().st_size > short + 2000


def test_wrong_state_width_is_rejected(rec_cfg):
    _, cfg = rec_cfg
    with pytest.raises(ValueError, match="^x: expected"):
        body_poses(cfg, np.zeros((3, 5)))


def _commands(text: str) -> list:
    """The viewer commands Meshcat.StaticHtml() inlined (msgpack in base64 data URLs)."""
    found = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]+)"\)', text)
    return [msgpack.unpackb(base64.b64decode(b), strict_map_key=False) for b in found]


def test_the_page_draws_the_capsule_and_opens_on_the_detector_without_a_grid(rec_cfg, tmp_path):
    rec, cfg = rec_cfg
    cmds = _commands(write_animation(cfg, rec.t, rec.x, tmp_path / "a.html").read_text())
    by_path = {c.get("path"): c for c in cmds if c["type"] == "set_object"}
    shell = by_path["/capsule/shell"]["object"]["geometries"][0]
    cap = cfg.gravity.capsule
    assert (shell["radiusTop"], shell["height"]) == (cap.radius_m, cap.height_m)
    assert {"/fall/C/shape", "/fall/A/end+", "/fall/A/rod", "/fall/B/outer", "/capsule/cage"} <= set(by_path)
    props = {(c["path"], c["property"]): c["value"] for c in cmds if c["type"] == "set_property"}
    assert props[("/Grid", "visible")] is False
    cam = np.array(props[("/Cameras/default/rotated/<object>", "position")])
    p_WCam = np.array([cam[0], -cam[2], cam[1]])            # the camera's parent frame is W turned y-up
    assert np.allclose(p_WCam, CAMERA_p_WCam_W)
    # on the detector: closer than the case is long x 2, and inside the capsule's wall
    p_KCam = p_WCam + np.asarray(cfg.gravity.p_KB_K_m)
    assert np.linalg.norm(p_WCam) < 2 * 0.4 and np.hypot(p_KCam[0], p_KCam[1]) < cap.radius_m
    anim = [c for c in cmds if c["type"] == "set_animation"][0]["animations"]
    tracks = {a["path"]: a["clip"]["tracks"] for a in anim}
    assert set(tracks) == {"/fall/C", "/fall/A", "/fall/B", "/capsule"}
    # the animated case pose is the recorded one (first frame, and the quaternion is unit)
    P = body_poses(cfg, rec.x, 1)
    first = tracks["/fall/C"][0]["keys"][0]["value"]
    assert np.allclose(first, P["C"][0][:3, 3])
    q = np.array(tracks["/fall/C"][1]["keys"][-1]["value"])
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
    # played in real time: frames per second of the clip = 1 / the frames' spacing in the record
    fps = anim[0]["clip"]["fps"]
    keys = tracks["/fall/C"][0]["keys"]
    assert (keys[-1]["time"] - keys[0]["time"]) / fps == pytest.approx(rec.t[-1] - rec.t[0], abs=1.0 / fps)


def test_the_page_has_a_legend_a_time_readout_and_a_note_on_scale(rec_cfg, tmp_path):
    rec, cfg = rec_cfg
    text = write_animation(cfg, rec.t, rec.x, tmp_path / "a.html").read_text()
    legend = text[text.index("<div id='eptest-legend'"):]
    for _, label in COLORS.values():
        assert label in legend
    assert "id='eptest-time'" in legend and "viewer.animator.time" in legend
    assert f"of {rec.t[-1]:.2f} s" in legend
    assert "nanometres" in legend and "Scale 1:1" in legend
