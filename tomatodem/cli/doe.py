"""``tomatodem doe``: screening designs, their ANOVA, steepest ascent, Box-Behnken designs."""

from __future__ import annotations

import functools
import math
import re

import click
import numpy as np
import pandas as pd

from ..errors import CaseError, cut, shown
from ._output import emit, fail, json_option

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def user_errors(fn):
    """Turn a CaseError into exit code 2 with the field named (also under CliRunner)."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except CaseError as exc:
            fail(str(exc))
    return wrapper


def parse_number(text: str, field: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise CaseError(field, f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise CaseError(field, f"must be finite, got {text!r}")
    return value


def parse_list(text: str | None, field: str) -> list[str]:
    if text is None:
        return []
    items = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in items if not _NAME.match(t)]
    if bad:
        raise CaseError(field, f"names must be letters, digits and _, got {', '.join(map(repr, bad))}")
    if len(set(items)) != len(items):
        raise CaseError(field, "names must be unique")
    return items


def parse_numbers(text: str, field: str) -> list[float]:
    return [parse_number(t.strip(), field) for t in text.split(",") if t.strip()]


def parse_pairs(text: str | None, field: str) -> dict[str, float]:
    """``X3=2.4,X8=0.5`` -> {"X3": 2.4, "X8": 0.5}."""
    if not text:
        return {}
    out = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not _NAME.match(name):
            raise CaseError(field, f"expected NAME=NUMBER, got {item.strip()!r}")
        if name in out:
            raise CaseError(field, f"{name} given twice")
        out[name] = parse_number(value.strip(), f"{field}.{name}")
    return out


def read_table(path: str) -> pd.DataFrame:
    """A CSV table with a header of distinct names (pandas would rename a repeated one to
    'X3.1' and every lookup would take the first copy)."""
    try:
        header = pd.read_csv(path, header=None, nrows=1, dtype=str, keep_default_na=False)
        table = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as exc:
        raise CaseError("CSV", f"{path} is not a readable CSV table: {cut(str(exc), 300)}") from None
    names = [str(v).strip() for v in header.iloc[0]]
    seen = {}
    for i, name in enumerate(names):
        if name in seen:
            raise CaseError("CSV", f"{path}: column {shown(name)} appears twice (columns {seen[name] + 1} and {i + 1})")
        seen[name] = i
    return table


def records(df: pd.DataFrame) -> list[dict]:
    return df.to_dict(orient="records")


def fmt_table(df: pd.DataFrame) -> str:
    return df.to_string(index=False, float_format=lambda v: f"{v:.6g}")


@click.group()
def doe():
    """Designs of experiments: screen, ascent, Box-Behnken, and their analysis."""


def _case_centres(case_name: str, factors: tuple[str, ...]) -> dict[str, float]:
    from ..case import load_case
    from ..case.factors import centres

    case = load_case(case_name)
    codes = [f.lower() for f in factors]
    values = centres(case, codes)
    return {f: values[c] for f, c in zip(factors, codes)}


@doe.command()
@click.option("--factors", "n_factors", type=int, default=21, show_default=True, help="Number of factors (X1..Xk).")
@click.option("--runs", "n_runs", type=int, default=32, show_default=True, help="Runs, a power of two.")
@click.option("--out", type=click.Path(dir_okay=False, writable=True), help="Write the design to this CSV.")
@click.option("--aliases", is_flag=True, help="List every main effect's aliases.")
@click.option("--alias-order", type=click.IntRange(2, 4), default=2, show_default=True,
              help="Highest interaction order listed in the alias chains.")
@click.option("--case", "case_name", help="Add natural levels around this case's factor values (x1..x21).")
@click.option("--half-range", type=float, default=0.2, show_default=True,
              help="Relative half-range of the natural levels (0.2 = +-20 %).")
@json_option
@user_errors
def screen(n_factors, n_runs, out, aliases, alias_order, case_name, half_range, as_json):
    """Two-level fractional factorial (default: the paper's 21 factors in 32 runs)."""
    from ..doe.levels import coded_to_natural, natural_column_name
    from ..doe.screen import FractionalFactorial

    design = FractionalFactorial.standard(n_factors, n_runs)
    frame = design.frame()
    if case_name:
        nat = coded_to_natural(frame, _case_centres(case_name, design.factors), half_range)
        for f in design.factors:
            frame[natural_column_name(f)] = nat[f]
    if out:
        frame.to_csv(out, index=False)
    info = design.describe()
    xtx = design.matrix.T @ design.matrix
    info["orthogonal"] = bool(np.array_equal(xtx, design.n_runs * np.eye(n_factors)))
    info["out"] = out
    if aliases:
        info["aliases"] = design.main_effect_aliases(alias_order)
        info["alias_order"] = alias_order
    if as_json:
        info["design"] = records(frame)
    lines = [
        f"2^({n_factors}-{n_factors - (design.n_runs.bit_length() - 1)}) design: {n_factors} factors, "
        f"{design.n_runs} runs, resolution {info['resolution']}; X^T X = {design.n_runs} I: {info['orthogonal']}",
        "generators: " + "  ".join(f"{f}={g}" for f, g in info["generators"].items()),
        "defining words by length: " + ", ".join(f"{k}: {v}" for k, v in info["word_length_pattern"].items()),
    ]
    if aliases:
        lines.append(f"aliases of each main effect (interactions up to order {alias_order}):")
        lines += [f"  {f} = " + (" = ".join(a) if a else "(none)") for f, a in info["aliases"].items()]
    lines.append(f"design written to {out}" if out else fmt_table(frame))
    emit(info, as_json, "\n".join(lines))


@doe.command()
@click.option("--coef", help="Coded first-order coefficients, e.g. X3=2.45,X8=0.48,X21=0.55.")
@click.option("--screen", "screen_csv", type=click.Path(exists=True, dir_okay=False),
              help="Instead of --coef: a screen CSV; its significant factors' coefficients are used.")
@click.option("--response", help="Response column of --screen.")
@click.option("--threshold", type=float, default=0.01, show_default=True, help="Significance for --screen.")
@click.option("--step", type=float, default=1.0, show_default=True, help="Key factor step in coded units.")
@click.option("--key", help="Key factor (default: largest |coefficient|).")
@click.option("--key-step-natural", type=float, help="Key factor step in natural units instead of --step.")
@click.option("--natural-steps", help="Explicit natural step per factor (paper Table 4: X3=0.4e8,X8=0.26e8,X21=0.05e-4).")
@click.option("--points", type=int, default=6, show_default=True)
@click.option("--centres", help="Natural centres, e.g. X3=2e8,...; default: the paper's Table 1 values.")
@click.option("--case", "case_name", help="Take the centres from this case instead.")
@click.option("--half-range", type=float, default=0.2, show_default=True)
@click.option("--descent", is_flag=True, help="Walk downhill (minimising).")
@click.option("--out", type=click.Path(dir_okay=False, writable=True))
@json_option
@user_errors
def ascent(coef, screen_csv, response, threshold, step, key, key_step_natural, natural_steps, points, centres,
           case_name, half_range, descent, out, as_json):
    """Path of steepest ascent from the screen's coded coefficients."""
    from .. import reference
    from ..doe.anova import analyse_screen
    from ..doe.ascent import ascent_path

    if bool(coef) == bool(screen_csv):
        raise CaseError("coef", "give either --coef or --screen (with --response)")
    if screen_csv:
        if not response:
            raise CaseError("response", "--screen needs --response")
        analysis = analyse_screen(read_table(screen_csv), response, threshold=threshold)
        if not analysis.significant:
            raise CaseError("screen", f"no factor is significant at p < {threshold:g}; nothing to climb")
        table = analysis.table.set_index("term")
        coefficients = {f: float(table.loc[f, "coefficient"]) for f in analysis.significant}
    else:
        coefficients = parse_pairs(coef, "coef")
    if case_name:
        centre = _case_centres(case_name, tuple(coefficients))
    elif centres:
        centre = parse_pairs(centres, "centres")
    else:
        table1 = reference.factor_centres()
        centre = {f: table1[f] for f in coefficients if f in table1}
    path = ascent_path(coefficients, centre, points, half_range, key=key, key_step=step,
                       key_step_natural=key_step_natural,
                       natural_steps=parse_pairs(natural_steps, "natural-steps") or None, descent=descent)
    if out:
        path.to_csv(out, index=False)
    result = {"coefficients": coefficients, "mode": path.attrs["mode"], "coded_step": path.attrs["coded_step"],
              "centres": centre,
              "points": records(path), "out": out}
    text = (f"steepest {'descent' if descent else 'ascent'}, {path.attrs['mode']}; coded step per point: "
            + ", ".join(f"{f} {s:.4g}" for f, s in path.attrs["coded_step"].items()) + "\n" + fmt_table(path))
    emit(result, as_json, text)


@doe.command()
@click.option("--factors", required=True, help="Factor names, e.g. X3,X8,X21.")
@click.option("--low", required=True, help="Natural low levels (coded -1), comma-separated.")
@click.option("--high", required=True, help="Natural high levels (coded +1), comma-separated.")
@click.option("--centre-points", type=int, default=3, show_default=True)
@click.option("--seed", type=int, default=1, show_default=True, help="Seed of the random run order.")
@click.option("--out", type=click.Path(dir_okay=False, writable=True))
@json_option
@user_errors
def bbd(factors, low, high, centre_points, seed, out, as_json):
    """Box-Behnken design in random run order (std_order keeps the standard order)."""
    from ..doe.bbd import box_behnken

    df = box_behnken(parse_list(factors, "factors"), parse_numbers(low, "low"), parse_numbers(high, "high"),
                     centre_points, seed)
    if out:
        df.to_csv(out, index=False)
    emit({"runs": len(df), "seed": seed, "design": records(df), "out": out}, as_json,
         f"Box-Behnken, {len(df)} runs ({centre_points} centre points), run order seed {seed}\n" + fmt_table(df))


@doe.command()
@click.argument("csv", type=click.Path(exists=True, dir_okay=False))
@click.option("--response", required=True, help="Response column, e.g. force_N.")
@click.option("--factors", help="Coded two-level columns (default: every X<n> column).")
@click.option("--threshold", type=float, default=0.01, show_default=True, help="p below which a factor is significant.")
@click.option("--plot", type=click.Path(dir_okay=False, writable=True), help="Write a half-normal plot PNG.")
@json_option
@user_errors
def anova(csv, response, factors, threshold, plot, as_json):
    """Main-effects ANOVA of a two-level screen (Lenth's PSE when no residual df are left)."""
    from ..doe.anova import analyse_screen
    from ..doe.plots import half_normal_plot

    result = analyse_screen(read_table(csv), response, parse_list(factors, "factors") or None, threshold)
    t = result.table
    if plot:
        half_normal_plot(list(t["term"]), t["effect"].to_numpy(), result.significant, plot,
                         title=f"Half-normal plot of {response} effects")
    out = result.to_dict()
    out["plot"] = plot
    if result.method == "anova":
        head = (f"ANOVA (partial SS), residual df {result.residual['df']}, MS {result.residual['mean_sq']:.6g}; "
                f"model F {result.model['F']:.6g}, p {result.model['p']:.3g}")
    else:
        m = result.lenth
        head = (f"no residual df: Lenth's PSE = {m['pse']:.6g} (t on {m['df']:.3g} df); |effect| margin of error "
                f"ME = {m['me']:.6g}, simultaneous SME = {m['sme']:.6g} (alpha 0.05)")
    text = "\n".join([head, fmt_table(t), f"significant at p < {threshold:g}: {', '.join(result.significant) or 'none'}"]
                     + ([f"half-normal plot written to {plot}"] if plot else []))
    emit(out, as_json, text)
