"""A small release-tolerance sweep on a local Dask cluster: peak |y_A - y_B| against the release rate error.

Run: python docs/examples/small_sweep.py
Four cases of a 1 s fall on 1 worker (the dashboard address is printed); finished cases are kept in a store,
so running it again only reads them back.  Dask's worker processes import this file, hence ``main()``.
"""

import tempfile

from eptest_drake.analysis.sweeps import grid_sweep, run_cases
from eptest_drake.config import dump_config, load_config


def main():
    cfg = load_config(text="sweep: {duration_s: 1.0}")
    sweep = grid_sweep("rate_error", {"rate_error_deg_s": [0.0, 0.1, 1.0, 10.0]}, seed=cfg.sweep.seed)
    with tempfile.TemporaryDirectory() as store:
        records = run_cases(dump_config(cfg), sweep.cases, workers=1, store=store, progress=print)
    for r in records:
        print(f"rate error {r['overrides']['rate_error_deg_s']:5.1f} deg/s: peak |y_A - y_B| = "
              f"{r['result']['peak_m']:.3e} m")


if __name__ == "__main__":     # Dask starts worker processes that import this file: run only as a script
    main()
