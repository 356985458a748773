"""The detector's natural frequencies, the package's precession and whether any line lands on the spin frequency.

Run: python docs/examples/modes_and_precession.py
Drake linearises the three-body plant (at rest and at steady spin); the paper's Figure 9 has the differential
torsion at 2.999 Hz and the common torsion at 3.486 Hz.
"""

from eptest_drake.analysis.linear_analysis import linear_analysis
from eptest_drake.config import default_config

res = linear_analysis(default_config())
for m in res["rest"]:
    if m.kind == "elastic":
        print(f"{m.frequency_hz:8.4f} Hz  {m.label}")
pre = res["precession"]
print(f"package: {pre['spinner']} spinner, {pre['direction']} precession, "
      f"lambda = {pre['body_frame_hz']:.5f} Hz (body frame)")
c = res["commensurability"]
print(f"paper's condition (no line within {c['flag_within_bins']:g} bins of f_s): "
      f"{'holds' if c['paper_condition'] else 'fails'}")
