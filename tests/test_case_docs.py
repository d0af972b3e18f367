"""docs/case.md documents every field the schema has."""

from pathlib import Path

from tomatodem.case.factors import ALL_FACTORS
from tomatodem.case.schema import BOND_TYPE_FIELDS, BOND_TYPE_OPTIONAL_FIELDS, LAYER_FIELDS, OPTIONAL_SCHEMA, SCHEMA

DOC = (Path(__file__).resolve().parent.parent / "docs" / "case.md").read_text()


def _fields(prefix, spec):
    for key, rule in spec.items():
        if isinstance(rule, dict):
            yield from _fields(f"{prefix}{key}.", rule)
        else:
            yield f"{prefix}{key}"


def test_every_schema_field_is_documented():
    fields = list(_fields("", {**SCHEMA, **OPTIONAL_SCHEMA})) + list(_fields("layers.<layer>.", LAYER_FIELDS)) \
        + list(_fields("bonds.<type>.", {**BOND_TYPE_FIELDS, **BOND_TYPE_OPTIONAL_FIELDS}))
    missing = [f for f in fields if f"`{f}`" not in DOC]
    assert not missing, missing


def test_every_factor_is_documented():
    for f in ALL_FACTORS.values():
        assert f"| {f.code} | `{f.field}` |" in DOC
