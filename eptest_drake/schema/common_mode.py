"""The configuration section of the common-mode rejection (``common_mode``, ``docs/budget.md``): the mismatch of
proof mass B against A, as distributions, and the common-mode accelerations the budget's ``common_mode`` term
multiplies by the detector's transfer (data only; validation: :mod:`eptest_drake.validation.common_mode`)."""

from dataclasses import dataclass, field

from eptest_drake.schema.noise import DistributionConfig

__all__ = ["MismatchConfig", "CommonModeConfig"]


def _d(kind, mean, width):
    return field(default_factory=lambda: DistributionConfig(kind=kind, mean=mean, width=width))


@dataclass
class MismatchConfig:
    """B against A, each a :class:`~eptest_drake.schema.noise.DistributionConfig` (``fixed``, ``normal``,
    ``uniform``): relative mismatches of the springs' stiffness (all three axes of both springs together), the
    torsion stiffness, the damping, the mass, the electrode gap, the pickup gain and the lever arm (B's value is
    A's × (1 + δ)); ``cm_offset_m``: B's CM moved by a draw per component [m].  Defaults (assumptions,
    ``docs/budget.md``): 1e-4 for the stiffnesses, mass, gap, gain and lever arm (a pair matched and trimmed to
    the 1e-4 rejection GiZero quotes), 1e-2 for the damping, and 1e-6 m for the CM (the campaign's construction
    tolerance)."""
    spring_stiffness: DistributionConfig = _d("normal", 0.0, 1e-4)
    torsion_stiffness: DistributionConfig = _d("normal", 0.0, 1e-4)
    damping: DistributionConfig = _d("normal", 0.0, 1e-2)
    mass: DistributionConfig = _d("normal", 0.0, 1e-4)
    cm_offset_m: DistributionConfig = _d("normal", 0.0, 1e-6)
    electrode_gap: DistributionConfig = _d("normal", 0.0, 1e-4)
    gain: DistributionConfig = _d("normal", 0.0, 1e-4)
    lever_arm: DistributionConfig = _d("normal", 0.0, 1e-4)


@dataclass
class CommonModeConfig:
    """The budget's ``common_mode`` term: ``drag_g`` the residual drag acceleration of the detector package at
    f_s [g] (default 1e-12 g, an assumption), ``allocation_eta`` the share of the goal allocated to the term (the
    matching requirement inverts it; default 1e-15, an assumption), ``seed`` of the Monte Carlo over the
    ``mismatch`` distributions (``budget.release_draws`` draws)."""
    drag_g: float = 1e-12
    allocation_eta: float = 1e-15
    seed: int = 20261222
    mismatch: MismatchConfig = field(default_factory=MismatchConfig)
