"""The package's mass properties from the configuration (parallel-axis theorem, no Drake) against Drake's own
composite inertia of the built plant, and the load-time check of the spin axis."""

import dataclasses

import numpy as np
import pytest

from eptest_drake.config import ConfigError, default_config, validate
from eptest_drake.model.package import package_mass_properties
from eptest_drake.systems.plant import build_detector_plant, package_inertia


def _detector_with_offsets():
    d = default_config().detector
    return dataclasses.replace(
        d, A=dataclasses.replace(d.A, p_BoBcm_B_m=[0.01, -0.02, 0.03]),
        B=dataclasses.replace(d.B, mass_kg=1.7, p_BoBcm_B_m=[-0.04, 0.0, 0.02]),
        C=dataclasses.replace(d.C, p_BoBcm_B_m=[0.0, 0.05, -0.01]))


@pytest.mark.parametrize("detector", [default_config().detector, _detector_with_offsets()], ids=["default", "offsets"])
def test_package_inertia_matches_drakes_composite_inertia(detector):
    mine = package_mass_properties(detector)
    drake = package_inertia(build_detector_plant(detector))          # MultibodyPlant.CalcSpatialInertia
    assert mine.mass_kg == pytest.approx(drake.mass_kg, rel=1e-15)
    assert np.allclose(mine.p_CoScm_C_m, drake.p_CoScm_C_m, rtol=0, atol=1e-15)
    assert np.allclose(mine.I_SScm_C, drake.I_SScm_C, rtol=1e-13, atol=1e-15)
    assert np.allclose(mine.principal_moments, drake.principal_moments, rtol=1e-13)
    assert mine.I_spin == pytest.approx(drake.I_spin, rel=1e-13)


def test_intermediate_axis_package_is_named():
    """I_x between the transverse moments: the configuration loads (the linear analysis gives its divergence,
    with a warning naming C's inertia), the fall analyses refuse it; a minor- and a major-axis package pass,
    classified like the precession formula of the analysis."""
    from eptest_drake.analysis.fall_analysis import precession_line_hz
    from eptest_drake.config import intermediate_axis_message

    cfg = default_config()
    assert package_mass_properties(cfg.detector).spinner == "minor-axis"
    assert intermediate_axis_message(cfg) is None
    mid = dataclasses.replace(cfg.detector, C=dataclasses.replace(cfg.detector.C, inertia_kg_m2=[1.2, 1.0, 1.46]))
    assert package_mass_properties(mid).spinner == "intermediate-axis"
    validate(dataclasses.replace(cfg, detector=mid))                      # a valid configuration
    assert intermediate_axis_message(dataclasses.replace(cfg, detector=mid)).startswith(
        "detector.C.inertia_kg_m2: the package spins about its intermediate")
    with pytest.raises(ConfigError, match=r"detector\.C\.inertia_kg_m2: the package spins about its intermediate"):
        precession_line_hz(dataclasses.replace(cfg, detector=mid), {"precession": {"linearized_elastic_detector": None}})
    major = dataclasses.replace(cfg.detector, C=dataclasses.replace(cfg.detector.C, inertia_kg_m2=[2.0, 1.46, 1.46]))
    p = package_mass_properties(major)
    assert p.spinner == "major-axis" and p.precession_rad_s(1.0) < 0      # retrograde body-frame precession
