"""The budget's and the estimator's configuration sections (data only)."""

from dataclasses import dataclass

__all__ = ["BudgetConfig", "EstimatorConfig"]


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
