"""`tomatodem case`: show, validate and document cases."""

import click

from ..case import builtin_names, load_case
from ..case.factors import ALL_FACTORS
from ..case.schema import BOND_TYPE_FIELDS, BOND_TYPE_OPTIONAL_FIELDS, LAYER_FIELDS, OPTIONAL_SCHEMA, SCHEMA
from ..effects import EFFECTS
from ._output import emit, json_option


@click.group()
def case():
    """Show, validate and document case files."""


@case.command()
@click.argument("name_or_file")
@json_option
def show(name_or_file, as_json):
    """Print a case (built-in name or TOML file), validated and in canonical form."""
    c = load_case(name_or_file)
    emit({"digest": c.digest, "case": c.to_dict()}, as_json, text=c.to_toml())


@case.command()
@click.argument("file")
@json_option
def validate(file, as_json):
    """Check a case file; exit 2 naming the first bad field."""
    c = load_case(file)
    emit({"valid": True, "name": c.meta.name, "digest": c.digest}, as_json,
         text=f"{file}: valid ({c.meta.name}, digest {c.digest[:12]})")


@case.command("list")
@json_option
def list_(as_json):
    """The built-in cases."""
    names = builtin_names()
    described = {n: load_case(n).meta.description for n in names}
    width = max(map(len, names))
    emit({"builtin": names, "descriptions": described}, as_json,
         text="\n".join(f"{n:<{width}}  {d}" for n, d in described.items()))


def _rows(prefix, spec):
    for key, rule in spec.items():
        if isinstance(rule, dict):
            yield from _rows(f"{prefix}{key}.", rule)
        else:
            yield {"field": f"{prefix}{key}", "allowed": rule.range_text(), "doc": rule.doc}


@case.command()
@json_option
def schema(as_json):
    """Every case field with its unit, allowed range and meaning."""
    rows = list(_rows("", {**SCHEMA, **OPTIONAL_SCHEMA}))
    rows += list(_rows("layers.<layer>.", LAYER_FIELDS))
    rows += list(_rows("bonds.<type>.", {**BOND_TYPE_FIELDS, **BOND_TYPE_OPTIONAL_FIELDS}))
    for name, spec in EFFECTS.items():
        rows += list(_rows(f"effects.{name}.", spec))
    factors = [{"code": f.code, "field": f.field, "label": f.label, "unit": f.unit, "low": f.low, "high": f.high,
                "valid": f.valid, "scale": f.scale} for f in ALL_FACTORS.values()]
    text = "\n".join(f"{r['field']:<40} {r['allowed']:<45} {r['doc']}" for r in rows)
    text += "\n\nCalibration factors (x1..x21 screened at +-20 % of the case's value, x22.. over low..high, on a linear or log10 scale):\n" + "\n".join(
        f"{f['code']:<4} {f['field']:<36} {f['label']}"
        + (f" [{f['low']:g} .. {f['high']:g} {f['scale']}; valid {f['valid'][0]:g} .. {f['valid'][1]:g}]"
           if f["low"] is not None else "")
        for f in factors)
    emit({"fields": rows, "factors": factors}, as_json, text=text)
