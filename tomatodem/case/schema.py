"""The case schema: every field a case may hold, its type, unit and allowed range.

The schema is data so that validation, the documentation (``tomatodem case schema``) and the
error messages all come from one place. A case is data, never code: strings are accepted
only from closed sets (or, for ``meta``, as plain single-line text that no deck ever sees).
"""

from __future__ import annotations

from ..errors import CaseError
from ..fields import Choice, Flag, Num, Text

LAYER_ORDER = ("pith", "xylem", "epidermis", "uniform")
MODEL_LAYERS = {"enhanced": ("pith", "xylem", "epidermis"), "traditional": ("uniform",)}


def _material(what: str) -> dict:
    return {
        "density_kg_m3": Num(1.0, 1e5, "kg/m3", f"density of {what}"),
        "poisson_ratio": Num(0.0, 0.5, "", f"Poisson's ratio of {what}", hi_open=True),
        "shear_modulus_Pa": Num(1e3, 1e12, "Pa", f"shear modulus of {what}"),
    }


def _contact(what: str) -> dict:
    return {
        "restitution": Num(0.0, 1.0, "", f"coefficient of restitution, {what}", lo_open=True),
        "static_friction": Num(0.0, 10.0, "", f"static friction coefficient, {what}"),
        "rolling_friction": Num(0.0, 10.0, "", f"rolling friction coefficient, {what}"),
    }


LAYER_FIELDS = {
    "outer_radius_m": Num(0.0, 0.5, "m", "outer radius of the layer's annulus", lo_open=True),
    "particle_diameter_m": Num(1e-5, 0.05, "m", "diameter of the layer's particles"),
}

BOND_TYPE_FIELDS = {
    "kn_N_m3": Num(0.0, 1e16, "N/m3", "normal stiffness per unit area", lo_open=True),
    "ks_N_m3": Num(0.0, 1e16, "N/m3", "tangential stiffness per unit area", lo_open=True),
    "sigma_max_Pa": Num(0.0, 1e13, "Pa", "critical normal (tensile) stress", lo_open=True),
    "tau_max_Pa": Num(0.0, 1e13, "Pa", "critical shear stress", lo_open=True),
}
# Optional per bond type: absent, the type takes the [bonds] value (and the case's canonical form,
# its digest and its decks are those of a case without the field).
BOND_TYPE_OPTIONAL_FIELDS = {
    "extra_separation_factor": Num(0.0, 1.5, "", "this bond type breaks when its centre distance exceeds "
                                   "(bonds.contact_radius_factor + extra) x (r_a + r_b): a larger break stretch for one "
                                   "layer pair, its bonds still formed within contact_radius_factor; only with "
                                   "break_on_separation"),
}

# Sections with fixed fields. `layers`, the bond types inside `bonds` and `effects` are
# tables keyed by name and are checked by the validator against the model.
SCHEMA: dict[str, dict] = {
    "meta": {
        "name": Text("case name", pattern=r"[a-z0-9][a-z0-9._-]{0,63}"),
        "description": Text("what the case models"),
        "seed": Num(0, 2**31 - 1, "", "packing seed; same seed, same specimen", integer=True),
    },
    "stem": {
        "model": Choice(tuple(MODEL_LAYERS), "enhanced: three tissue layers; traditional: one particle type"),
        "diameter_m": Num(1e-3, 0.2, "m", "stem diameter"),
        "length_m": Num(0.0, 1.0, "m", "stem specimen length", lo_open=True),
    },
    "material": _material("stem tissue"),
    "steel": _material("blade and anvil steel"),
    "contact": {
        "law": Choice(("hertz_mindlin", "linear"), "contact law of unbonded pairs and of particles on the blade and "
                      "anvil. hertz_mindlin: the paper's (EDEM's); linear: YADE's FrictPhys springs, k_n = "
                      "2 E_a R_a E_b R_b / (E_a R_a + E_b R_b) and k_s the same with E nu for E, constant over a "
                      "contact, undamped and without rolling resistance, which LIGGGHTS (hooke/stiffness) and YADE "
                      "(Law2_ScGeom_FrictPhys_CundallStrack) both express exactly; needs restitution 1 and rolling "
                      "friction 0"),
        "rolling_model": Choice(("epsd2", "cdt"), "LIGGGHTS's rolling resistance. epsd2: an elastic-plastic "
                                "rolling spring capped at the rolling friction torque, as YADE's Mindlin law; cdt: "
                                "a constant torque against the relative spin (EDEM's standard model), which "
                                "chatters under explicit integration and makes the quasi-static force depend on the "
                                "time step and speed-up (docs/journal.md, 'Fidelity presets'); YADE takes epsd2 only"),
        "stem_stem": _contact("stem on stem"),
        "stem_steel": _contact("stem on steel"),
    },
    "bonds": {
        "contact_radius_factor": Num(1.0, 2.0, "", "bond if centre distance < factor x (r_a + r_b)"),
        "radius_m": Num(0.0, 0.01, "m", "bond radius R_b (the paper's x21)", lo_open=True),
        "criterion": Choice(("stress", "force"), "stress: EDEM force+moment criterion; force: force only (YADE)"),
        "damping_ratio": Num(0.0, 1.0, "", "viscous bond damping as a fraction of critical"),
        "break_on_separation": Flag("also break a bond when its contact spheres part: centre distance > "
                                    "contact_radius_factor x (r_a + r_b), as EDEM drops the contact"),
        "contact_while_bonded": Flag("bonded particles that overlap also interact by Hertz-Mindlin contact besides "
                                     "their bond (EDEM); false: through the bond only, until it breaks"),
    },
    "blade": {
        "thickness_m": Num(1e-5, 0.05, "m", "blade thickness along the stem axis"),
        "width_m": Num(1e-4, 1.0, "m", "blade extent across the stem (y)"),
        "edge_angle_deg": Num(1.0, 180.0, "deg", "included angle of the bevelled edge; 180 = flat"),
        "edge_radius_m": Num(0.0, 0.01, "m", "edge rounding radius; 0 = sharp"),
    },
    "test": {
        "speed_m_s": Num(0.0, 10.0, "m/s", "blade speed of the physical test", lo_open=True),
        "stroke_m": Num(0.0, 0.2, "m", "blade travel", lo_open=True),
        "initial_gap_m": Num(0.0, 0.01, "m", "blade edge above the stem top at t = 0"),
        "slot_clearance_m": Num(0.0, 0.01, "m", "anvil slot width minus blade thickness"),
    },
    # Optional: a hollow elliptical section (a root) carved from the stem's packing (validate.py).
    "tube": {
        "outer_a_m": Num(1e-4, 0.1, "m", "outer semi-axis along the load (z; a root's CT ao)"),
        "outer_b_m": Num(1e-4, 0.1, "m", "outer semi-axis across the load (y; a root's CT bo)"),
        "inner_a_m": Num(0.0, 0.1, "m", "inner (hollow core) semi-axis along the load (ai2); 0: solid"),
        "inner_b_m": Num(0.0, 0.1, "m", "inner semi-axis across the load (bi2); 0: solid"),
    },
    # Optional: only a case for the three_point_bending test has it (validate.py).
    "bending": {
        "span_m": Num(1e-3, 1.0, "m", "distance between the axes of the two supports"),
        "support_radius_m": Num(1e-4, 0.05, "m", "radius of each cylindrical support"),
        "nose_radius_m": Num(1e-4, 0.05, "m", "radius of the cylindrical loading nose"),
        "speed_m_s": Num(0.0, 10.0, "m/s", "crosshead (nose) speed of the physical test", lo_open=True),
        "stroke_m": Num(0.0, 0.1, "m", "nose travel", lo_open=True),
        "initial_gap_m": Num(0.0, 0.01, "m", "nose above the specimen's top at t = 0"),
    },
    "fidelity": {
        "preset": Choice(("quick", "paper"), "quick: a stem segment around the cut; paper: full length"),
        "segment_length_m": Num(0.0, 1.0, "m", "simulated stem length at quick fidelity", lo_open=True),
        "speedup": Num(1.0, 1e5, "", "quasi-static acceleration of the blade (x real speed)"),
        "timestep_safety": Num(0.0, 1.0, "", "time step as a fraction of the stable limit", lo_open=True),
        "output_interval_s": Num(0.0, 10.0, "s", "history sampling interval in physical test time", lo_open=True),
        "yade_check_interval": Num(1, 1000, "steps", "steps between YADE's Python bond checks (stress criterion, "
                                   "contact of touching bonded particles, parting); LIGGGHTS checks every step",
                                   integer=True),
        "yade_facet_hertzian": Flag("YADE's sphere-rig (blade, anvil) Hertz radius: true: R* = r, a sphere on a "
                                    "plane, as LIGGGHTS; false: 2r/3, what YADE's facets give"),
        "liggghts_bond_point": Choice(("radius_split", "middle"), "where LIGGGHTS's bond fix puts a bond's contact "
                                      "point on the centre line: radius_split: d r_a/(r_a + r_b) from a; middle: the "
                                      "middle of the overlap or gap, (d + r_a - r_b)/2 from a, YADE's (its ScGeom) and "
                                      "Potyondy & Cundall's; the same for touching particles"),
    },
}

# Sections a case may leave out; a missing one (or field) takes these values.
OPTIONAL_SCHEMA: dict[str, dict] = {
    "output": {
        "frames": Num(0, 10000, "", "particle frames the solver writes during the run, evenly over the stroke, "
                      "for ParaView (tomatodem shear --vtk) and the cut pictures; 0 = none", integer=True),
    },
}
OPTIONAL_DEFAULTS = {"output": {"frames": 0}}

# Each effect is a named table of its own parameters: the catalog is tomatodem.effects.EFFECTS
# (imported by the validator, so this module stays free of an import cycle).


def rule_at(field: str):
    """The rule of a dotted case field, e.g. ``bonds.xylem_xylem.kn_N_m3`` (a bond type's and a
    layer's fields are the same for every type and layer)."""
    parts = field.split(".")
    if len(parts) == 3 and parts[0] == "bonds":
        spec = {**BOND_TYPE_FIELDS, **BOND_TYPE_OPTIONAL_FIELDS}
    elif len(parts) == 3 and parts[0] == "layers":
        spec = LAYER_FIELDS
    else:
        spec = SCHEMA
        for part in parts[:-1]:
            spec = spec.get(part, {}) if isinstance(spec, dict) else {}
    rule = spec.get(parts[-1]) if isinstance(spec, dict) else None
    if rule is None or isinstance(rule, dict):
        raise CaseError(field, "no such field in the case schema")
    return rule
