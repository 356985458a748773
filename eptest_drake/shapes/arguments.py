"""Argument checks shared by the proof-mass shape modules: one-line ``ValueError`` messages naming the field.

Nothing here is physics.  The kinds and their dimension keywords (SI, lengths in m):

- ``solid_cylinder``: ``radius_m``, ``length_m``;
- ``hollow_cylinder``: ``radius_m``, ``inner_radius_m`` (< ``radius_m``), ``length_m``;
- ``dumbbell``: ``radius_m``, ``length_m`` (each end cylinder), ``rod_radius_m`` (≤ ``radius_m``),
  ``rod_length_m`` (≥ 0);
- ``box``: ``size_m`` (3 full edges along x, y, z);
- ``sphere``: ``radius_m``.
"""

from __future__ import annotations

import math

import numpy as np

from eptest_drake.schema.sections import ConfigError, ProofMassConfig

__all__ = ["positive", "nonnegative", "vector", "validate_proof_mass", "KINDS", "AXES", "DIMENSIONS", "check_positive", "check_nonnegative", "check_order", "check_kind",
           "check_size3", "check_dims", "total_order_grid"]

KINDS = ("solid_cylinder", "hollow_cylinder", "dumbbell", "box", "sphere")
#: body axis name → index (x the spin axis, y the sensitive axis)
AXES = {"x": 0, "y": 1, "z": 2}
#: the dimension keywords each kind needs
DIMENSIONS = {
    "solid_cylinder": ("radius_m", "length_m"),
    "hollow_cylinder": ("radius_m", "inner_radius_m", "length_m"),
    "dumbbell": ("radius_m", "length_m", "rod_radius_m", "rod_length_m"),
    "box": ("size_m",),
    "sphere": ("radius_m",),
}


def check_positive(name, value) -> float:
    """``value`` as a finite float > 0, else ValueError naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a number > 0, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name}: must be > 0, got {value!r}")
    return v


def check_nonnegative(name, value) -> float:
    """``value`` as a finite float ≥ 0, else ValueError naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a number >= 0, got {value!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"{name}: must be >= 0, got {value!r}")
    return v


def check_order(order) -> int:
    """An integral order n ≥ 0 (not a bool, not a float)."""
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 0:
        raise ValueError(f"order: must be an integer >= 0, got {order!r}")
    return int(order)


def check_kind(kind) -> str:
    """One of :data:`KINDS`."""
    if kind not in KINDS:
        raise ValueError(f"kind: must be one of {', '.join(KINDS)}, got {kind!r}")
    return kind


def check_size3(name, size) -> list:
    """Three edge lengths > 0 [m] as a list of floats."""
    try:
        s = [float(v) for v in size]
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be 3 numbers > 0 (edges along x, y, z), got {size!r}") from None
    if len(s) != 3:
        raise ValueError(f"{name}: must be 3 numbers > 0 (edges along x, y, z), got {size!r}")
    for v in s:
        check_positive(name, v)
    return s


def check_dims(kind, dims) -> dict:
    """Validate and normalise the dimension keywords of ``kind``; returns a new dict of floats [m]."""
    need = DIMENSIONS[check_kind(kind)]
    for key in dims:
        if key not in need:
            raise ValueError(f"{key}: not a dimension of a {kind} (expected {', '.join(need)})")
    for key in need:
        if key not in dims:
            raise ValueError(f"{key}: required for a {kind}")
    out = {}
    if kind == "box":
        out["size_m"] = check_size3("size_m", dims["size_m"])
        return out
    out["radius_m"] = check_positive("radius_m", dims["radius_m"])
    if "length_m" in need:
        out["length_m"] = check_positive("length_m", dims["length_m"])
    if kind == "hollow_cylinder":
        out["inner_radius_m"] = check_positive("inner_radius_m", dims["inner_radius_m"])
        if out["inner_radius_m"] >= out["radius_m"]:
            raise ValueError(f"inner_radius_m: must be < radius_m ({out['radius_m']}), got {out['inner_radius_m']}")
    if kind == "dumbbell":
        out["rod_radius_m"] = check_positive("rod_radius_m", dims["rod_radius_m"])
        out["rod_length_m"] = check_nonnegative("rod_length_m", dims["rod_length_m"])
        if out["rod_radius_m"] > out["radius_m"]:
            raise ValueError(f"rod_radius_m: must be <= radius_m ({out['radius_m']}), got {out['rod_radius_m']}")
    return out


def total_order_grid(n: int) -> np.ndarray:
    """k[p, q, r] = p + q + r on the (n+1)³ grid of an integral array (entries with k > n are not held)."""
    i = np.arange(n + 1)
    return i[:, None, None] + i[None, :, None] + i[None, None, :]


# -- checks of a ProofMassConfig, one-line ConfigError naming the field --------------------------------

def positive(name, value):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ConfigError(f"{name}: must be > 0, got {value}")


def nonnegative(name, value):
    if not (math.isfinite(value) and value >= 0):
        raise ConfigError(f"{name}: must be >= 0, got {value}")


def vector(name, value, n=3):
    if len(value) != n or not all(math.isfinite(v) for v in value):
        raise ConfigError(f"{name}: must be {n} finite numbers, got {value}")


def validate_proof_mass(name: str, pm: ProofMassConfig) -> None:
    """Check one proof mass's fields (shape kind, positive sizes, imperfections)."""
    kinds = ("solid_cylinder", "hollow_cylinder", "dumbbell", "box", "sphere")
    if pm.kind not in kinds:
        raise ConfigError(f"{name}.kind: must be one of {', '.join(kinds)}, got {pm.kind!r}")
    positive(f"{name}.mass_kg", pm.mass_kg)
    nonnegative(f"{name}.density_kg_m3", pm.density_kg_m3)
    if pm.kind == "box":
        vector(f"{name}.box_size_m", pm.box_size_m)
        for v in pm.box_size_m:
            positive(f"{name}.box_size_m", v)
    else:
        positive(f"{name}.radius_m", pm.radius_m)
    if pm.kind in ("solid_cylinder", "hollow_cylinder", "dumbbell"):
        positive(f"{name}.length_m", pm.length_m)
    if pm.kind == "hollow_cylinder":
        positive(f"{name}.inner_radius_m", pm.inner_radius_m)
        if pm.inner_radius_m >= pm.radius_m:
            raise ConfigError(f"{name}.inner_radius_m: must be < radius_m ({pm.radius_m}), got {pm.inner_radius_m}")
    if pm.kind == "dumbbell":
        positive(f"{name}.rod_radius_m", pm.rod_radius_m)
        nonnegative(f"{name}.rod_length_m", pm.rod_length_m)
        if pm.rod_radius_m > pm.radius_m:
            raise ConfigError(f"{name}.rod_radius_m: must be <= radius_m ({pm.radius_m}), got {pm.rod_radius_m}")
    if pm.equalize_second_moments and pm.density_kg_m3 <= 0:
        raise ConfigError(f"{name}.density_kg_m3: must be > 0 when equalize_second_moments is true")
    for attr in ("delta_length_rel", "delta_radius_rel"):
        if not (-0.5 < getattr(pm, attr) < 0.5):
            raise ConfigError(f"{name}.{attr}: must be a small relative error in (-0.5, 0.5), got {getattr(pm, attr)}")
    if not (-2.0 < pm.density_gradient_rel < 2.0):
        raise ConfigError(f"{name}.density_gradient_rel: must be in (-2, 2) so density stays positive, "
                          f"got {pm.density_gradient_rel}")
    if pm.density_gradient_axis not in ("x", "y", "z"):
        raise ConfigError(f"{name}.density_gradient_axis: must be x, y or z, got {pm.density_gradient_axis!r}")
    vector(f"{name}.p_BoBcm_B_m", pm.p_BoBcm_B_m)
