"""Meshcat animation of the fall: poses from the recorded states, a self-contained HTML file."""

import dataclasses

import numpy as np
import pytest

from eptest_drake.analysis.simulate import run_fall
from eptest_drake.app.animation import body_poses, write_animation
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
