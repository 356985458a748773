"""The configuration schema's sections for the instrument's noise (readout and Brownian force noise of the proof
masses) and for a campaign of falls (the distributions each fall draws its release from).

Re-exported by :mod:`eptest_drake.schema.sections` (one schema); validation: :mod:`eptest_drake.validation.noise`, called by
:func:`eptest_drake.config.validate`.  Units are SI unless the field name says otherwise.  The defaults and the
source of each number: ``docs/noise.md``.
"""

from dataclasses import dataclass, field

__all__ = ["NoiseConfig", "DistributionConfig", "AttitudeKnowledgeConfig", "CampaignConfig", "LOSS_MODELS",
           "DISTRIBUTIONS"]

#: ``noise.loss``: how the suspension dissipates (fluctuation-dissipation: the force noise follows the loss).
LOSS_MODELS = ("viscous", "structural")
#: ``campaign.<draw>.kind``: the distributions a campaign draws from.
DISTRIBUTIONS = ("fixed", "normal", "uniform", "rayleigh")


def _vec(*v):
    return field(default_factory=lambda: list(v))


@dataclass
class NoiseConfig:
    """The instrument's noise (``docs/noise.md``).

    ``active``: false (default) keeps today's fall: the readout noise is the ``sensor`` section's
    (``sensor.white_noise_m_per_rthz``, default 0), no Brownian noise, the suspension's own damping.  True (what
    ``campaign`` and ``report``'s campaign section run with unless ``--no-noise``): the readout noise per channel
    is ``readout_white_m_per_rthz`` [m/√Hz] with 1/f corner ``readout_flicker_corner_hz`` [Hz] (the ``sensor``
    section's white level must then be 0: one home), and each proof mass P (A, B) carries the Brownian force
    noise of its suspension's loss at ``temperature_K[P]`` [K] with quality factor ``quality_factor[P]`` of the
    differential mode (the lowest elastic mode at rest).  ``loss``: ``"viscous"`` (velocity damping; the force
    noise is white) or ``"structural"`` (loss angle φ = 1/Q at every frequency; force noise ∝ 1/f).  The springs
    apply the damping this loss implies (stiffness-proportional, Q at the differential mode; for a structural loss
    the viscous damping equal to it at that mode); the suspension's damping fields must then be 0 (one home).
    """
    active: bool = False
    readout_white_m_per_rthz: float = 2.5e-18
    readout_flicker_corner_hz: float = 0.01
    loss: str = "viscous"
    temperature_K: list[float] = _vec(4.2, 4.2)
    quality_factor: list[float] = _vec(7.0e7, 7.0e7)


@dataclass
class DistributionConfig:
    """A campaign draw: ``kind`` (:data:`DISTRIBUTIONS`): ``"fixed"`` (always ``mean``), ``"normal"`` (mean
    ``mean``, standard deviation ``width``), ``"uniform"`` (``mean`` ± ``width``) or ``"rayleigh"`` (scale
    ``width``, i.e. the magnitude of a 2-D vector of independent N(0, width²) components; ``mean`` unused)."""
    kind: str = "fixed"
    mean: float = 0.0
    width: float = 0.0


@dataclass
class AttitudeKnowledgeConfig:
    """How well the case's attitude is known when the EP template is built (``campaign.attitude``): the
    template uses R̂_WC(t) = R_Wy(tilt) R_WC(t) R_Cx(δφ + δω t), i.e. a spin-phase error ``spin_phase_error_deg``
    δφ [deg] about the spin axis Cx, a rate-knowledge error ``rate_error_rad_s`` δω [rad/s] about it (a phase
    error growing through the fall) and a tilt ``tilt_deg`` of the reference vertical about Wy [deg].  The
    defaults are this project's assumptions (``docs/noise.md``)."""
    spin_phase_error_deg: float = 0.1
    tilt_deg: float = 0.01
    rate_error_rad_s: float = 1e-5


def _d(kind, mean, width):
    return field(default_factory=lambda: DistributionConfig(kind=kind, mean=mean, width=width))


@dataclass
class CampaignConfig:
    """A campaign of falls (``eptest-drake campaign``, ``docs/noise.md``).

    ``falls``: N [1]; ``eta``: the η injected in every fall; ``seed``: fall i draws from its own generator,
    ``SeedSequence([seed, i])`` (its release and its noise); ``duration_s``: each fall [s] (0:
    ``simulation.duration_s``).  Draws per fall (:class:`DistributionConfig`): ``rate_error_deg_s`` (magnitude
    of the release angular-rate error across the spin axis [deg/s]), ``rate_error_direction_deg`` (its direction
    in the Cy–Cz plane from Cy [deg]), ``cm_offset_m`` (added to each component of A's and of B's configured CM
    offset, each its own draw [m]), ``spin_phase_deg`` (C's attitude about Wx at release, from the vertical
    [deg]), ``release_position_m`` (added to each component of the detector's release position
    ``gravity.p_KB_K_m`` in the capsule [m]).  ``goal_eta``: the η a campaign must reach at 95 % (0:
    ``budget.eta_goal``); ``max_falls``: the largest N the η_95(N) curve and the falls-needed search go to.
    ``store_dir``: where finished falls are kept for resuming ("": ``<out>/campaign_store``).  ``attitude``: the
    attitude-knowledge errors each fall's second EP estimate is built with (:class:`AttitudeKnowledgeConfig`).
    """
    falls: int = 8
    eta: float = 0.0
    seed: int = 20261217
    duration_s: float = 0.0
    rate_error_deg_s: DistributionConfig = _d("normal", 0.573, 0.057)
    rate_error_direction_deg: DistributionConfig = _d("uniform", 0.0, 180.0)
    cm_offset_m: DistributionConfig = _d("normal", 0.0, 1e-6)
    spin_phase_deg: DistributionConfig = _d("uniform", 0.0, 180.0)
    release_position_m: DistributionConfig = _d("normal", 0.0, 1e-3)
    goal_eta: float = 0.0
    max_falls: int = 1000
    store_dir: str = ""
    attitude: AttitudeKnowledgeConfig = field(default_factory=AttitudeKnowledgeConfig)
