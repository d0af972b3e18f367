"""Cross-solver comparison: the same specimen and shear test on LIGGGHTS and YADE.

Pure functions on what two finished runs left behind (history tables, break events, the
store's timings, run.json): per-feature differences, whole-curve RMSE (``checks.curve_change``),
bonds broken per bond type over time, and cost per particle-step. ``tomatodem compare`` runs
the two requests and writes the report (``tomatodem/cli/compare.py``, ``docs/compare.md``).

Two modes:

* ``native``: the case as given, each solver with its own best model of the paper's physics.
* ``matched``: the case with the overrides of ``MATCHED``, which leave only the contact law and
  breakage rules both solvers implement with the same equations. What still differs is listed in
  ``MODEL_DIFFERENCES`` (``matched=False`` rows: the case cannot set them).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .checks import curve_change
from .errors import CaseError
from .features import FEATURE_UNITS, features
from .solvers import SOLVERS  # the first is the reference of every difference

MODES = ("matched", "matched-linear", "native")

# Rolling friction "off" for both solvers. Not 0: YADE's Mindlin law caps its rolling spring at
# eta * R_mean * F_n only when that cap is > 0, so eta = 0 leaves an *unlimited* elastic rolling
# spring (stiffness krot from the template), while LIGGGHTS's epsd2 and cdt at 0 apply no torque.
# This small because with fidelity.yade_facet_hertzian the rig counts as a sphere of radius 1e8 r,
# so R_mean on the blade is 5e7 r: the cap there is 5e-8 r F_n, between spheres 1e-15 r F_n: none.
ROLLING_OFF = 1e-15

# (field, value, why): the matched-mode case is case.with_values of these.
MATCHED = (
    ("bonds.criterion", "force",
     "YADE's CohFrict law breaks a bond on tension or shear force only, never on a moment; the "
     "stress criterion's moment terms exist in YADE only as a Python pass every fidelity.yade_check_interval steps"),
    ("bonds.break_on_separation", False,
     "YADE tests parting in that Python pass, not in its law, and only for bonds the previous pass found near "
     "parting; off, every bond breaks by its force limits, which both solvers test every step"),
    ("bonds.contact_while_bonded", False,
     "LIGGGHTS's pair style adds full Hertz-Mindlin (normal and tangential, with friction) to the bond of two "
     "overlapping bonded particles; YADE's CohFrict holds one interaction per pair, so it could add only a linear "
     "normal spring and no tangential contact. Off, a bonded pair is its bond's springs alone in both (LIGGGHTS: "
     "fix tomatodem/bond contact off), and Hertz-Mindlin in both once the bond breaks"),
    ("fidelity.yade_check_interval", 1,
     "the Python pass also turns a bond YADE broke in shear (left as a frictional contact with the bond's "
     "stiffness) into a Hertz-Mindlin contact, and LIGGGHTS gives the pair its contact back the next step; "
     "run every step, it also takes back the force YADE's law applies in a shear break's own step (the "
     "spring's compression and friction-capped shear), since LIGGGHTS's fix applies none"),
    ("fidelity.liggghts_bond_point", "middle",
     "where a bond acts on the centre line: YADE's ScGeom in the middle of the overlap or gap, (d + r_a - r_b)/2 "
     "from a; LIGGGHTS's fix by default split by radius, d r_a/(r_a + r_b). They differ across a gap between "
     "unequal particles (epidermis on xylem: by 0.23 times the gap), and with it the lever of the bond force and "
     "the shear a spin gives it"),
    ("fidelity.yade_facet_hertzian", True,
     "sphere on blade or anvil: LIGGGHTS's Hertz radius R* = r (a plane); YADE's rig by default 2r/3 (a facet's), 18 % softer"),
    ("bonds.damping_ratio", 0.0, "YADE's CohFrict law has no viscous bond damping (the YADE template refuses it)"),
    ("contact.rolling_model", "epsd2",
     "YADE's Mindlin law has an elastic-plastic rolling spring only; LIGGGHTS's epsd2 is of that form, cdt a "
     "constant torque (the YADE template refuses cdt)"),
    ("contact.stem_stem.rolling_friction", ROLLING_OFF,
     "the rolling springs differ (LIGGGHTS epsd2: k_t R*^2 capped at mu_r R* F_n, R* = r1 r2/(r1+r2); YADE: "
     "krot capped at eta R_mean F_n, R_mean = (r1+r2)/2, one eta for every contact); at a vanishing cap neither "
     "applies a torque"),
    ("contact.stem_steel.rolling_friction", ROLLING_OFF, "as above (YADE takes only the stem-stem value)"),
    ("contact.stem_stem.restitution", 1.0,
     "the contact damping differs: LIGGGHTS damps at 2 sqrt(5/6) beta(e) sqrt(m k) with "
     "beta = -ln e / sqrt(ln^2 e + pi^2) (ratio 0.249 at e = 0.41), YADE at the Thornton (2013) fit "
     "(ratio 0.313 at e = 0.41); e = 1 is the only value where both are the same (no damping)"),
    ("contact.stem_steel.restitution", 1.0, "as above (ratio 0.191 against 0.225 at e = 0.51)"),
)

# matched-linear: MATCHED with the contact law both solvers express exactly, for finding what else
# differs. Not matched mode's law since it did not bring the solvers closer (docs/compare.md: cut-peak
# force -10.9/+25.3/+27.1 % on the test's stem, against -5.0/-5.7/+7.9 % with Hertz-Mindlin).
LINEAR_LAW = (
    ("contact.law", "linear",
     "Hertz-Mindlin's tangential spring k_t = 8 G* sqrt(R* delta) is total in LIGGGHTS (k_t(delta now) times the "
     "accumulated displacement) and incremental in YADE (k_t(delta) du added each step): measured on two spheres "
     "pressed while sheared, YADE's tangential force is 0.668 of LIGGGHTS's (2/3 in closed form), the normal "
     "forces equal to 1e-6. The linear law's k_s is constant over a contact, so total and incremental are the "
     "same force (same test: within 0.3 %); k_n, k_s are YADE's FrictPhys rule, which LIGGGHTS's hooke/stiffness "
     "gets per type pair, the blade and anvil included"),
    ("contact.stem_stem.restitution", 1.0,
     "the linear law is undamped in both solvers (YADE's CundallStrack law has no dashpot, LIGGGHTS's gamma_n "
     "and gamma_t are 0); the case must say so (validation)"),
    ("contact.stem_steel.restitution", 1.0, "as above"),
    ("contact.stem_stem.rolling_friction", 0.0,
     "the linear law has no rolling resistance in either solver (YADE's CundallStrack law none, LIGGGHTS's pair "
     "style and mesh walls get no rolling_friction model); the case must say so (validation)"),
    ("contact.stem_steel.rolling_friction", 0.0, "as above"),
)
# The facet radius and the rolling model are left as the case has them: LIGGGHTS's stem-steel k_n takes the
# facet's reference radius either way, and the linear law has no rolling spring.
MATCHED_LINEAR = tuple(row for row in MATCHED if row[0] not in {f for f, _, _ in LINEAR_LAW}
                       | {"fidelity.yade_facet_hertzian", "contact.rolling_model"}) + LINEAR_LAW

# Every model-form difference between the two decks (templates/liggghts/shear.lmp.j2 with
# fix tomatodem/bond, templates/yade/shear.py.j2 with bonds.py.j2). ``matched``: whether the
# matched mode's overrides remove it.
MODEL_DIFFERENCES = (
    {"aspect": "bond breakage criterion",
     "liggghts": "stress (EDEM: force + moment terms) or force, checked every step in the fix",
     "yade": "tension/shear force limits every step in CohFrict; the moment terms of the stress "
             "criterion only in a Python pass every fidelity.yade_check_interval steps (default 50: a bond let go "
             "up to 49 steps late)",
     "matched": True},
    {"aspect": "separation breakage (contact spheres part)",
     "liggghts": "centre distance tested every step",
     "yade": "tested by the Python pass every fidelity.yade_check_interval steps, only for bonds the last pass "
             "found within 10 % of parting (PARTING_MARGIN): at the default 50 a bond keeps pulling up to 49 steps "
             "past parting (matched mode turns separation breakage off in both)",
     "matched": True},
    {"aspect": "bond damping",
     "liggghts": "optional viscous damping per bond mode (bonds.damping_ratio)",
     "yade": "none (refused)", "matched": True},
    {"aspect": "a bond's breaking step",
     "liggghts": "no bond force in the step a bond breaks (either limit); the pair's contact from the next step",
     "yade": "a tension break: none; a shear break: CohFrict applies the spring's compression and the shear "
             "force capped at friction once more. With fidelity.yade_check_interval = 1 the Python pass takes "
             "that back in the same step (BondSet._take_back); at K > 1 the broken bond then stays a "
             "frictional contact with the bond's normal spring for up to K - 1 steps",
     "matched": True},
    {"aspect": "bond contact point",
     "liggghts": "on the centre line, split by radius: d r_a/(r_a + r_b) from a; fidelity.liggghts_bond_point = "
                 "\"middle\": YADE's",
     "yade": "ScGeom6D's: the middle of the overlap or gap, r_a - penetration/2 = (d + r_a - r_b)/2 from a",
     "matched": True},
    {"aspect": "bond state integration",
     "liggghts": "all four springs incremental, stored vectors turned with the bond (two reflections + Cayley "
                 "turn about n)",
     "yade": "CohFrict: normal force total form kn (unp - penetration); shear and moments incremental "
             "(useIncrementalForm), stored vectors turned by ScGeom6D's first-order rotation",
     "matched": False},
    {"aspect": "contact of two bonded particles that overlap",
     "liggghts": "the pair style's full Hertz-Mindlin acts besides the bond (as in EDEM): normal Hertz and "
                 "the tangential spring 8 G* sqrt(R* delta) with Coulomb friction; at 1e-6 m overlap of two xylem "
                 "particles these are ~15-20 times the bond's own k A springs. bonds.contact_while_bonded = false: "
                 "none (fix tomatodem/bond contact off), Hertz-Mindlin once the bond breaks",
     "yade": "one interaction per pair: the bond's normal spring gets a constant linear stiffness (Hertz "
             "secant at 2 % overlap) added, switched on/off by the pass every fidelity.yade_check_interval steps; "
             "no tangential contact spring and no friction while bonded (only the bond's k_s A). "
             "bonds.contact_while_bonded = false: the bond's springs only, Hertz-Mindlin once the bond breaks",
     "matched": True},
    {"aspect": "bonded pairs made overlapping",
     "liggghts": "Hertz pushes them apart from step 0: the specimen relaxes and bonds part before the blade "
                 "arrives (measured: 43 of 6,228 on the quick segment); unstressed with contact_while_bonded = false",
     "yade": "the contact spring engages at the overlap a check first sees, so the pair starts unstressed "
             "(measured: none break before the blade arrives)",
     "matched": True},
    {"aspect": "normal contact damping (Hertz-Mindlin)",
     "liggghts": "2 sqrt(5/6) beta sqrt(m* S_n), beta = -ln e/sqrt(ln^2 e + pi^2): ratio 0.249 (e 0.41), 0.191 (e 0.51); "
                 "tensile (attractive) damping force allowed",
     "yade": "Thornton (2013) fit of betan(e): ratio 0.313 (e 0.41), 0.225 (e 0.51); the normal force is "
             "clipped at zero (no attraction)",
     "matched": True},
    {"aspect": "tangential contact spring (Hertz-Mindlin)",
     "liggghts": "total form: accumulated tangential displacement, projected onto the tangent plane each step, "
                 "times the current k_t = 8 G* sqrt(R* delta)",
     "yade": "incremental: k_s(delta) times each step's displacement added to a stored force that turns with "
             "the contact. Two spheres pressed while sheared (delta and s growing together): YADE's tangential "
             "force 0.668 of LIGGGHTS's, closed forms 2/3. Mode matched-linear removes it: contact.law = linear, "
             "YADE's FrictPhys + CundallStrack and LIGGGHTS's hooke/stiffness with the same k_n, k_t per type pair "
             "(tomatodem/contact_law.py), constant k_s, so one force (within 0.3 % on the same test)",
     "matched": False},
    {"aspect": "tangential contact damping",
     "liggghts": "same ratio as normal, on 8 G* sqrt(R* delta); elastic + damping force capped at mu F_n together",
     "yade": "betas = betan; dropped while the contact slides",
     "matched": True},
    {"aspect": "sphere-wall (blade, anvil) contact radius",
     "liggghts": "R* = r (mesh wall as a flat surface)",
     "yade": "the rig's polyhedra (templates/yade/rig.py.j2) get a YADE facet's stand-in radius 2 r from the "
             "RigRadius pass: R* = 2r/3, so the blade/anvil contact is 18 % softer (kno 0.816 x; measured on YADE "
             "2023.02a); 1e8 r, R* = r, with fidelity.yade_facet_hertzian. Linear law: that radius enters k_n, "
             "LIGGGHTS's stem-steel k_n included",
     "matched": True},
    {"aspect": "contacts of a sphere with the rig's surfaces",
     "liggghts": "triangle mesh: a shared edge counts for the one triangle that owns it, and every triangle the "
                 "sphere reaches is tested, so a sphere over the other face near a convex edge also gets the "
                 "edge's contact (1.85 x Hertz 10 um from the blade's cutting edge on one bevel, 1 x on the other; "
                 "2 x on a vertex of the cutting edge: tests/test_liggghts_rig_contacts.py). Measured immaterial "
                 "on the matched test's stem: the other bevel owning the edge leaves the cut peaks of seeds 1-3 "
                 "identical to 4 digits",
     "yade": "convex polyhedra (templates/yade/rig.py.j2): one contact per sphere and piece, at its nearest point "
             "(tests/test_yade_rig_contacts.py; YADE's facets, used before, gave 2 x on the cutting edge, 6 x on its "
             "vertices)",
     "matched": False},
    {"aspect": "rolling friction model",
     "liggghts": "contact.rolling_model: epsd2 (default), an elastic spring k_t R*^2 capped at mu_r R* F_n, "
                 "no dashpot; cdt, a constant torque mu_r R* F_n against the relative spin; R* = r1 r2/(r1+r2) "
                 "(r on a wall), mu_r per type pair (stem-stem 0.24, stem-steel 0.28)",
     "yade": "Mindlin moment law: elastic spring krot (stiffest the time step allows) capped at "
             "eta R_mean F_n, R_mean = (r1+r2)/2 (twice LIGGGHTS's arm for equal spheres; 1.5 r on the rig), "
             "one eta (the stem-stem value) for every contact; eta = 0 means no cap, not no torque",
     "matched": True},
    {"aspect": "container",
     "liggghts": "closed box of primitive Hertz walls (a lost particle would fail the run)",
     "yade": "none (a thrown fragment flies freely)", "matched": False},
    {"aspect": "time integration",
     "liggghts": "nve/sphere velocity Verlet", "yade": "NewtonIntegrator leap-frog (no numerical damping)",
     "matched": False},
)

# Compared features, in report order (features.FEATURE_UNITS has their units).
COMPARED = ("first_peak_force_N", "first_peak_displacement_m", "first_peak_time_s",
            "max_force_N", "max_force_displacement_m", "max_force_time_s",
            "initial_slope_N_m", "work_J", "bonds_broken")
CUT_PEAK = ("cut_peak_force_N", "cut_peak_displacement_m", "cut_peak_time_s")
UNITS = {**FEATURE_UNITS, "cut_peak_force_N": "N", "cut_peak_displacement_m": "m", "cut_peak_time_s": "s"}


def mode_case(case, mode: str):
    """(the case the mode runs, [(field, value, why), ...] the overrides it applied)."""
    if mode == "native":
        return case, []
    for name, rows in (("matched", MATCHED), ("matched-linear", MATCHED_LINEAR)):
        if mode == name:
            return case.with_values({field: value for field, value, _ in rows}), list(rows)
    raise CaseError("mode", f"expected one of {', '.join(MODES)}, got {mode!r}")


def cut_phase_end_m(case) -> float:
    """Blade travel at which the cut phase ends: the blade edge one largest-particle diameter above
    the anvil top (the stem lies on the anvil). From there the last particles are pinched between
    edge and slot, which is stochastic (it occurs in some runs, not others: docs/compare.md, "Which peak")."""
    largest = max(case.get(f"layers.{name}.particle_diameter_m") for name in case.layer_names)
    return case.test.initial_gap_m + case.stem.diameter_m - largest


def cut_peak(table: pd.DataFrame, end_m: float) -> dict:
    """The largest smoothed force of the cut phase (travel <= end_m) and where it occurs: the
    paper's *first peak*, free of the final pinch's spike (which would also raise the prominence
    threshold the whole curve's peak finder uses)."""
    part = table[table["displacement_m"] <= end_m]
    f = features(part) if len(part) > 2 else {}
    return {"cut_peak_force_N": f.get("max_force_N", float("nan")),
            "cut_peak_displacement_m": f.get("max_force_displacement_m", float("nan")),
            "cut_peak_time_s": f.get("max_force_time_s", float("nan"))}


def feature_differences(reference: dict, other: dict, names=COMPARED + CUT_PEAK) -> list[dict]:
    """One row per feature: both values, other - reference, and that relative to |reference| (%)."""
    rows = []
    for name in names:
        a, b = float(reference.get(name, math.nan)), float(other.get(name, math.nan))
        diff = b - a
        rel = 100.0 * diff / abs(a) if a and math.isfinite(a) else math.nan
        rows.append({"feature": name, "unit": UNITS.get(name, ""), SOLVERS[0]: a, SOLVERS[1]: b,
                     "difference": diff, "relative_pct": rel})
    return rows


def curve_rmse(reference: pd.DataFrame, other: pd.DataFrame, end_m: float | None = None) -> dict:
    """Whole-curve RMSE on blade travel (checks.curve_change: same smoothing and grid), in N and
    in % of the reference's largest smoothed force."""
    change = curve_change(reference, other, end_m=end_m)
    return {"rmse_N": change["rms_change_pct"] / 100.0 * change["reference_peak_N"],
            "rmse_pct_of_reference_peak": change["rms_change_pct"], "reference_peak_N": change["reference_peak_N"],
            "other_peak_N": change["other_peak_N"], "end_m": end_m}


def breaks_over_time(events: pd.DataFrame, meta: dict, type_names, times_s) -> pd.DataFrame:
    """Bonds broken by each time in ``times_s`` (physical test time), per bond type.

    ``events``: one row per break with columns ``step`` and ``type`` (0-based bond type index).
    A step maps to physical time as in ``history.from_steps``."""
    per_step = meta["dt_s"] * meta["blade_velocity_m_s"] / meta["test_speed_m_s"]
    t_break = events["step"].to_numpy(float) * per_step if len(events) else np.zeros(0)
    kinds = events["type"].to_numpy(int) if len(events) else np.zeros(0, int)
    times = np.asarray(times_s, float)
    out = {"time_s": times}
    for k, name in enumerate(type_names):
        out[name] = np.searchsorted(np.sort(t_break[kinds == k]), times, side="right")
    out["total"] = np.searchsorted(np.sort(t_break), times, side="right")
    return pd.DataFrame(out)


def cost(store_row: dict, meta: dict) -> dict:
    """Run cost per particle-step from the store's timings (the solver process: set-up included)
    and run.json's particles x steps."""
    particle_steps = float(meta["particles"]) * float(meta["n_steps"])
    out = {"particles": int(meta["particles"]), "steps": int(meta["n_steps"]), "particle_steps": particle_steps}
    for key in ("wall_s", "cpu_s"):
        seconds = store_row.get(key)
        out[key] = seconds
        out[key.replace("_s", "_us_per_particle_step")] = (
            1e6 * seconds / particle_steps if seconds is not None else math.nan)
    return out


def breaks_summary(events: pd.DataFrame, history: pd.DataFrame, type_names) -> dict:
    """Final counts per type and per criterion, and the history's own count (bonds_intact) to
    check the event log against (the history samples the run's last step: ``rig.build_rig``)."""
    intact = history["bonds_intact"].to_numpy()
    return {"by_type": {name: int((events["type"] == k).sum()) for k, name in enumerate(type_names)},
            "by_criterion": {str(c): int(n) for c, n in events["criterion"].value_counts().sort_index().items()},
            "logged": int(len(events)), "from_bonds_intact": int(intact[0] - intact[-1])}


def compare(histories: dict, events: dict, metas: dict, store_rows: dict, case) -> dict:
    """Everything the report says, from both runs' outputs (dicts keyed by solver name)."""
    ref, oth = SOLVERS
    end = cut_phase_end_m(case)
    feats = {s: {**features(histories[s]), **cut_peak(histories[s], end)} for s in SOLVERS}
    span = max(float(h["time_s"].max()) for h in histories.values())
    grid = np.linspace(0.0, span, 41)
    names = case.bond_type_names
    return {
        "cut_phase_end_m": end,
        "features": feats,
        "differences": feature_differences(feats[ref], feats[oth]),
        "rmse": {"whole_curve": curve_rmse(histories[ref], histories[oth]),
                 "cut_phase": curve_rmse(histories[ref], histories[oth], end_m=end)},
        "breaks": {s: breaks_summary(events[s], histories[s], names) for s in SOLVERS},
        "breaks_over_time": {s: breaks_over_time(events[s], metas[s], names, grid) for s in SOLVERS},
        "cost": {s: cost(store_rows[s], metas[s]) for s in SOLVERS},
    }
