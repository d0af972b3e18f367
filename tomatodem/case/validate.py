"""Turn a parsed TOML document into a checked, canonical case dictionary.

Every refusal is a CaseError naming the dotted field and the allowed range. Unknown keys are
refused too: a misspelt field silently falling back to a default is how calibrations go wrong.
"""

from __future__ import annotations

from ..effects import EFFECTS
from ..errors import CaseError, shown
from ..rig import MIN_ARC_SEGMENT_M, corner_turn_rad
from .schema import BOND_TYPE_FIELDS, BOND_TYPE_OPTIONAL_FIELDS, LAYER_FIELDS, LAYER_ORDER, MODEL_LAYERS, OPTIONAL_DEFAULTS, OPTIONAL_SCHEMA, SCHEMA

# Far below the particles (0.375 mm and up) a finer rounding is a sharp edge anyway. (LIGGGHTS
# aborted on 30 degree edges filleted at 2, 10 and 20 um: their arcs' segments were under 9 um,
# which tomatodem/rig.py now avoids; an arc too short even for one is refused below.)
MIN_EDGE_RADIUS_M = 5e-5

# A tube's wall holds at least this many particle diameters: with fewer, the particles whose
# centres fit in the carved wall are too few to bond into one body (measured: a 0.62 mm wall of
# 0.5 mm particles kept 175 particles with 117 bonds, which fell through the supports).
TUBE_WALL_PARTICLES = 2

# Relative tolerance for "the outermost layer ends at the stem surface".
_SURFACE_RTOL = 1e-9


def _table(field: str, value) -> dict:
    if not isinstance(value, dict):
        raise CaseError(field, f"expected a table, got {type(value).__name__} {shown(value)}")
    return value


def _fields(prefix: str, spec: dict, doc: dict, extra: tuple[str, ...] = (), optional: dict | None = None) -> dict:
    """Check the fixed fields of one table; ``extra`` names sub-tables handled by the caller,
    ``optional`` fields that may be left out (and then stay out of the canonical case)."""
    doc = _table(prefix, doc)
    optional = optional or {}
    for key in doc:
        if key not in spec and key not in extra and key not in optional:
            allowed = ", ".join(list(spec) + list(optional) + list(extra))
            raise CaseError(f"{prefix}.{key}", f"unknown field; allowed here: {allowed}")
    out = {}
    for key, rule in spec.items():
        field = f"{prefix}.{key}"
        if key not in doc:
            raise CaseError(field, f"missing; expected {_describe(rule)}")
        out[key] = _fields(field, rule, doc[key]) if isinstance(rule, dict) else rule.check(field, doc[key])
    for key, rule in optional.items():
        if key in doc:
            out[key] = rule.check(f"{prefix}.{key}", doc[key])
    return out


def _describe(rule) -> str:
    return "a table" if isinstance(rule, dict) else rule.range_text()


def bond_type_names(layer_names: tuple[str, ...]) -> tuple[str, ...]:
    """Bond types are same-layer pairs and pairs of adjacent layers, inner layer first."""
    names = []
    for i, name in enumerate(layer_names):
        names.append(f"{name}_{name}")
        if i + 1 < len(layer_names):
            names.append(f"{name}_{layer_names[i + 1]}")
    return tuple(names)


def _layers(model: str, doc, diameter: float) -> dict:
    doc = _table("layers", doc)
    expected = MODEL_LAYERS[model]
    for name in doc:
        if name not in LAYER_ORDER:
            raise CaseError(f"layers.{name}", f"unknown layer; allowed: {', '.join(LAYER_ORDER)}")
        if name not in expected:
            raise CaseError(f"layers.{name}", f"not a layer of the {model!r} model, which has: {', '.join(expected)}")
    out = {}
    inner = 0.0
    for name in expected:
        field = f"layers.{name}"
        if name not in doc:
            raise CaseError(field, f"missing; the {model!r} model needs layers {', '.join(expected)}")
        layer = _fields(field, LAYER_FIELDS, doc[name])
        outer, dp = layer["outer_radius_m"], layer["particle_diameter_m"]
        if outer <= inner:
            raise CaseError(f"{field}.outer_radius_m",
                            f"expected a value above the inner layer's outer radius {inner:g} m (layers must be ordered outwards and not overlap), got {outer:g}")
        # The innermost layer is a disc: its "thickness" is the radius, a particle must fit across it.
        if outer - inner < dp:
            raise CaseError(f"{field}.particle_diameter_m",
                            f"expected at most the layer thickness {outer - inner:g} m, got {dp:g}")
        out[name] = {"inner_radius_m": inner, **layer}
        inner = outer
    surface = diameter / 2
    if abs(inner - surface) > _SURFACE_RTOL * surface:
        last = expected[-1]
        raise CaseError(f"layers.{last}.outer_radius_m",
                        f"expected the stem radius stem.diameter_m/2 = {surface:g} m, got {inner:g}")
    return out


def _bonds(layer_names: tuple[str, ...], doc) -> dict:
    types = bond_type_names(layer_names)
    for key in _table("bonds", doc):
        if key not in SCHEMA["bonds"] and key not in types:
            what = "unknown bond type" if isinstance(doc[key], dict) else "unknown field"
            raise CaseError(f"bonds.{key}", f"{what}; this model's bond types are {', '.join(types)}; fields: {', '.join(SCHEMA['bonds'])}")
    out = _fields("bonds", SCHEMA["bonds"], doc, extra=types)
    for t in types:
        if t not in doc:
            raise CaseError(f"bonds.{t}", f"missing; this model's bond types are {', '.join(types)}")
        out[t] = _fields(f"bonds.{t}", BOND_TYPE_FIELDS, doc[t], optional=BOND_TYPE_OPTIONAL_FIELDS)
        if "extra_separation_factor" in out[t] and not out["break_on_separation"]:
            # a break distance no solver would apply is refused, not ignored
            raise CaseError(f"bonds.{t}.extra_separation_factor", "needs bonds.break_on_separation = true")
    return out


def _effects(doc) -> dict:
    doc = _table("effects", doc)
    out = {}
    for name, params in doc.items():
        if name not in EFFECTS:
            allowed = ", ".join(EFFECTS) or "none are defined yet"
            raise CaseError(f"effects.{name}", f"unknown effect; allowed: {allowed}")
        out[name] = _fields(f"effects.{name}", EFFECTS[name], params)
    return out


def validate(doc: dict) -> dict:
    """The canonical case: sections in schema order, layers inside-out, all numbers floats."""
    doc = _table("case", doc)
    known = set(SCHEMA) | set(OPTIONAL_SCHEMA) | {"layers", "effects"}
    for key in doc:
        if key not in known:
            raise CaseError(key, f"unknown section; allowed: {', '.join(sorted(known))}")
    out = {}
    for section in ("meta", "stem"):
        if section not in doc:
            raise CaseError(section, "missing section")
        out[section] = _fields(section, SCHEMA[section], doc[section])
    if "layers" not in doc:
        raise CaseError("layers", "missing section")
    out["layers"] = _layers(out["stem"]["model"], doc["layers"], out["stem"]["diameter_m"])
    for section in ("material", "steel", "contact"):
        if section not in doc:
            raise CaseError(section, "missing section")
        out[section] = _fields(section, SCHEMA[section], doc[section])
    if "bonds" not in doc:
        raise CaseError("bonds", "missing section")
    out["bonds"] = _bonds(tuple(out["layers"]), doc["bonds"])
    for section in ("blade", "test", "fidelity"):
        if section not in doc:
            raise CaseError(section, "missing section")
        out[section] = _fields(section, SCHEMA[section], doc[section])
    for section in ("tube", "bending"):   # optional sections
        if section in doc:
            out[section] = _fields(section, SCHEMA[section], doc[section])
    out["effects"] = _effects(doc.get("effects", {}))
    for section, spec in OPTIONAL_SCHEMA.items():
        given = _table(section, doc.get(section, {}))
        out[section] = _fields(section, spec, {**OPTIONAL_DEFAULTS[section], **given})
    _cross_checks(out)
    return out


def _cross_checks(case: dict) -> None:
    if case["contact"]["law"] == "linear":
        # Neither solver's linear law has a dashpot or a rolling spring: a value that no solver
        # would apply is refused, not ignored.
        for pair in ("stem_stem", "stem_steel"):
            for key, needed in (("restitution", 1.0), ("rolling_friction", 0.0)):
                value = case["contact"][pair][key]
                if value != needed:
                    raise CaseError(f"contact.{pair}.{key}", f"expected {needed:g} with contact.law = 'linear' "
                                                             f"(undamped, no rolling resistance), got {value:g}")
    largest = max(layer["particle_diameter_m"] for layer in case["layers"].values())
    if "tube" in case:
        _tube_checks(case, largest)
    if case["stem"]["length_m"] < largest:
        raise CaseError("stem.length_m", f"expected at least the largest particle diameter {largest:g} m, got {case['stem']['length_m']:g}")
    seg = case["fidelity"]["segment_length_m"]
    if seg > case["stem"]["length_m"]:
        raise CaseError("fidelity.segment_length_m", f"expected at most stem.length_m = {case['stem']['length_m']:g} m, got {seg:g}")
    if seg < 2 * largest:
        raise CaseError("fidelity.segment_length_m", f"expected at least two of the largest particles, {2 * largest:g} m, got {seg:g}")
    blade = case["blade"]
    if 0.0 < blade["edge_radius_m"] < MIN_EDGE_RADIUS_M:
        raise CaseError("blade.edge_radius_m", f"expected 0 (sharp) or at least {MIN_EDGE_RADIUS_M:g} m "
                                               f"(a finer rounding is a sharp edge to the stem's particles), got {blade['edge_radius_m']:g}")
    turn = corner_turn_rad(blade["edge_angle_deg"])
    if 0.0 < blade["edge_radius_m"] * turn < MIN_ARC_SEGMENT_M:
        least = max(MIN_EDGE_RADIUS_M, MIN_ARC_SEGMENT_M / turn)
        raise CaseError("blade.edge_radius_m", f"expected 0 (sharp) or at least {least:.3g} m for a "
                                               f"{blade['edge_angle_deg']:g} degree edge (its fillet would be an arc under "
                                               f"{MIN_ARC_SEGMENT_M:g} m, which Debian's LIGGGHTS aborts on), "
                                               f"got {blade['edge_radius_m']:g}")
    if blade["edge_radius_m"] > blade["thickness_m"] / 2:
        raise CaseError("blade.edge_radius_m", f"expected at most half the blade thickness, {blade['thickness_m'] / 2:g} m, got {blade['edge_radius_m']:g}")
    if blade["width_m"] < case["stem"]["diameter_m"]:
        raise CaseError("blade.width_m", f"expected at least the stem diameter {case['stem']['diameter_m']:g} m, got {blade['width_m']:g}")


def _tube_checks(case: dict, largest: float) -> None:
    """A tube is carved from a one-tissue packing of the stem's circle (tomatodem/specimen): it
    must fit in that circle, its hole inside it, and its wall hold a particle."""
    tube, radius = case["tube"], case["stem"]["diameter_m"] / 2
    if case["stem"]["model"] != "traditional":
        raise CaseError("tube", f"expected stem.model = 'traditional' (one tissue: a CT section gives no tissue "
                                f"boundaries), got {case['stem']['model']!r}")
    for axis in ("a", "b"):
        outer, inner = tube[f"outer_{axis}_m"], tube[f"inner_{axis}_m"]
        if outer > radius * (1 + _SURFACE_RTOL):
            raise CaseError(f"tube.outer_{axis}_m", f"expected at most the stem radius stem.diameter_m/2 = {radius:g} m "
                                                    f"(the tube is carved from the stem's packing), got {outer:g}")
        if outer - inner < TUBE_WALL_PARTICLES * largest:
            raise CaseError(f"tube.inner_{axis}_m", f"expected at most outer_{axis}_m minus {TUBE_WALL_PARTICLES} "
                                                    f"particle diameters, {outer - TUBE_WALL_PARTICLES * largest:g} m "
                                                    f"(a thinner wall packs into loose particles, not a tube), got {inner:g}")
    if (tube["inner_a_m"] == 0) != (tube["inner_b_m"] == 0):
        raise CaseError("tube.inner_a_m", "expected both inner semi-axes 0 (solid) or both above 0, got "
                                          f"{tube['inner_a_m']:g} and {tube['inner_b_m']:g}")
