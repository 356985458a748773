"""Inject an EP violation into the free-fall Diagram and estimate it back, for two values of eta.

Run: python docs/examples/fall_and_eta_linearity.py
Each fall is 12 s of the full Diagram (long enough for the estimator: T ≥ 2/(f_s − λ)) (plant, capsule gravity, EP violation, Earth's gradient, sensor); the
estimate is the least-squares fit of the spin-frequency line.  The estimates follow the injected values
(linearity in eta), and their difference does not depend on the systematic floor common to both falls.
"""

from eptest_drake.analysis.fall_analysis import analyse_record
from eptest_drake.analysis.simulate import run_fall
from eptest_drake.config import load_config
from eptest_drake.systems import build_fall_diagram

cfg = load_config(text="simulation: {duration_s: 12.0}")
fd = build_fall_diagram(cfg)                    # built once, reused for both falls
est = {}
for eta in (0.0, 1.0e-8):
    rec = run_fall(cfg, fd=fd, eta=eta, progress=None)
    est[eta] = analyse_record(cfg, rec, progress=None)["estimate"]
    print(f"injected eta = {eta:.1e}: estimate {est[eta].eta:.4e} +- {est[eta].sigma:.1e}")
print(f"difference of the estimates: {est[1.0e-8].eta - est[0.0].eta:.4e} (injected difference 1.0e-08)")
