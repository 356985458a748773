# The detector crossing the capsule during the fall: a ballistic capsule (β = 6000 kg/m²) slowed by the thin air
# from 40 km, the detector released 1 m above the centre and sinking 2 m through it in 28 s, inside a cryostat
# bore of radius 0.5 m; end caps heavier than the wall, a stiffening ring at the equator, and seven candidate
# compensation rings on the wall (0 … 30 kg each) chosen to minimise the f_s differential along the path.
gravity:
  p_KB_K_m: [0.0, 0.1, 1.0]
  capsule:
    top_cap: {areal_density_kg_m2: 40.0}
    bottom_cap: {areal_density_kg_m2: 40.0}
    rings:
      - {mass_kg: 10.0, z_m: 0.0, radius_m: 0.75}
  allowed_volume: {kind: cylinder, radius_m: 0.5, z_min_m: -1.2, z_max_m: 1.2}
  compensation:
    objective: path
    candidates:
      - {kind: ring, z_m: 1.4, radius_m: 0.72, mass_max_kg: 30.0}
      - {kind: ring, z_m: 0.9, radius_m: 0.72, mass_max_kg: 30.0}
      - {kind: ring, z_m: 0.45, radius_m: 0.72, mass_max_kg: 30.0}
      - {kind: ring, z_m: 0.0, radius_m: 0.72, mass_max_kg: 30.0}
      - {kind: ring, z_m: -0.45, radius_m: 0.72, mass_max_kg: 30.0}
      - {kind: ring, z_m: -0.9, radius_m: 0.72, mass_max_kg: 30.0}
      - {kind: ring, z_m: -1.4, radius_m: 0.72, mass_max_kg: 30.0}
simulation:
  capsule_motion: {profile: ballistic, ballistic_coefficient_kg_m2: 6000.0}
