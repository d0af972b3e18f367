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

# Test kinds by name (tomatodem.experiments, which this low layer does not import). A measurement
# effect of the testing machine belongs to every test; the blade's, the pith's and the trigger's
# clock to the shear alone (a bending machine's recorder is read on its extension: deflection_offset).
# The physical effects are the shear's so far: on a bending specimen each costs a grid of runs
# per packing, and the recalibration's responses are the shear's peaks (docs/diagnosis.md).
SHEAR = ("blade_shear",)
BENDING = ("three_point_bending",)
BOTH = SHEAR + BENDING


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
    typical: Typical | None = None  # the range a real test's value lies in, and what a value outside means
    tests: tuple = SHEAR        # the test kinds (tomatodem.experiments) it is a candidate of

    def applies_to(self, test: str) -> bool:
        return test in self.tests


@dataclass(frozen=True)
class Typical:
    """Where a fitted value of an effect is plausible as that effect, the source of the range, and
    the likelier reading of a value below or above it (docs/diagnosis.md, "Plausibility")."""
    lo: float
    hi: float
    unit: str
    source: str
    below: str                  # what a fitted value under ``lo`` more likely stands for
    above: str                  # ... over ``hi``

    def flag(self, label: str, value: float) -> str | None:
        """None inside the range; else a sentence naming the value, the range and the likelier reading."""
        if self.lo <= value <= self.hi:
            return None
        side, reading = ("below", self.below) if value < self.lo else ("above", self.above)
        return (f"{label} {_si(value, self.unit)} is {side} the typical {_si(self.lo, self.unit)} .. "
                f"{_si(self.hi, self.unit)} ({self.source})" + (f": {reading}" if reading else ""))


def _si(value: float, unit: str) -> str:
    if unit == "N/m" and abs(value) >= 1e3:
        return f"{value / 1e3:.3g} kN/m" if abs(value) < 1e6 else f"{value / 1e6:.3g} MN/m"
    return f"{value:.3g} {unit}".rstrip()


EFFECTS_CATALOG: dict[str, Effect] = {e.name: e for e in (
    Effect(
        "compliance", MEASUREMENT,
        {"stiffness_N_m": Num(1.0, 1e10, "N/m", "series stiffness of testing machine and fixture")},
        fit="stiffness_N_m", search=(1e2, 1e8), log_search=True,
        signature="the crosshead travels blade travel + F/k, so every sample is late by F/(k v): "
                  "a peak is delayed in proportion to its force, the rise gets shallower, a drop "
                  "after a peak becomes a vertical snap-back",
        typical=Typical(1e5, 1e9, "N/m", "a universal testing machine's load train is 1e5 N/m or stiffer: the "
                        "maize brace-root bending data set shows slopes up to 151 N/mm, which needs a load train "
                        "of at least 1.5e5 N/m",
                        below="far softer than a testing machine: it stands for deformation of the specimen before "
                              "failure that the model lacks (crushing under the blade, a soft support), not for the machine",
                        above="stiffer than any load train: the delay it fits is within round-off of none"),
        tests=BOTH),
    Effect(
        "trigger_offset", MEASUREMENT,
        {"offset_s": Num(-100.0, 100.0, "s", "recorded time minus model time (recording started early: > 0)")},
        fit="offset_s", search=(-2.0, 2.0),
        signature="all times shift by t0, peaks by the same amount whatever their force",
        typical=Typical(-0.5, 0.5, "s", "a recorder started by hand or on a force threshold is off by the blade's "
                        "approach, 0.1 s for the paper's 0.2 mm gap at 2 mm/s, or by a few samples",
                        below="the blade meets the stem later than the case's geometry says: likelier a larger gap "
                              "or a thinner stem than the case's",
                        above="the blade meets the stem earlier than the case's geometry says: likelier a smaller "
                              "gap or a thicker stem than the case's")),
    Effect(
        "zero_offset", MEASUREMENT,
        {"force_N": Num(-1e4, 1e4, "N", "constant force the load cell adds to every sample (preload, tare error)")},
        fit="force_N", search=(-10.0, 10.0),
        signature="every sample reads F0 more, before contact too: the curve starts at F0 instead of 0 and "
                  "every peak is F0 higher, its time unchanged",
        typical=Typical(-1.0, 1.0, "N", "real testing-machine files begin at a preload: 0.2-0.9 N at the first "
                        "sample of the maize brace-root bending curves",
                        below="a force level the model has too much of over the whole curve: likelier a "
                              "calibration that is too strong than a tare error",
                        above="a force level the model lacks over the whole curve (a sustained friction, a "
                              "stronger tissue): likelier physical than a tare error"),
        tests=BOTH),
    Effect(
        "load_cell_filter", MEASUREMENT,
        {"time_constant_s": Num(0.0, 100.0, "s", "first-order low-pass of the load cell's conditioner (1 / (2 pi f_c))")},
        fit="time_constant_s", search=(1e-4, 1.0), log_search=True,
        signature="the force is smoothed over tau: peaks come later by about tau and lower, a drop becomes an "
                  "exponential decay; a slow rise is unchanged",
        typical=Typical(1e-4, 0.05, "s", "load-cell conditioners filter at 3 Hz to 1 kHz (tau = 1 / (2 pi f_c)); "
                        "a quasi-static test records at 10-1000 Hz",
                        below="no smoothing the recorder could show",
                        above="smoother than a load cell's filter: likelier a failure that spreads more gradually "
                              "through the tissue than the model's (progressive damage the model lacks)"),
        tests=BOTH),
    Effect(
        "deflection_offset", MEASUREMENT,
        {"offset_m": Num(-0.1, 0.1, "m", "the tool's travel past its first contact at which the recorder's travel "
                                         "reads zero (a test started at a preload: > 0)")},
        fit="offset_m", search=(-0.5e-3, 1.0e-3), tests=BENDING,
        signature="every sample is read d0 earlier in deflection: the curve starts at the load the model carries at "
                  "d0 (a preload), its toe line meets zero load d0 before the first sample, the maximum comes d0 "
                  "earlier at the same load",
        typical=Typical(0.0, 3e-4, "m", "bending files start at a preload: 0.2-0.9 N at the first sample of the "
                        "maize brace-root curves, whose toe lines reach zero load 0.05-0.23 mm before it",
                        below="the recorder zeroed before the nose met the specimen: likelier a thinner section "
                              "than the case's, or a gap the case does not have",
                        above="a longer toe than a preload makes: likelier seating on the supports or crushing "
                              "under the nose that the model lacks")),
    Effect(
        "bond_damping", PHYSICAL,
        {"damping_ratio": Num(0.0, 1.0, "", "viscous bond damping as a fraction of critical")},
        fit="damping_ratio", search=(0.0, 1.0), maps_onto="bonds.damping_ratio",
        signature="a rate-dependent force added to the elastic one: the whole curve rises, more at "
                  "higher blade speed (it scales with speed), fewer bonds break",
        typical=Typical(0.0, 0.3, "", "the bond fix's viscous term is a numerical dashpot; bonded-particle models "
                        "of plant tissue use a few tenths of critical at most (the project's judgement: no measured "
                        "damping ratio of stem tissue is known to it)",
                        below="", above="more damping than tissue has: likelier a force level the calibration "
                                        "misses (bonds too soft) that the dashpots make up for")),
    Effect(
        "blade_friction", PHYSICAL,
        {"static_friction": Num(0.0, 10.0, "", "stem-on-steel static friction coefficient")},
        fit="static_friction", search=(0.2, 1.2), maps_onto="contact.stem_steel.static_friction",
        signature="tissue dragged along the blade faces: a post-peak tail that does not fall to zero, "
                  "little change before the first peak",
        typical=Typical(0.2, 0.8, "", "plant tissue on steel: the paper's calibrated stem-steel static friction "
                        "is 0.62 (Table 1); wet tissue on polished steel is lower",
                        below="less friction than wet tissue on steel: likelier no tail to explain",
                        above="more friction than tissue on steel: likelier debris jammed between blade and anvil")),
    Effect(
        "blade_edge", PHYSICAL,
        # From 50 um, the case's floor: a rounding far below the smallest particle is a sharp edge
        # to the stem. On a blunt blade the case rules may refuse the low end (tomatodem/rig.py).
        {"edge_radius_m": Num(5e-5, 0.01, "m", "rounding radius of the blade edge (bluntness)")},
        fit="edge_radius_m", search=(5e-5, 4e-4), maps_onto="blade.edge_radius_m",
        signature="a blunt edge crushes before it cuts: a later, higher first peak and a steeper rise",
        typical=Typical(5e-5, 2e-4, "m", "a sharpened cutting blade's edge is rounded to some tens of micrometres; "
                        "a worn one to a few tenths of a millimetre (the project's judgement)",
                        below="", above="blunter than a cutting blade: likelier crushing of tissue the model lacks "
                                        "(too weak in compression), or debris jammed in the anvil slot")),
    Effect(
        "anisotropy", PHYSICAL,
        {"axial_ratio": Num(0.05, 20.0, "", "axial / radial bond kn, ks, sigma_max, tau_max")},
        fit="axial_ratio", search=(0.5, 4.0), log_search=True,
        signature="bonds along the stem axis x scaled by 1 + (ratio - 1) cos^2(theta): the blade "
                  "cuts across axial bonds, so the peak forces change, and the ratio of first to "
                  "second peak with them",
        typical=Typical(1.0, 4.0, "", "stem tissue is stiffer and stronger along the fibres than across "
                        "(axial / radial ratios of a few; the project's judgement for tomato stems)",
                        below="weaker along the stem than across it, unlike fibrous tissue: likelier a peak-ratio "
                              "the model's layers get wrong",
                        above="more anisotropic than stem tissue: likelier a layer's stiffness the calibration got wrong")),
    Effect(
        "void_pith", PHYSICAL,
        {"void_radius_m": Num(0.0, 0.1, "m", "radius of the hollow core of the pith")},
        fit="void_radius_m", search=(0.0, 1.6e-3),
        signature="a hollow stem: the force drops while the blade crosses the core (between the "
                  "two peaks), the second peak comes from less tissue",
        typical=Typical(0.0, 1.6e-3, "m", "a tomato stem's pith can be hollow in its centre, within the pith "
                        "(the case's pith radius bounds it)",
                        below="", above="")),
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


def low_pass(time_s, force_N, time_constant_s: float) -> np.ndarray:
    """A first-order low-pass (an RC filter of time constant tau) of a force sampled at
    non-decreasing times, exact for a force held between samples: y_k = y_(k-1) +
    (1 - exp(-dt / tau)) (x_k - y_(k-1)), starting at rest on the first sample. A standing time
    (a snap-back, dt = 0) passes the force on unchanged in time: the filter has had no time."""
    t = np.asarray(time_s, float)
    x = np.asarray(force_N, float)
    if time_constant_s <= 0 or x.size == 0:
        return x.copy()
    gain = 1.0 - np.exp(-np.diff(t) / time_constant_s)
    y = np.empty_like(x)
    y[0] = x[0]
    for k in range(1, x.size):   # a recursion: each output needs the one before
        y[k] = y[k - 1] + gain[k - 1] * (x[k] - y[k - 1])
    return y


def measured_curve(time_s, force_N, effects: dict, speed_m_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(time_s, force_N) a recorder would see of a simulated curve, with the measurement effects
    in ``effects`` ({name: {parameter: value}}) applied in the order of the measuring chain:
    compliance on the blade's travel (from the true force), the load cell's filter on the force
    over the recorded time, its zero offset added, then the trigger offset on the clock and the
    deflection offset on the recorded travel (x - d0, i.e. t - d0 / v)."""
    t = np.asarray(time_s, float)
    f = np.asarray(force_N, float)
    if "compliance" in effects:
        t = compliance_times(t, f, effects["compliance"]["stiffness_N_m"], speed_m_s)
    if "load_cell_filter" in effects:
        f = low_pass(t, f, effects["load_cell_filter"]["time_constant_s"])
    if "zero_offset" in effects:
        f = f + effects["zero_offset"]["force_N"]
    if "trigger_offset" in effects:
        t = offset_times(t, effects["trigger_offset"]["offset_s"])
    if "deflection_offset" in effects:
        t = offset_times(t, -effects["deflection_offset"]["offset_m"] / speed_m_s)
    return t, f


def sample(time_s, force_N, at_s) -> np.ndarray:
    """A recorded curve read at times ``at_s``: before it starts, the force of its first sample
    (the blade has not touched, the case's initial gap: zero, or a load cell's zero offset), its
    last force after it ends. Where the recorded time stands still (a snap-back), the force after
    the drop is the one read."""
    t = np.asarray(time_s, float)
    f = np.asarray(force_N, float)
    keep = np.concatenate([t[1:] > t[:-1], [True]])  # last sample of each standing time
    return np.interp(np.asarray(at_s, float), t[keep], f[keep], left=f[0], right=f[keep][-1])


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


__all__ = ["BENDING", "BOTH", "EFFECTS", "EFFECTS_CATALOG", "SHEAR", "Effect", "Typical", "MEASUREMENT", "PHYSICAL", "apply_physical", "axial_factor",
           "compliance_times", "effect", "hollow", "anisotropic", "low_pass", "measured_curve", "offset_times",
           "physical_only", "sample", "with_effects"]
