"""The one verdict a designer reads first: the goal, the systematic part (95 % over the releases, term by
term), the statistical part for the campaign's N falls, the combined η_95, the binding term and every
requirement not met, each with a pass/fail mark; the same in ``report.json`` as ``verdict``."""

from __future__ import annotations

__all__ = ["verdict", "verdict_section"]


def _req(name: str, value, limit, met: bool, unit: str = "", source: str = "") -> dict:
    return {"name": name, "value": value, "limit": limit, "met": bool(met), "unit": unit, "source": source}


def verdict(results: dict) -> dict:
    """``{goal_eta, systematic_95_eta, systematic_terms [{key, eta_95_over_releases}], statistical_eta_95,
    eta_95, falls, binding_term, met, requirements [...], unmet_requirements [...]}`` from the report's results
    (``budget``, optionally ``campaign``, ``modes``, ``design``).

    The combined η_95 is the linear sum of the systematic part's 95 % over the releases (what one release can
    leave, from the budget) and the campaign's statistical part q σ_1/√N (q: its 95 % quantile, Student's t where
    σ_1 comes from the falls) — conservative, since the release-dependent part of the systematic also averages
    over a campaign's releases.  The binding term is the largest of the terms' 95 % and the statistical part.
    """
    b = results["budget"]
    goal = float(b["goal_eta"])
    terms = [{"key": t["key"], "eta_95_over_releases": t.get("eta_95_over_releases", abs(t["eta_equiv"]))}
             for t in b["terms"] if t["key"] != "noise"]
    syst = float(b.get("total_95_over_releases_eta", abs(b["total_eta"])))
    cp = results.get("campaign")
    stat, falls = None, None
    if cp:
        falls = int(cp["n_falls"])
        stat = float(cp["eta_95"] - abs(cp["systematic"]["eta_bias"]))
    eta95 = syst + (stat or 0.0)
    parts = {t["key"]: t["eta_95_over_releases"] for t in terms}
    if stat is not None:
        parts["statistical"] = stat
    binding = max(parts, key=parts.get)
    reqs = [_req("systematic + statistical eta at 95 %", eta95, goal, eta95 < goal, "1",
                 "budget (95 % over the releases) + campaign (statistical part)"),
            _req("budget: upper bound over the releases", b["total_upper_95_eta"], goal, b["ok"], "1", "budget")]
    cm = b.get("common_mode")
    if cm:
        reqs.append(_req("common mode: the term's 95 % over the mismatch draws", cm["eta_95"], cm["allocation_eta"],
                         cm["eta_95"] < cm["allocation_eta"], "1", "budget (common_mode)"))
        for r in cm["requirements"]:
            if r["allowed"] is not None:     # the B-vs-A matching the allocation allows, one mismatch at a time
                reqs.append(_req(f"common mode: B-vs-A {r['name']} mismatch (95 %)", r["spread_95"], r["allowed"],
                                 r["spread_95"] < r["allowed"], r["unit"], "budget (common_mode.mismatch)"))
    if cp:
        reqs.append(_req(f"campaign: eta_95 of {falls} falls", cp["eta_95"], goal, cp["eta_95"] < goal, "1",
                         "campaign"))
    m = results.get("modes")
    if m:
        c = m["commensurability"]
        reqs.append(_req("commensurability: no line within the flag of f_s (paper condition)", c["closest_bins"],
                         c["flag_within_bins"], bool(c["paper_condition"]), "bins", "modes"))
    d = results.get("design")
    if d and d.get("meets_requirement") is not None:
        reqs.append(_req("design: commensurability margin of the chosen design", d["margin_bins"],
                         d["flag_within_bins"], bool(d["meets_requirement"]), "bins", "design"))
    unmet = [r for r in reqs if not r["met"]]
    return {"goal_eta": goal, "systematic_95_eta": syst, "systematic_terms": terms, "statistical_eta_95": stat,
            "eta_95": eta95, "falls": falls, "binding_term": binding, "met": not unmet,
            "requirements": reqs, "unmet_requirements": unmet}


def verdict_section(page, v: dict, fmt, PASS: str, FAIL: str) -> None:
    """The report's first section (``page``: the report's Page; ``fmt`` its number format)."""
    page.h(1, "Verdict")
    ok, bad = "✓ met", "✗ NOT met"
    page.p(f"Goal η = {fmt(v['goal_eta'])} at 95 %: {ok if v['met'] else bad}.  "
           f"Systematic part (95 % over the releases): {fmt(v['systematic_95_eta'])}; statistical part for "
           f"{v['falls'] if v['falls'] else 'no'} falls: {fmt(v['statistical_eta_95'])}; combined η_95 "
           f"{fmt(v['eta_95'])} (linear sum); binding term: {v['binding_term']}.")
    page.table(["systematic term", "95 % over the releases"],
               [[t["key"], fmt(t["eta_95_over_releases"])] for t in v["systematic_terms"]])
    page.table(["requirement", "value", "limit", "unit", "", "from"],
               [[r["name"], fmt(r["value"]), fmt(r["limit"]), r["unit"], ok if r["met"] else bad, r["source"]]
                for r in v["requirements"]])
