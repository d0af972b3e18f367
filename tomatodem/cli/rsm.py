"""``tomatodem rsm``: second-order response surfaces — fit, compare with Eq. 11, solve for a target."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np
import pandas as pd

from ..errors import CaseError
from ._output import emit, json_option
from .doe import fmt_table, parse_list, parse_number, parse_numbers, parse_pairs, read_table, records, user_errors


@click.group()
def rsm():
    """Response-surface models in coded factors (reference/table5_box_behnken.csv is an example)."""


def _fit(csv, response, factors):
    from ..rsm.fit import fit_second_order

    return fit_second_order(read_table(csv), response, parse_list(factors, "factors") or None)


def _published(spec: str, model):
    """Coefficients to compare with: 'auto' (Eq. 11 when the terms match), 'eq11', 'none' or a CSV."""
    from .. import reference

    if spec == "none":
        return None, None
    if spec in ("auto", "eq11"):
        eq = reference.eq11()
        if set(eq) == {"Intercept", *model.terms}:
            return "paper Eq. 11", eq
        if spec == "eq11":
            raise CaseError("compare", f"Eq. 11 has terms {', '.join(eq)}; this model has {', '.join(model.terms)}")
        return None, None
    df = read_table(spec)
    if not {"term"} <= set(df.columns) or len(df.columns) < 2:
        raise CaseError("compare", "a coefficient CSV needs a 'term' column and a coefficient column")
    value_cols = [c for c in df.columns if c not in ("term", "source")]
    if not value_cols:
        raise CaseError("compare", f"{spec} has no coefficient column beside 'term' (and 'source'); "
                                   f"columns: {', '.join(map(str, df.columns))}")
    value_col = value_cols[0]
    coefs = {}
    for term, v in zip(df["term"], df[value_col]):
        try:
            coefs[str(term)] = float(v)
        except (TypeError, ValueError):
            raise CaseError("compare", f"coefficient of {term!r} is not a number: {v!r}") from None
    missing = {"Intercept", *model.terms} - set(coefs)
    if missing:
        raise CaseError("compare", f"{spec} lacks terms {', '.join(sorted(missing))}")
    return Path(spec).name, coefs


def _refuse_partial_eq11(model) -> None:
    """A table with some of Eq. 11's factors but not all is most likely Table 5 with a column
    lost: fitting the rest would answer a different question without saying so."""
    from .. import reference

    paper = sorted({t for t in reference.eq11() if t != "Intercept" and ":" not in t and "^" not in t})
    have = set(model.factors)
    if have < set(paper):
        missing = [f for f in paper if f not in have]
        raise CaseError("factors", f"the table has {', '.join(sorted(have))} but not {', '.join(missing)} of the "
                                   "paper's Eq. 11; list the factors to fit with --factors (or --compare none)")


@rsm.command()
@click.argument("csv", type=click.Path(exists=True, dir_okay=False))
@click.option("--response", required=True, help="Response column, e.g. force_N.")
@click.option("--factors", help="Coded factor columns (default: every X<n> column).")
@click.option("--ss-type", type=click.Choice(["partial", "sequential"]), default="partial", show_default=True,
              help="Per-term SS: partial (Type III, drop one term) or sequential (Type I, in term order).")
@click.option("--compare", default="auto", show_default=True,
              help="Published coefficients to set beside the fit: auto (Eq. 11 if the terms match), eq11, none, "
                   "or a CSV with term and coefficient columns.")
@click.option("--tolerance", type=float, default=0.005, show_default=True,
              help="Coefficient difference counted as a disagreement.")
@click.option("--plot-dir", type=click.Path(file_okay=False), help="Write pairwise response-surface PNGs here.")
@json_option
@user_errors
def fit(csv, response, factors, ss_type, compare, tolerance, plot_dir, as_json):
    """Fit the full quadratic model; ANOVA, R2 / adjusted / predicted R2, lack of fit."""
    from ..rsm.fit import compare_coefficients, format_equation

    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise CaseError("tolerance", f"expected a finite number >= 0, got {tolerance!r}")
    model = _fit(csv, response, factors)
    if compare == "auto" and factors is None:
        _refuse_partial_eq11(model)
    anova = model.anova(ss_type)
    stats = model.statistics()
    result = {"response": response, "factors": list(model.factors), "equation": model.equation(),
              "coefficients": model.coefficients, "ss_type": ss_type, "anova": records(anova), "statistics": stats,
              "lack_of_fit": model.lack_of_fit_note()}
    lines = [f"fitted: {model.equation()}",
             f"R2 {stats['r2']:.4f}, adjusted R2 {stats['adj_r2']:.4f}, predicted R2 {stats['pred_r2']:.4f} "
             f"(PRESS {stats['press']:.4g}), residual SS {stats['residual_ss']:.6g}",
             f"ANOVA ({ss_type} SS):", fmt_table(anova), model.lack_of_fit_note()]
    term_ss = anova.set_index("term").loc[list(model.terms), "sum_sq"].sum()
    model_ss = anova.set_index("term").loc["Model", "sum_sq"]
    if abs(term_ss - model_ss) > 1e-9 * max(1.0, model_ss):
        lines.append(f"terms are not all orthogonal: their partial SS sum to {term_ss:.6g}, "
                     f"not the model SS {model_ss:.6g}; use --ss-type sequential for an additive split")
    label, published = _published(compare, model)
    if published is not None:
        cmp = compare_coefficients(model, published, tolerance)
        result["comparison"] = {"published": label, **cmp}
        lines += [f"{label}: {format_equation(response, published)}",
                  f"residual SS on these {stats['runs']} runs: fitted {cmp['residual_ss_fitted']:.6g}, "
                  f"{label} {cmp['residual_ss_published']:.6g}"]
        lines.append(fmt_table(pd.DataFrame(cmp["terms"])))
        if cmp["disagreeing_terms"]:
            lines.append(f"disagree by more than {tolerance:g}: {', '.join(cmp['disagreeing_terms'])}")
        else:
            lines.append(f"{label} agrees with the fit within {tolerance:g} for every term")
        ex = cmp["single_run_explanation"]
        if ex:
            lines.append(f"one changed run explains it: row {ex['run_index'] + 1} has {response} = {ex['printed']:g}; "
                         f"with {ex['would_be']:.6g} the fit equals {label} exactly")
    if plot_dir:
        from ..doe.plots import surface_plot

        Path(plot_dir).mkdir(parents=True, exist_ok=True)
        written = []
        names = list(model.factors)

        def predict(levels):
            shape = levels[names[0]].shape
            return model.predict(np.column_stack([levels[n].ravel() for n in names])).reshape(shape)

        for i in range(len(names)):
            for j in range(i + 1, len(names)):
                others = {n: 0.0 for n in names if n not in (names[i], names[j])}
                p = surface_plot(predict, (names[i], names[j]), others,
                                 Path(plot_dir) / f"surface_{names[i]}_{names[j]}.png",
                                 title=f"{response}: {names[i]} x {names[j]}, others at centre", label=response)
                written.append(str(p))
        result["plots"] = written
        lines.append("surface plots: " + ", ".join(written))
    emit(result, as_json, "\n".join(lines))


@rsm.command()
@click.argument("csv", type=click.Path(exists=True, dir_okay=False))
@click.option("--response", required=True)
@click.option("--target", required=True, type=float, help="Response value to reach, e.g. 28.9 (N).")
@click.option("--factors", help="Coded factor columns (default: every X<n> column).")
@click.option("--low", help="Natural levels at coded -1, comma-separated, to report natural solutions.")
@click.option("--high", help="Natural levels at coded +1.")
@click.option("--paper-bounds", is_flag=True,
              help="Use the paper's Box-Behnken bounds (ascent trials 1 and 3) and compare with its optimum.")
@click.option("--point", help="A coded point to check against the solution set, e.g. X3=-0.875,X8=0.23,X21=-0.8.")
@click.option("--samples", type=click.IntRange(10, 100000), default=2000, show_default=True)
@click.option("--seed", type=int, default=0, show_default=True)
@json_option
@user_errors
def solve(csv, response, target, factors, low, high, paper_bounds, point, samples, seed, as_json):
    """Where the fitted surface equals the target inside the coded cube [-1, 1]^k."""
    from .. import reference
    from ..doe.levels import bounded_to_natural, check_bounds, natural_to_bounded
    from ..rsm.solve import distance_to_level_set, solve_target

    model = _fit(csv, response, factors)
    names = list(model.factors)
    bounds = None
    checks = {}
    if paper_bounds:
        ref = reference.bbd_bounds()
        missing = [n for n in names if n not in ref]
        if missing:
            raise CaseError("paper-bounds", f"the paper bounds cover X3, X8, X21 only, not {', '.join(missing)}")
        bounds = [ref[n] for n in names]
        opt = reference.optimum()
        checks["paper optimum"] = natural_to_bounded(np.array([opt[n] for n in names]), bounds)
    elif low or high:
        if not (low and high):
            raise CaseError("low", "give both --low and --high")
        bounds = check_bounds(names, parse_numbers(low, "low"), parse_numbers(high, "high"))
    if point:
        p = parse_pairs(point, "point")
        if set(p) != set(names):
            raise CaseError("point", f"give a coded level for each of {', '.join(names)}")
        checks["point"] = np.array([p[n] for n in names])
    r = solve_target(model, target, samples, seed)
    out = {k: v for k, v in r.items() if k != "samples"}
    out["response"] = response
    lines = [r["message"], f"model range over the cube: {r['range_min']:.6g} .. {r['range_max']:.6g}"]
    if r["reachable"]:
        out["samples"] = len(r["samples"])
        x = r["nearest_centre"]
        lines.append("nearest the centre (coded): " + ", ".join(f"{n}={v:.4f}" for n, v in zip(names, x))
                     + f"  (distance {r['nearest_centre_distance']:.4f})")
        lines.append("extent of the solution set (coded): "
                     + ", ".join(f"{n} {lo:.3f}..{hi:.3f}" for n, (lo, hi) in r["extent"].items()))
        if bounds:
            nat = bounded_to_natural(x, bounds)
            out["nearest_centre_natural"] = dict(zip(names, nat))
            lo_n = bounded_to_natural([r["extent"][n][0] for n in names], bounds)
            hi_n = bounded_to_natural([r["extent"][n][1] for n in names], bounds)
            out["extent_natural"] = {n: (a, b) for n, a, b in zip(names, lo_n, hi_n)}
            lines.append("nearest the centre (natural): " + ", ".join(f"{n}={v:.4g}" for n, v in zip(names, nat)))
            lines.append("extent (natural): " + ", ".join(f"{n} {a:.4g}..{b:.4g}" for n, a, b in zip(names, lo_n, hi_n)))
        out["checks"] = {}
        for label, pt in checks.items():
            d = distance_to_level_set(model, target, pt)
            out["checks"][label] = d
            lines.append(f"{label} (coded " + ", ".join(f"{n}={v:.4f}" for n, v in zip(names, pt))
                         + f"): model predicts {d['prediction_at_point']:.4g}, target {target:g}; nearest solution "
                         + ", ".join(f"{n}={v:.4f}" for n, v in zip(names, d["nearest_solution"]))
                         + f" at coded distance {d['distance']:.4f}")
    else:
        lines.append(f"closest reachable value {r['closest_value']:.6g} at coded "
                     + ", ".join(f"{n}={v:.4f}" for n, v in zip(names, r["closest_point"])))
    emit(out, as_json, "\n".join(lines))


def _goal(spec: str):
    from ..rsm.desirability import Goal

    parts = spec.split(":")
    if len(parts) not in (4, 5):
        raise CaseError("goal", f"expected RESPONSE:KIND:LOW:HIGH[:TARGET], got {spec!r}")
    name, kind = parts[0], parts[1]
    parse_list(name, "goal")  # same name rules as columns given elsewhere
    low, high = (parse_number(v, f"goals.{name}") for v in parts[2:4])
    target = parse_number(parts[4], f"goals.{name}.target") if len(parts) == 5 else None
    return Goal(name, kind, low, high, target)


@rsm.command()
@click.argument("csv", type=click.Path(exists=True, dir_okay=False))
@click.option("--goal", "goals", multiple=True, required=True,
              help="RESPONSE:KIND:LOW:HIGH[:TARGET], KIND one of min, max, target; repeat per response.")
@click.option("--factors", help="Coded factor columns (default: every X<n> column).")
@json_option
@user_errors
def optimise(csv, goals, factors, as_json):
    """Derringer-Suich desirability over several responses, each fitted with a quadratic."""
    from ..rsm.desirability import optimise as run_optimise
    from ..rsm.fit import fit_second_order

    table = read_table(csv)
    parsed = [_goal(g) for g in goals]
    names = parse_list(factors, "factors") or None
    models = {g.response: fit_second_order(table, g.response, names) for g in parsed}
    r = run_optimise(models, parsed)
    text = "\n".join(
        [f"overall desirability {r['desirability']:.4f} at coded "
         + ", ".join(f"{n}={v:.4f}" for n, v in zip(r["factors"], r["x"]))]
        + [f"  {g.response}: predicted {r['predictions'][g.response]:.6g}, d = {r['individual'][g.response]:.4f}"
           for g in parsed])
    emit(r, as_json, text)
