"""Capsule gravity on a proof mass of your own, order by order, at the paper's worst location.

Run: python docs/examples/capsule_gravity_orders.py
Prints the P1 (spin-frequency) acceleration along the sensitive axis y for each order of the expansion
(0 monopole ... 4 hexadecapole) for a 1 kg hollow aluminium cylinder, equal second moments or not.
"""

from eptest_drake.capsule import capsule_lumps
from eptest_drake.config import load_config
from eptest_drake.engines.gravity import capsule_field, proof_mass_gravity

cfg = load_config(text="""
gravity:
  proof_mass: {kind: hollow_cylinder, mass_kg: 1.0, density_kg_m3: 2700.0,
               radius_m: 0.05, inner_radius_m: 0.04, length_m: 0.1}
""").gravity
lumps = capsule_lumps(cfg.capsule)          # the capsule as point masses (K frame)
T_K = capsule_field(cfg, lumps)             # its potential derivatives at cfg.p_KB_K_m, computed once
names = ["monopole", "dipole", "quadrupole", "octupole", "hexadecapole"]
for equalize in (False, True):
    pm = cfg.proof_mass.__class__(**{**vars(cfg.proof_mass), "equalize_second_moments": equalize})
    og = proof_mass_gravity(cfg, pm, "gravity.proof_mass", lumps, T_K)
    print(f"equal second moments: {equalize}")
    for k, a in enumerate(og.P1_accel_y_g()):
        print(f"  order {k} ({names[k]}): P1 on y = {a:.3e} g")
