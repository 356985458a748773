"""The figure style and what the figures draw: the numerical floor, the η goal's level, labels that do not overlap,
one dpi and the three formats."""

import json

import matplotlib
import numpy as np
import pytest
from matplotlib.image import imread

from eptest_drake.analysis.fall_analysis import analyse_record
from eptest_drake.analysis.simulate import run_fall
from eptest_drake.app import figures
from eptest_drake.app.cli import main
from eptest_drake.app.commands.gravity_figures import numerical_floor, rounding_twin
from eptest_drake.app.commands.simulate_figures import goal_amplitude_m
from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import load_config
from eptest_drake.engines.gravity import capsule_field, proof_mass_gravity
from eptest_drake.model.harmonics import spin_angles
from eptest_drake.shapes import body_from_config


def test_numerical_floor_finds_added_noise_and_spares_the_signal():
    phi = spin_angles(360)
    k = 2                                                    # band limit P0 … P3
    signal = np.column_stack([1e-3 * np.cos(phi), 2e-3 * np.sin(3 * phi), np.full_like(phi, 5e-4)])
    rng = np.random.default_rng(1)
    noise = 1e-12 * rng.standard_normal(signal.shape)
    amp, smp = numerical_floor(signal + noise, signal, k)    # the twin without the noise: differs by it
    assert 1e-12 < smp < 1e-10                               # the noise's size, not the signal's
    assert 1e-14 < amp < 1e-11
    assert amp < 5e-4 / 100                                  # every true harmonic stands far above it
    # out-of-band content alone (an identical twin) is found too: a P7 term where only P0…P3 may live
    leak = signal + 1e-9 * np.cos(7 * phi)[:, None]
    amp2, _ = numerical_floor(leak, leak, k)
    assert amp2 == pytest.approx(2 * 1e-9, rel=1e-6)         # FLOOR_MARGIN × the leaked amplitude


def test_the_perfect_bodys_quadrupole_force_is_below_the_floor():
    """Equal second moments: the quadrupole force vanishes exactly (its integrals are isotropic and the field
    is harmonic), so whatever is computed is rounding and must sit under the floor; the imperfect body's is
    far above it."""
    cfg = load_config(text="gravity: {capsule: {n_nodes: 4000}}").gravity
    lumps = capsule_lumps(cfg.capsule)
    T = capsule_field(cfg, lumps)
    og = proof_mass_gravity(cfg, cfg.proof_mass, "gravity.proof_mass", lumps, T)
    tw = rounding_twin(cfg, lumps, body_from_config(cfg.proof_mass, cfg.max_order), T)
    amp, smp = numerical_floor(og.force_B[:, 2], tw.force_B[:, 2], 2)
    assert np.abs(og.force_B[:, 2]).max() <= smp
    assert np.abs(og.force_B[:, 4]).max() > 1e6 * numerical_floor(og.force_B[:, 4], tw.force_B[:, 4], 4)[1]


def test_goal_level_is_the_fitted_line_of_an_injected_goal(tmp_path):
    """The η-goal level of Figure 12 equals the EP line the estimator reports for a fall with η = the goal."""
    cfg = load_config(text="simulation: {duration_s: 6.0, eta: 1.0e-9, include_capsule_gravity: false, "
                           "include_earth_gradient: false}")
    rec = run_fall(cfg, progress=None)
    ana = analyse_record(cfg, rec, progress=None)
    level = goal_amplitude_m(1.0e-9, ana["response"]["y"], rec.g_local)
    assert ana["signal"]["amplitude_m"] == pytest.approx(level, rel=0.05)


def test_math_labels_and_line_labels_do_not_overlap():
    assert figures.math_label("2f_s+λ") == r"2$f_s$+$\lambda$"
    assert figures.math_label("f[differential torsion]") == "differential torsion"
    fig, ax = figures.new_figure(1, 1, figsize=(8, 4), squeeze=True)
    ax.set_xscale("log")
    ax.set_xlim(0.01, 100)
    xs = [0.085, 0.17, 0.3, 0.6, 3.0, 3.49, 41.9, 42.7, 43.4, 44.2, 48.3, 50.0]
    figures.label_lines(ax, [(x, f"line {i}") for i, x in enumerate(xs)], log=True)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    boxes = sorted((t.get_window_extent(r) for t in ax.texts), key=lambda b: b.x0)
    assert len(boxes) == len(xs)
    for a, b in zip(boxes, boxes[1:]):
        assert a.x1 <= b.x0 + 0.5                           # side by side, never on top of each other
    figures.plt.close(fig)


@pytest.mark.parametrize("fmt", figures.FORMATS)
def test_every_format_at_one_dpi(tmp_path, fmt):
    figures.set_format(fmt)
    try:
        fig, ax = figures.new_figure(1, 1, figsize=(4, 3), squeeze=True)
        ax.plot([0, 1], [0, 1])
        name = figures.save(fig, tmp_path, "f")
    finally:
        figures.set_format("png")
    assert name == f"f.{fmt}" and (tmp_path / name).stat().st_size > 0
    head = (tmp_path / name).read_bytes()[:5]
    assert head == {"png": b"\x89PNG\r", "svg": b"<?xml", "pdf": b"%PDF-"}[fmt]
    if fmt != "svg":                                        # the PNG (a PDF's preview too) at the one dpi
        img = imread(tmp_path / "f.png")
        assert img.shape[:2] == (3 * figures.DPI, 4 * figures.DPI)
    with pytest.raises(ValueError, match="format"):
        figures.set_format("jpg")


def test_cli_writes_the_requested_format(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("gravity:\n  spin_angles: 32\n  capsule: {n_nodes: 2000}\n")
    assert main(["--config", str(cfg), "--out", str(tmp_path / "o"), "similarity", "--format", "svg", "-q"]) == 0
    assert (tmp_path / "o" / "fig6_similarity.svg").read_text().lstrip().startswith("<?xml")
    assert not (tmp_path / "o" / "fig6_similarity.png").exists()
    with pytest.raises(SystemExit) as e:
        main(["--out", str(tmp_path / "o"), "--format", "tiff", "similarity"])
    assert e.value.code == 2 and capsys.readouterr().err.startswith("error: --format: invalid choice")
    json.loads((tmp_path / "o" / "similarity.json").read_text())


def test_the_cli_format_lasts_one_command(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("gravity:\n  spin_angles: 32\n  capsule: {n_nodes: 2000}\n")
    assert main(["-q", "--config", str(cfg), "--out", str(tmp_path), "similarity", "--format", "pdf"]) == 0
    assert figures.figure_format() == "png"


def test_the_style_is_one_style_sheet_and_importing_the_figures_keeps_the_backend():
    """The style comes from the package's .mplstyle file (its rcParams applied), and importing the figure
    module leaves the session's backend alone; the command line selects Agg."""
    import subprocess
    import sys

    from eptest_drake.app import figures
    assert figures.STYLE_FILE.suffix == ".mplstyle" and figures.STYLE["savefig.dpi"] == figures.DPI
    assert matplotlib.rcParams["mathtext.fontset"] == figures.STYLE["mathtext.fontset"]
    code = ("import matplotlib; matplotlib.use('svg'); import eptest_drake.app.figures as f; "
            "assert matplotlib.get_backend() == 'svg', matplotlib.get_backend(); f.use_file_backend(); "
            "assert matplotlib.get_backend().lower() == 'agg'")
    subprocess.run([sys.executable, "-c", code], check=True)
