"""The README's "Python API" examples run as written, and their results agree with independent values: the
injected EP violation, and Newton's closed form for a uniform ball and a point mass."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from eptest_drake.model.constants import G

README = Path(__file__).resolve().parent.parent / "README.md"


def _api_blocks():
    """The ```python blocks of the README section "## Python API", in order."""
    text = README.read_text(encoding="utf-8")
    m = re.search(r"^## Python API\n(.*?)(?=^## )", text, flags=re.S | re.M)
    assert m, "README has no '## Python API' section"
    return re.findall(r"^```python\n(.*?)^```", m.group(1), flags=re.S | re.M)


def _run(code: str) -> dict:
    ns = {"__name__": "readme_example"}
    exec(compile(code, str(README), "exec"), ns)
    return ns


def test_readme_has_the_examples():
    blocks = _api_blocks()
    assert len(blocks) == 5
    assert "ep.simulate" in blocks[0] and "ep.budget" in blocks[1] and "ep.campaign" in blocks[2]
    assert "build_fall_diagram" in blocks[3] and "add_capsule_gravity" in blocks[4]
    # every record is long enough for its estimate to mean something
    for b in blocks[:4]:
        assert all(float(v) >= 10.0 for v in re.findall(r"duration_s: ([0-9.]+)", b)), b


def test_readme_front_door_fall_recovers_the_injected_eta(capsys, recwarn):
    import eptest_drake
    ns = _run(_api_blocks()[0])
    fall = ns["fall"]
    assert isinstance(fall, eptest_drake.app.results.SimulateResult)
    assert fall.record.t[-1] == pytest.approx(12.0) and fall["eta_injected"] == 1e-11
    assert 0 < fall.sigma < 0.3e-11 and abs(fall.eta - 1e-11) < 5 * fall.sigma
    assert json.loads(fall.to_json())["eta_estimate"] == fall.eta
    assert not [w for w in recwarn if issubclass(w.category, eptest_drake.RecordTooShortWarning)]
    assert capsys.readouterr().out.startswith("eta = ")


def test_readme_front_door_budget_bounds_its_total_at_95_percent():
    ns = _run(_api_blocks()[1])
    b = ns["budget"]
    assert b["total_upper_95_eta"] == pytest.approx(b["total_95_over_releases_eta"] + norm.ppf(0.975)
                                                    * b["total_sigma_eta"], rel=1e-12)
    assert b["verdict"] == ("met" if b["total_upper_95_eta"] < b["goal_eta"] else "NOT met")
    assert json.loads(b.to_json())["provenance"]["config_sha256"]


def test_readme_front_door_campaign_of_two_falls():
    ns = _run(_api_blocks()[2])
    c = ns["camp"]
    assert c["n_falls"] == 2 and [f["index"] for f in c["falls"]] == [0, 1]
    sigma_1 = c["statistical"]["per_fall_sigma_eta"]
    from scipy.stats import t as student_t
    assert c["eta_95"] == pytest.approx(abs(c["systematic"]["eta_bias"]) + student_t.ppf(0.975, 1) * sigma_1
                                        / np.sqrt(2), rel=1e-12)
    assert c["store"] is None                                  # the Python call writes no file


def test_readme_fall_example_recovers_the_injected_eta(capsys):
    ns = _run(_api_blocks()[3])
    eta = ns["cfg"].simulation.eta
    assert eta == 1e-11 and ns["record"].t[-1] == pytest.approx(12.0)
    est = ns["estimate"]
    assert 0 < est.sigma < 0.3 * eta                     # a 12 s fall resolves it...
    assert abs(est.eta - eta) < 5 * est.sigma           # ...and finds the injected value
    assert capsys.readouterr().out.startswith("eta = ")


def test_a_short_record_warns_in_python():
    import warnings

    import eptest_drake as ep
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        ep.simulate({"simulation": {"duration_s": 3.0}}, progress=False)
    assert any(issubclass(x.category, ep.RecordTooShortWarning) for x in w)
    assert issubclass(ep.RecordTooShortWarning, ep.EptestWarning)


def test_the_config_forms_agree(tmp_path):
    import eptest_drake as ep
    from eptest_drake.config import ConfigError, dump_config, load_config
    want = dump_config(load_config(text="simulation: {duration_s: 12.0}"))
    f = tmp_path / "c.yaml"
    f.write_text("simulation: {duration_s: 12.0}\n")
    for form in ({"simulation": {"duration_s": 12.0}}, "simulation: {duration_s: 12.0}", f, str(f),
                 load_config(text="simulation: {duration_s: 12.0}")):
        assert dump_config(ep.as_config(form)) == want
    assert dump_config(ep.as_config("paper")) != dump_config(ep.as_config(None))
    for bad in ({"simulation": {"no_such_key": 1}}, "no_such_file.yaml", 3.0):
        with pytest.raises(ConfigError):
            ep.as_config(bad)


def test_readme_own_plant_example_is_newtons_point_mass():
    ns = _run(_api_blocks()[4])
    m, M, r = 2.0, 500.0, 1.0
    a = G * M / r ** 2
    # the force on the ball at rest: toward the lump (+z), G M m / r², every higher order zero for a ball
    assert ns["F_W"] == pytest.approx([0.0, 0.0, G * M * m / r ** 2], rel=1e-12, abs=1e-12 * G * M * m)
    # after 1 s of free fall towards it: ½ a t² (the change of r over 1.7e-8 m is negligible)
    assert ns["z_ball"] == pytest.approx(0.5 * a * 1.0 ** 2, rel=1e-6)
