"""The budget's, the estimator's and the joint tolerances' configuration sections (data only)."""

from dataclasses import dataclass, field

__all__ = ["BudgetConfig", "EstimatorConfig", "ToleranceConfig", "TolerancesConfig"]


@dataclass
class BudgetConfig:
    """Error budget: the goal [η] (paper: 5e-15), the detector end-of-scale [m], and the window of the plain
    lock-in used for the line-leakage table (one of analysis.spectra.WINDOWS); ``release_draws``: how many draws
    of the ``campaign`` section's release distributions each term is evaluated on (no falls per draw: the terms'
    structure in the phase, the rate error and the CM separation, docs/budget.md); ``tilt_allocation_eta``: the
    share of the goal allocated to the release-tilt term of Earth's gradient (the joint requirement on the axial CM
    separation times the spin axis' tilt)."""
    eta_goal: float = 5e-15
    end_of_scale_m: float = 1e-6
    leakage_window: str = "hann"
    release_draws: int = 1000
    tilt_allocation_eta: float = 2.5e-15


@dataclass
class EstimatorConfig:
    """What the EP estimate of a campaign fall models beyond the signal (``docs/noise.md``).

    ``gradient_template``: subtract the release-tilt term of Earth's gradient predicted from what is known — the
    spin axis' tilt θ_v from the fall's estimated attitude (``campaign.attitude``) and the axial CM separation Δx
    known to ``cm_separation_knowledge_m`` [m] (1σ, a construction measurement) — from each fall's η̂;
    ``template_model_error_rel``: the closed form's own relative error against the Diagram (measured 1.8 % at a
    90° release, docs/budget.md), carried in the predicted residual."""
    gradient_template: bool = True
    cm_separation_knowledge_m: float = 1e-8
    template_model_error_rel: float = 0.025


@dataclass
class ToleranceConfig:
    """One release or construction tolerance (``tolerances.parameters``): ``path``, the configuration field it
    moves (a dotted path, a list element by index, as ``sweep --param`` takes it; its units are the field's,
    named in the path), ``kind`` of its distribution about the configured (nominal) value, ``normal`` (standard
    deviation ``width``) or ``uniform`` (nominal ± ``width``), ``width`` (in the field's units), and ``step``,
    the finite-difference step h of the falls that measure its sensitivity (0: ``width``)."""
    path: str = ""
    kind: str = "normal"
    width: float = 0.0
    step: float = 0.0


def _tol(path, kind, width):
    return ToleranceConfig(path=path, kind=kind, width=width)


def _default_tolerances() -> list:
    """The release and construction tolerances the sweeps and the campaign vary, as deviations from the nominal
    release: the rate error's two components across the spin axis (Cy, horizontal at release; Cz, vertical at
    release, which tilts the spin axis) with σ = 1e-3 rad/s (the campaign's 0.057 deg/s on the magnitude), the
    spin phase at release (σ = 1 deg, this project's assumption), each CM-offset component of A and of B
    (σ = 1 µm, the campaign's), C's I_x (± 10 %, the sweeps' Monte Carlo) and the release position in the
    capsule (σ = 1 mm per component, the campaign's)."""
    out = [_tol("release.rate_error_rad_s[1]", "normal", 1e-3), _tol("release.rate_error_rad_s[2]", "normal", 1e-3),
           _tol("release.spin_phase_deg", "normal", 1.0)]
    out += [_tol(f"detector.{b}.p_BoBcm_B_m[{j}]", "normal", 1e-6) for b in "AB" for j in range(3)]
    out += [_tol("detector.C.inertia_kg_m2[0]", "uniform", 0.095)]
    out += [_tol(f"gravity.p_KB_K_m[{j}]", "normal", 1e-3) for j in range(3)]
    return out


@dataclass
class TolerancesConfig:
    """Joint release and construction tolerances (``eptest-drake tolerances``, ``docs/tolerances.md``).

    ``parameters``: the tolerances (:class:`ToleranceConfig`; default :func:`_default_tolerances`); ``pairs``:
    the pairs of their paths whose interaction ∂²η̂/∂p_i∂p_j is measured ([]: every pair); ``allocation_eta``: the
    share of the goal the tolerances' combined 95 % systematic may take [1] (default half of the 5e-15 goal);
    ``duration_s``: each fall [s] (0: ``simulation.duration_s``; the falls use the ``simulation`` section's
    integrator and gravity flags, noise off); ``linearity_rtol``: how far the ±h and ±2h central differences may
    differ, relative, for a sensitivity to count as linear, beyond ``eta_floor`` (the estimate's numerical floor
    [1], divided by the step); ``sobol_samples``: SALib's base sample N (a power of 2; N (D + 2) surrogate
    evaluations); ``allocation_draws``: the surrogate draws of the 95 % quantiles (their scatter is about 2 % at the
    default on a surrogate dominated by a product term; raise it for less); ``check_draws``: joint draws
    run as full falls to check the surrogate; ``seed``: of those draws and of SALib's sampler; ``store_dir``:
    where finished falls are kept for resuming ("": ``<out>/tolerances_store``)."""
    parameters: list[ToleranceConfig] = field(default_factory=_default_tolerances)
    pairs: list[list[str]] = field(default_factory=list)
    allocation_eta: float = 2.5e-15
    duration_s: float = 0.0
    linearity_rtol: float = 0.05
    eta_floor: float = 1e-18
    sobol_samples: int = 4096
    allocation_draws: int = 20000
    check_draws: int = 3
    seed: int = 20261222
    store_dir: str = ""
