"""The typed results of the Python API (:mod:`eptest_drake.app.api`): one class per command, each holding the
command's JSON (:meth:`Result.to_json`, :meth:`Result.to_dict`, ``result["key"]``) and, where a figure belongs,
drawing it on a matplotlib axes (:meth:`Result.plot`).  The warning category of the package is
:class:`EptestWarning`; a record too short for its estimate is :class:`RecordTooShortWarning`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from . import jsonio

__all__ = ["EptestWarning", "RecordTooShortWarning", "Result", "GravityResult", "ModesResult", "SimulateResult",
           "BudgetResult", "CampaignResult", "DesignResult", "emit_warnings"]


class EptestWarning(UserWarning):
    """A warning of eptest-drake: a result that holds with a qualification (the command line prints it as a
    ``warning:`` line on stderr)."""


class RecordTooShortWarning(EptestWarning):
    """The record is too short to tell the precession line λ from f_s: its lines are not identified and its EP
    estimate means nothing (the estimator needs T ≥ 2/(f_s − λ))."""


def emit_warnings(messages, stacklevel: int = 3) -> None:
    """Each message as :func:`warnings.warn`: a too-short record as :class:`RecordTooShortWarning`, the others
    as :class:`EptestWarning`."""
    for m in messages or ():
        short = "lines not identified" in m or "too short" in m
        warnings.warn(m, RecordTooShortWarning if short else EptestWarning, stacklevel=stacklevel)


def _axes(ax):
    """``ax``, or a new axes of a new figure in the package's style."""
    if ax is not None:
        return ax
    from .figures import new_figure                 # Deferred: figures loads pyplot, only when a plot is asked
    return new_figure(1, 1, figsize=(8, 4.6))[1][0][0]


@dataclass
class Result:
    """A command's result: ``data`` is the command's JSON (without its provenance), ``config_yaml`` the effective
    configuration it ran on."""

    data: dict
    config_yaml: str = ""

    def to_dict(self) -> dict:
        """The command's JSON as a dictionary, with its provenance (what ``--json`` prints)."""
        return {**self.data, "provenance": jsonio.provenance(self.config_yaml)}

    def to_json(self) -> str:
        """The command's JSON as ``eptest-drake --json COMMAND`` prints it (strict JSON, with provenance)."""
        return jsonio.dumps(self.to_dict())

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

    def keys(self):
        return self.data.keys()

    @property
    def warnings(self) -> list:
        """The warnings that qualify the result (also issued as :class:`EptestWarning`)."""
        return list(self.data.get("warnings", []))

    def plot(self, ax=None):
        raise NotImplementedError(f"{type(self).__name__} has no figure")


@dataclass
class GravityResult(Result):
    """``gravity``: ordered capsule gravity at the worst location, the A − B differential, the spherical multipole
    moments (``data["multipoles_qlm"]``), the map and the path."""

    def plot(self, ax=None):
        """The P1 acceleration on y per order [g] of the proof mass, of A, of B and the A − B differential
        (absolute values, log scale; integer order ticks).  Returns the axes."""
        ax = _axes(ax)
        from matplotlib.ticker import MaxNLocator   # Deferred: matplotlib only when a plot is asked
        rows = {"proof mass": self.data["orders"], "A": self.data["pair"]["orders_A"],
                "B": self.data["pair"]["orders_B"]}
        for (lab, r), mk in zip(rows.items(), "osD"):
            ax.semilogy([o["order"] for o in r], [abs(o["P1_accel_g"]) or np.nan for o in r], marker=mk, label=lab)
        d = self.data["pair"]["differential_P1_per_order_g"]
        ax.semilogy(range(len(d)), [abs(v) or np.nan for v in d], "k^--", label="A $-$ B")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("order of the inertia integrals")
        ax.set_ylabel(r"$|P_1|$ of $a_y$ [g]")
        ax.legend()
        return ax


@dataclass
class ModesResult(Result):
    """``modes``: modal frequencies at rest and at spin, precession, commensurability."""

    analysis: Optional[dict] = field(default=None, repr=False)
    spin_rate_hz: float = 0.0

    def plot(self, ax=None):
        """The modes at rest (Figure 9's left panel).  Returns the axes."""
        from .commands.modes import draw           # Deferred: the command's figure code loads pyplot
        ax = _axes(ax)
        draw(ax, self.analysis["rest"], self.analysis["precession"]["body_frame_hz"], self.spin_rate_hz)
        return ax


@dataclass
class SimulateResult(Result):
    """``simulate``: the fall of the full Diagram, its lines and the EP estimate; ``record`` is the
    :class:`~eptest_drake.analysis.simulate.FallRecord`, ``analysis`` the record's analysis."""

    record: Any = field(default=None, repr=False)
    analysis: Optional[dict] = field(default=None, repr=False)

    @property
    def eta(self) -> float:
        """η̂, the EP estimate."""
        return self.data["eta_estimate"]

    @property
    def sigma(self) -> float:
        """σ of η̂."""
        return self.data["eta_uncertainty"]

    def plot(self, ax=None):
        """The amplitude spectrum of y_A − y_B [m] (Figure 11) with f_s marked.  Returns the axes."""
        ax = _axes(ax)
        f, A = self.analysis["f"], self.analysis["A"]
        ax.loglog(f[1:], np.where(A[1:] > 0, A[1:], np.nan), lw=0.7)
        f_s = self.data["signal_line"]["frequency_hz"] if self.data.get("signal_line") else None
        if f_s:
            ax.axvline(f_s, color="tab:red", ls=":", label=f"$f_s$ = {f_s:g} Hz")
            ax.legend()
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel(r"amplitude of $y_A - y_B$ [m]")
        return ax


@dataclass
class BudgetResult(Result):
    """``budget``: each term at f_s in g and as η, the total with its σ and 95 % upper bound, the verdict."""

    def plot(self, ax=None):
        """The budget figure (``fig_budget``).  Returns the axes."""
        from .commands.budget import draw          # Deferred: the command's figure code loads pyplot
        ax = _axes(ax)
        draw(ax, self.data)
        return ax


@dataclass
class CampaignResult(Result):
    """``campaign``: each fall's η̂ ± σ, the combined estimate, systematic and statistical parts, η_95 against
    N and the falls the goal needs."""

    def plot(self, ax=None):
        """η̂ per fall with the combined estimate (``fig_campaign_eta``).  Returns the axes."""
        from .commands.campaign_figures import draw_eta   # Deferred: the command's figure code loads pyplot
        ax = _axes(ax)
        draw_eta(ax, self.data)
        return ax


@dataclass
class DesignResult(Result):
    """``design``: the spin rate and C's principal moments that maximise the commensurability margin."""

    def plot(self, ax=None):
        """The optimiser's best margin [bins] against the designs evaluated.  Returns the axes."""
        ax = _axes(ax)
        h = self.data["optimiser"]["history_margin_bins"]
        ax.plot(np.arange(1, len(h) + 1), h, marker=".")
        ax.axhline(self.data["default_margin_bins"], color="0.4", ls="--", label="default design")
        ax.set_xlabel("optimiser step")
        ax.set_ylabel("margin [bins of $1/T$]")
        ax.legend()
        return ax
