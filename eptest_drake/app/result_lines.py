"""The one human-readable result line that ``budget``, ``simulate``, ``campaign`` (and the table ``tolerances``) print on stdout when
``--json`` is not given (the numbers are the command's JSON fields, named in each function)."""

__all__ = ["RESULT_LINES", "result_line"]


def _budget(b: dict) -> str:
    """``total_95_over_releases_eta``, ``total_upper_95_eta``, ``goal_eta``, ``verdict``, ``binding_term``."""
    return (f"budget: systematic {b['total_95_over_releases_eta']:.3g} at 95 % over "
            f"{b['releases']['n_releases']} releases (nominal release {b['total_eta']:.3g}), upper bound "
            f"{b['total_upper_95_eta']:.3g} against the goal {b['goal_eta']:g}: {b['verdict']}; binding term "
            f"{b['binding_term']}")


def _simulate(s: dict) -> str:
    """``eta_estimate`` with ``eta_uncertainty`` (and ``sigma_model`` when the noise is on)."""
    extra = (f", model sigma {s['sigma_model']:.3g} (estimator's {s['eta_uncertainty']:.3g})"
             if s.get("sigma_model") else "")
    note = "" if s.get("lines_identified", True) else " (record too short: the estimate means nothing)"
    return (f"simulate: eta_hat = {s['eta_estimate']:.4g} +- {s['eta_uncertainty']:.3g}{extra} for an injected "
            f"{s.get('eta_injected', 0.0):g}{note}")


def _campaign(c: dict) -> str:
    """``combined.eta_estimate`` ± ``combined.eta_uncertainty``, ``eta_95``, ``falls_needed_for_goal`` and its
    range."""
    need = c["falls_needed_for_goal"]
    lo, hi = c["falls_needed_range"]
    rng = "-".join("unreachable" if v is None else str(v) for v in (lo, hi))
    return (f"campaign: {c['n_falls']} falls, combined eta_hat = {c['combined']['eta_estimate']:.3g} +- "
            f"{c['combined']['eta_uncertainty']:.3g}; eta_95 = {c['eta_95']:.3g}; the goal {c['goal_eta']:g} needs "
            + (f"{need} falls (95 % range {rng})" if need else "more falls than campaign.max_falls"))


def _tolerances(t: dict) -> str:
    """The table of :func:`eptest_drake.app.commands.tolerances.table` (every tolerance's JSON row)."""
    from .commands.tolerances import table     # Deferred: only this command's result needs its module

    return table(t)


RESULT_LINES = {"budget": _budget, "simulate": _simulate, "campaign": _campaign, "tolerances": _tolerances}


def result_line(command: str, result: dict):
    """The command's result line, or None for a command without one."""
    f = RESULT_LINES.get(command)
    return f(result) if f and isinstance(result, dict) else None
