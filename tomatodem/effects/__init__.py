"""The catalog of model effects the calibrated model may lack (docs/diagnosis.md).

Each effect is a declared, switchable section of a case, ``[effects.NAME]`` with its own
parameters (``Num`` rules, so the case validator checks them like any other field). Two kinds:

- *measurement* effects live between the specimen and the recorded curve (the machine, the
  trigger). They never reach a solver: ``measured_curve`` applies them to a simulated curve.
- *physical* effects change the stem or the test. ``apply_physical`` maps them onto case fields
  or per-particle/per-bond arrays of the specimen before any deck is written, so LIGGGHTS and
  YADE both get exactly the same change.

This module imports nothing of ``tomatodem.case``: the case validator imports the catalog, so
the catalog declares its parameters with the field rules of ``tomatodem.fields`` and changes a
case only through the case's own methods.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..fields import Num
from ..errors import CaseError

MEASUREMENT = "measurement"
PHYSICAL = "physical"


@dataclass(frozen=True)
class Effect:
    name: str
    kind: str                   # MEASUREMENT or PHYSICAL
    parameters: dict            # {parameter: Num}: the table [effects.NAME] holds
    fit: str                    # the parameter the diagnosis fits
    search: tuple               # (lo, hi) the diagnosis searches for ``fit``
    signature: str              # what the effect does to a force curve
    maps_onto: str | None = None  # the case field a physical effect sets, if it is one field
    log_search: bool = False    # search ``fit`` on a log scale (stiffnesses, ratios)


EFFECTS_CATALOG: dict[str, Effect] = {e.name: e for e in (
    Effect(
        "compliance", MEASUREMENT,
        {"stiffness_N_m": Num(1.0, 1e10, "N/m", "series stiffness of testing machine and fixture")},
        fit="stiffness_N_m", search=(1e2, 1e8), log_search=True,
        signature="the crosshead travels blade travel + F/k, so every sample is late by F/(k v): "
                  "a peak is delayed in proportion to its force, the rise gets shallower, a drop "
                  "after a peak becomes a vertical snap-back"),
    Effect(
        "trigger_offset", MEASUREMENT,
        {"offset_s": Num(-100.0, 100.0, "s", "recorded time minus model time (recording started early: > 0)")},
        fit="offset_s", search=(-2.0, 2.0),
        signature="all times shift by t0, peaks by the same amount whatever their force"),
    Effect(
        "bond_damping", PHYSICAL,
        {"damping_ratio": Num(0.0, 1.0, "", "viscous bond damping as a fraction of critical")},
        fit="damping_ratio", search=(0.0, 1.0), maps_onto="bonds.damping_ratio",
        signature="a rate-dependent force added to the elastic one: the whole curve rises, more at "
                  "higher blade speed (it scales with speed), fewer bonds break"),
    Effect(
        "blade_friction", PHYSICAL,
        {"static_friction": Num(0.0, 10.0, "", "stem-on-steel static friction coefficient")},
        fit="static_friction", search=(0.2, 1.2), maps_onto="contact.stem_steel.static_friction",
        signature="tissue dragged along the blade faces: a post-peak tail that does not fall to zero, "
                  "little change before the first peak"),
    Effect(
        "blade_edge", PHYSICAL,
        # From 50 um, the case's floor: a rounding far below the smallest particle is a sharp edge
        # to the stem. On a blunt blade the case rules may refuse the low end (tomatodem/rig.py).
        {"edge_radius_m": Num(5e-5, 0.01, "m", "rounding radius of the blade edge (bluntness)")},
        fit="edge_radius_m", search=(5e-5, 4e-4), maps_onto="blade.edge_radius_m",
        signature="a blunt edge crushes before it cuts: a later, higher first peak and a steeper rise"),
    Effect(
        "anisotropy", PHYSICAL,
        {"axial_ratio": Num(0.05, 20.0, "", "axial / radial bond kn, ks, sigma_max, tau_max")},
        fit="axial_ratio", search=(0.5, 4.0), log_search=True,
        signature="bonds along the stem axis x scaled by 1 + (ratio - 1) cos^2(theta): the blade "
                  "cuts across axial bonds, so the peak forces change, and the ratio of first to "
                  "second peak with them"),
    Effect(
        "void_pith", PHYSICAL,
        {"void_radius_m": Num(0.0, 0.1, "m", "radius of the hollow core of the pith")},
        fit="void_radius_m", search=(0.0, 1.6e-3),
        signature="a hollow stem: the force drops while the blade crosses the core (between the "
                  "two peaks), the second peak comes from less tissue"),
)}

# What the case validator checks for [effects.NAME]: {name: {parameter: Num}}.
EFFECTS: dict[str, dict] = {name: effect.parameters for name, effect in EFFECTS_CATALOG.items()}


def effect(name: str) -> Effect:
    if name not in EFFECTS_CATALOG:
        raise CaseError("effect", f"expected one of {', '.join(EFFECTS_CATALOG)}, got {name!r}")
    return EFFECTS_CATALOG[name]


# -- measurement effects: pure functions of a curve ---------------------------------------------

def compliance_times(time_s, force_N, stiffness_N_m: float, speed_m_s: float) -> np.ndarray:
    """Recorded times of a test through a series spring of stiffness k.

    The crosshead is at blade travel + F/k, i.e. time t + F/(k v). Where the force falls faster
    than the crosshead moves, the spring unloads at a standing crosshead (snap-back), so the
    recorded time is the running maximum: it never goes back.
    """
    t = np.asarray(time_s, float) + np.asarray(force_N, float) / (stiffness_N_m * speed_m_s)
    return np.maximum.accumulate(t)


def offset_times(time_s, offset_s: float) -> np.ndarray:
    return np.asarray(time_s, float) + offset_s


def measured_curve(time_s, force_N, effects: dict, speed_m_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(time_s, force_N) a recorder would see of a simulated curve, with the measurement effects
    in ``effects`` ({name: {parameter: value}}) applied: compliance on the blade's travel first,
    then the trigger offset on the clock."""
    t = np.asarray(time_s, float)
    f = np.asarray(force_N, float)
    if "compliance" in effects:
        t = compliance_times(t, f, effects["compliance"]["stiffness_N_m"], speed_m_s)
    if "trigger_offset" in effects:
        t = offset_times(t, effects["trigger_offset"]["offset_s"])
    return t, f


def sample(time_s, force_N, at_s) -> np.ndarray:
    """A recorded curve read at times ``at_s``: zero force before it starts (the blade has not
    touched: the case's initial gap), its last force after it ends. Where the recorded time stands
    still (a snap-back), the force after the drop is the one read."""
    t = np.asarray(time_s, float)
    f = np.asarray(force_N, float)
    keep = np.concatenate([t[1:] > t[:-1], [True]])  # last sample of each standing time
    return np.interp(np.asarray(at_s, float), t[keep], f[keep], left=0.0, right=f[keep][-1])


# -- physical effects: case fields and specimen arrays ------------------------------------------

def axial_factor(bond_vectors, ratio: float) -> np.ndarray:
    """1 + (ratio - 1) cos^2(theta), theta the angle between each bond and the stem axis x."""
    v = np.asarray(bond_vectors, float)
    cos2 = v[:, 0] ** 2 / np.einsum("ij,ij->i", v, v)
    return 1.0 + (ratio - 1.0) * cos2


def anisotropic(specimen, ratio: float):
    """The specimen with every bond's kn, ks, sigma_max and tau_max scaled by its axial factor."""
    i, j = specimen.bonds[:, 0], specimen.bonds[:, 1]
    factor = axial_factor(specimen.positions[j] - specimen.positions[i], ratio)
    return replace(specimen, bond_kn=specimen.bond_kn * factor, bond_ks=specimen.bond_ks * factor,
                   bond_sigma=specimen.bond_sigma * factor, bond_tau=specimen.bond_tau * factor)


def hollow(specimen, void_radius_m: float):
    """The specimen without the pith particles whose centres lie within ``void_radius_m`` of the
    stem axis, and without their bonds; particles and bonds renumbered in their old order."""
    field = "effects.void_pith.void_radius_m"
    if "pith" not in specimen.layer_names:
        raise CaseError(field, f"needs a pith layer; this model's layers are {', '.join(specimen.layer_names)}")
    pith = specimen.layer_names.index("pith")
    pith_outer = specimen.layer_radii_m[pith][1]
    if void_radius_m > pith_outer:
        raise CaseError(field, f"expected a number in [0, {pith_outer:g}] m (the pith's outer radius), got {void_radius_m:g}")
    y = specimen.positions[:, 1]
    z = specimen.positions[:, 2] - specimen.diameter_m / 2
    removed = (specimen.layer == pith) & (np.hypot(y, z) < void_radius_m)
    new_index = np.cumsum(~removed) - 1
    keep_bond = ~removed[specimen.bonds].any(axis=1)
    bonds = new_index[specimen.bonds[keep_bond]].astype(specimen.bonds.dtype)
    per_bond = {name: getattr(specimen, name)[keep_bond]
                for name in ("bond_type", "bond_kn", "bond_ks", "bond_sigma", "bond_tau", "bond_radius")}
    return replace(specimen, positions=specimen.positions[~removed], radii=specimen.radii[~removed],
                   layer=specimen.layer[~removed], bonds=bonds, **per_bond)


def case_fields(effects: dict) -> dict:
    """{dotted case field: value} the declared physical effects set."""
    out = {}
    for name, params in effects.items():
        e = EFFECTS_CATALOG[name]
        if e.kind == PHYSICAL and e.maps_onto:
            out[e.maps_onto] = params[e.fit]
    return out


def apply_physical(case, specimen):
    """(case, specimen) with the case's physical effects applied; what every deck is written from."""
    effects = case.effects.to_dict()
    fields = case_fields(effects)
    if fields:
        case = case.with_values(fields)
    if "anisotropy" in effects:
        specimen = anisotropic(specimen, effects["anisotropy"]["axial_ratio"])
    if "void_pith" in effects and effects["void_pith"]["void_radius_m"] > 0:
        specimen = hollow(specimen, effects["void_pith"]["void_radius_m"])
    return case, specimen


def with_effects(case, effects: dict):
    """A new validated case with ``effects`` ({name: {parameter: value}}) declared on top of its own."""
    merged = case.effects.to_dict()
    for name, params in effects.items():
        merged[name] = {**merged.get(name, {}), **params}
    return case.with_section("effects", merged)


def physical_only(case):
    """The case without its measurement effects: what a solver run depends on, so a run with a
    measurement effect declared is the same run (and run id) as one without."""
    effects = case.effects.to_dict()
    kept = {n: p for n, p in effects.items() if EFFECTS_CATALOG[n].kind == PHYSICAL}
    return case if kept == effects else case.with_section("effects", kept)


__all__ = ["EFFECTS", "EFFECTS_CATALOG", "Effect", "MEASUREMENT", "PHYSICAL", "apply_physical", "axial_factor",
           "compliance_times", "effect", "hollow", "anisotropic", "measured_curve", "offset_times",
           "physical_only", "sample", "with_effects"]
