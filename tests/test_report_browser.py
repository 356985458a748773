"""The report and the animation opened in a real browser (headless Chromium): no console error, every image
decoded, every link resolved, and the animation's canvas showing the detector with its legend, note on scale
and a running time read-out."""

import io
import os
import re
from urllib.parse import unquote, urlparse

import numpy as np
import pytest
from browser import chromium, open_page
from matplotlib.image import imread


@pytest.fixture(scope="module")
def browser():
    if chromium() is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (.ci/run installs it)")
        pytest.skip("chromium is not installed (apt-get install chromium)")
    return open_page


def _unresolved(links, root):
    """Links that leave the output directory or point at nothing."""
    bad = []
    for href in links:
        u = urlparse(href)
        if u.scheme != "file":
            bad.append(href)
            continue
        p = unquote(u.path)
        if not (p.startswith(str(root.resolve())) and os.path.exists(p)):
            bad.append(href)
    return bad


def test_the_checker_catches_errors_broken_images_and_dead_links(browser, tmp_path):
    page = tmp_path / "bad.html"
    page.write_text("<!DOCTYPE html><html><body><img src='missing.png'><a href='nothing.json'>x</a>"
                    "<a href='#nowhere'>y</a><script>console.error('boom'); undefined_function();</script>"
                    "</body></html>")
    rep = browser(page, settle_s=0.3)
    assert any("boom" in e for e in rep.errors) and any("undefined_function" in e for e in rep.errors)
    assert rep.broken_images and rep.missing_anchors == ["#nowhere"]
    assert _unresolved(rep.links, tmp_path) == [(tmp_path / "nothing.json").resolve().as_uri()]


def test_report_page_has_no_error_broken_image_or_dead_link(browser, reduced_report):
    rep = browser(reduced_report / "report.html", settle_s=0.5)
    assert rep.errors == []
    assert rep.info["n_images"] >= 12 and rep.broken_images == []
    assert rep.missing_anchors == [] and len(rep.links) >= 40
    assert _unresolved(rep.links, reduced_report) == []


def test_animation_draws_the_detector_without_errors(browser, reduced_report):
    rep = browser(reduced_report / "animation.html", settle_s=2.0)
    assert rep.errors == []
    w, h = rep.info["canvas"]
    assert w >= 800 and h >= 500
    img = imread(io.BytesIO(rep.screenshot_png), format="png")[..., :3]
    # not blank: the red rod along the spin axis Cx and the blue proof mass B are on screen, near the centre
    red = (img[..., 0] > 0.7) & (img[..., 1] < 0.3) & (img[..., 2] < 0.3)
    blue = (img[..., 2] > 0.6) & (img[..., 0] < 0.45)
    assert red.sum() > 500 and blue.sum() > 500
    ys, xs = np.nonzero(blue)
    assert abs(xs.mean() / img.shape[1] - 0.5) < 0.2 and abs(ys.mean() / img.shape[0] - 0.5) < 0.2
    # the detector fills a good part of the view (the camera opens on it), not ~60 px
    assert xs.max() - xs.min() > 0.08 * img.shape[1]
    # the legend and the note on scale are shown, and the time read-out runs with the animation
    texts = rep.info["texts"]
    assert "proof mass A" in texts["eptest-legend"] and "nanometres" in texts["eptest-scale"]
    m = re.fullmatch(r"t = (\d+\.\d\d) s", texts["eptest-time"])
    assert m and float(m.group(1)) > 0.0
