"""Cases: one TOML file says everything a run needs (see docs/case.md).

``load_case("paper-enhanced")`` reads a built-in case, ``load_case("my.toml")`` a file. A
``Case`` is immutable and validated; ``with_values`` derives a new, re-validated one, which is
how designs of experiments vary factors without ever editing files.
"""

from __future__ import annotations

import copy
import hashlib
import json
import tomllib
from pathlib import Path

from ..errors import CaseError
from .schema import BOND_TYPE_OPTIONAL_FIELDS, MODEL_LAYERS
from .validate import bond_type_names, validate

BUILTIN_DIR = Path(__file__).resolve().parent.parent / "cases"
# A full case is a few kB; a file of tens of MB is not a case, and reading one costs memory for
# nothing (the only free text, meta.description, is limited to 200 characters).
MAX_CASE_BYTES = 64_000_000


def builtin_names() -> list[str]:
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


class View:
    """Read-only attribute access to a nested case table: ``case.bonds.xylem_xylem.kn_N_m3``."""

    __slots__ = ("_data", "_path")

    def __init__(self, data: dict, path: str):
        object.__setattr__(self, "_data", data)
        object.__setattr__(self, "_path", path)

    def __getattr__(self, key):
        try:
            value = self._data[key]
        except KeyError:
            raise AttributeError(f"{self._path}.{key}") from None
        return View(value, f"{self._path}.{key}") if isinstance(value, dict) else value

    __getitem__ = __getattr__

    def __setattr__(self, key, value):
        raise AttributeError("cases are immutable; use Case.with_values")

    def __iter__(self):
        return iter(self._data)

    def __len__(self):
        return len(self._data)

    def items(self):
        return ((k, self[k]) for k in self._data)

    def to_dict(self) -> dict:
        return copy.deepcopy(self._data)


class Case(View):
    """A validated case. Its ``digest`` is the hash of its canonical JSON form."""

    __slots__ = ()

    def __init__(self, doc: dict):
        super().__init__(validate(doc), "case")

    @property
    def layer_names(self) -> tuple[str, ...]:
        return tuple(self._data["layers"])

    @property
    def bond_type_names(self) -> tuple[str, ...]:
        return bond_type_names(self.layer_names)

    def get(self, field: str):
        """The value at a dotted path, e.g. ``bonds.xylem_xylem.kn_N_m3``."""
        node = self._data
        for part in field.split("."):
            if not isinstance(node, dict) or part not in node:
                raise CaseError(field, "no such field in this case")
            node = node[part]
        return node

    def with_values(self, values: dict[str, object]) -> "Case":
        """A new case with dotted fields replaced; the result is validated as a whole."""
        doc = self.to_dict()
        for field, value in values.items():
            *parents, last = field.split(".")
            if not _optional_bond_field(self, field):
                self.get(field)  # refuse paths that do not exist rather than creating them
            node = doc
            for part in parents:
                node = node[part]
            node[last] = value
        return Case(_strip_derived(doc))

    def with_section(self, name: str, table: dict) -> "Case":
        """A new case with the whole section ``name`` replaced by ``table`` (validated as a whole)."""
        doc = _strip_derived(self.to_dict())
        doc[name] = table
        return Case(doc)

    def canonical_json(self) -> str:
        return json.dumps(self._data, sort_keys=True, separators=(",", ":"))

    @property
    def digest(self) -> str:
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()

    def to_toml(self) -> str:
        return dump_toml(_strip_derived(self.to_dict()))


def _optional_bond_field(case: Case, field: str) -> bool:
    """``bonds.<type>.<optional field>`` of one of the case's bond types: settable when absent."""
    parts = field.split(".")
    return (len(parts) == 3 and parts[0] == "bonds" and parts[1] in case.bond_type_names
            and parts[2] in BOND_TYPE_OPTIONAL_FIELDS)


def _strip_derived(doc: dict) -> dict:
    """Remove values the validator derives (they are not part of the file format)."""
    for layer in doc.get("layers", {}).values():
        layer.pop("inner_radius_m", None)
    return doc


def load_case(name_or_path: str | Path) -> Case:
    """A built-in case by name, or a TOML file by path."""
    path = Path(name_or_path)
    if not path.suffix and str(name_or_path) in builtin_names():
        path = BUILTIN_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        raise CaseError("case", f"no case file {str(name_or_path)!r}; built-in cases: {', '.join(builtin_names())}")
    size = path.stat().st_size
    if size > MAX_CASE_BYTES:
        raise CaseError("case", f"{path.name} is {size} bytes; a case file is at most {MAX_CASE_BYTES} bytes")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CaseError("case", f"{path.name} is not valid TOML: {exc}") from None
    except RecursionError:
        raise CaseError("case", f"{path.name} nests arrays or inline tables too deeply to read "
                                "(a case has at most three levels of tables)") from None
    except ValueError as exc:  # tomllib's own int() refusals, e.g. an integer of over 4300 digits
        raise CaseError("case", f"{path.name} is not valid TOML: {exc}") from None
    try:
        return Case(doc)
    except RecursionError:  # deep nesting the parser accepted, met while checking a field
        raise CaseError("case", f"{path.name} nests tables too deeply (a case has at most three levels)") from None


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    return json.dumps(value)  # a TOML basic string is a JSON string for printable ASCII


def dump_toml(doc: dict, prefix: str = "") -> str:
    """Deterministic TOML for a nested dict of scalars (the only shape a case has)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for key, value in doc.items():
        if isinstance(value, dict):
            name = f"{prefix}{key}"
            body = dump_toml(value, f"{name}.")
            if any(not isinstance(v, dict) for v in value.values()) or not value:
                lines.append(f"\n[{name}]")
            lines.append(body)
    return "\n".join(line for line in lines if line != "").strip("\n") + "\n"


__all__ = ["Case", "CaseError", "MODEL_LAYERS", "builtin_names", "load_case", "dump_toml"]
