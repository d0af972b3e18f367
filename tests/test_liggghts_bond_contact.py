"""`fix tomatodem/bond ... contact off`: an intact bonded pair interacts through its bond only,
and through the pair style's Hertz contact once the bond breaks (matched mode, docs/compare.md).

Particle 1 is held at the origin; particles 2 (+x) and 3 (+z) overlap it by DELTA0 and are moved
rigidly along +y. 1-2 is bonded and breaks in shear after ~TAU_MAX / KS of travel; 1-3 is an
ordinary frictional contact. With contact off the fix deletes 1-2 from the pair style's neighbour
list after every build. Particle 1's list holds 2 before 3 (measured: binned z-major), so 3's
entry and its tangential history move down a place in the parallel history list; the small skin
makes the lists rebuild four times while the bond holds, so that history is saved and restored
through the compacted list. The force on particle 3 (which touches particle 1 only) must then be
the same as with contact on (measured: copying the history wrongly fails that test).
"""

import math

import numpy as np
import pytest

from tomatodem.errors import SolverError
from tomatodem.solvers.liggghts.bondfile import write_bond_file
from tomatodem.solvers.liggghts.profile import DECK, PROFILE
from tomatodem.solvers.liggghts.twobody import _DUMP_COLUMNS, read_dump

pytestmark = pytest.mark.solver

RADIUS = 5e-4
DELTA0 = 1e-5                      # initial overlap of both pairs (2 % of the radius)
YOUNGS, POISSON, FRICTION = 1e7, 0.3, 0.5
KN = KS = 1e9                      # bond stiffness per unit area (N/m3)
BOND_RADIUS = 0.5 * RADIUS
TAU_MAX = 2e4                      # shear break after ~TAU_MAX / KS = 20 um of travel
SPEED, DT, STEPS, EVERY = 0.01, 1e-7, 30000, 100

DECK_TEXT = """units si
atom_style sphere
atom_modify map array
boundary f f f
newton off
communicate single vel yes
region domain block -0.005 0.005 -0.005 0.005 -0.005 0.005 units box
create_box 1 domain
create_atoms 1 single 0 0 0 units box
create_atoms 1 single {d} 0 0 units box
create_atoms 1 single 0 0 {d} units box
set atom * diameter {diameter} density 1000
group moving id 2 3
neighbor {skin} bin
neigh_modify delay 0
pair_style gran model hertz tangential history
pair_coeff * *
fix m1 all property/global youngsModulus peratomtype {youngs}
fix m2 all property/global poissonsRatio peratomtype {poisson}
fix m3 all property/global coefficientRestitution peratomtypepair 1 1.0
fix m4 all property/global coefficientFriction peratomtypepair 1 {friction}
fix bonds all tomatodem/bond file bonds.txt criterion force{contact} breaklog breaks.csv
fix drive moving move linear 0 {speed} 0
timestep {dt}
dump particles all custom {every} particles.dump {columns}
dump_modify particles sort id format "%d{formats}"
run {steps}
"""


def run(folder, contact: str):
    folder.mkdir()
    write_bond_file(folder / "bonds.txt", [1], [2], [1], [KN], [KS], [1e12], [TAU_MAX], [BOND_RADIUS])
    (folder / DECK).write_text(DECK_TEXT.format(
        d=2 * RADIUS - DELTA0, diameter=2 * RADIUS, skin=0.02 * RADIUS,
        youngs=YOUNGS, poisson=POISSON, friction=FRICTION, contact=contact, speed=SPEED, dt=DT,
        every=EVERY, steps=STEPS, columns=" ".join(_DUMP_COLUMNS), formats=" %.17g" * (len(_DUMP_COLUMNS) - 1)))
    PROFILE.run(folder, timeout_s=120)
    steps, table = read_dump(folder / "particles.dump")
    breaks = np.genfromtxt(folder / "breaks.csv", delimiter=",", names=True, dtype=None, encoding=None)
    return steps, table, np.atleast_1d(breaks)


def hertz_N(overlap):
    """LIGGGHTS's hertz normal force of two equal spheres: 4/3 E* sqrt(R* delta) delta."""
    e_star = YOUNGS / (2 * (1 - POISSON**2))
    return 4.0 / 3.0 * e_star * math.sqrt(0.5 * RADIUS * overlap) * overlap


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("bond-contact")
    return {"on": run(root / "default", ""), "off": run(root / "off", " contact off")}


def normal_force(table, sample, atom=1):
    """Force on particle `atom` (0-based) along the unit vector from particle 1 to it."""
    col = {c: k for k, c in enumerate(_DUMP_COLUMNS)}
    d = table[sample, atom, col["x"]:col["x"] + 3] - table[sample, 0, col["x"]:col["x"] + 3]
    return float(table[sample, atom, col["fx"]:col["fx"] + 3] @ d / np.linalg.norm(d)), float(np.linalg.norm(d))


def test_with_contact_off_an_intact_bonded_pair_feels_no_contact(runs):
    # At step 0 the bond is unstressed, so all that pushes particle 2 is contact.
    _, on, _ = runs["on"]
    _, off, _ = runs["off"]
    assert normal_force(on, 0)[0] == pytest.approx(hertz_N(DELTA0), rel=1e-9)
    col = {c: k for k, c in enumerate(_DUMP_COLUMNS)}
    assert np.all(off[0, 1, col["fx"]:col["fx"] + 3] == 0.0)


def test_after_the_break_the_hertz_contact_returns(runs):
    steps, table, breaks = runs["off"]
    assert len(breaks) == 1 and str(breaks["criterion"][0]) == "tau"
    broke = int(breaks["step"][0])
    # Measured: the bond breaks at step ~20,000 (20 um of travel), as TAU_MAX / KS says.
    assert 0.9 * TAU_MAX / KS < broke * DT * SPEED < 1.1 * TAU_MAX / KS
    before = np.flatnonzero(steps < broke)[-1]
    after = np.flatnonzero(steps > broke)[0]
    # Before: the bond alone, whose normal spring k_n A holds the stretch the sliding makes
    # (about 0.01 of the contact force that would act besides it).
    f_n, distance = normal_force(table, before)
    assert f_n == pytest.approx(-KN * math.pi * BOND_RADIUS**2 * (distance - (2 * RADIUS - DELTA0)), rel=1e-2)
    # After: a fresh Hertz contact at the overlap of that moment (no damping at e = 1).
    f_n, distance = normal_force(table, after)
    assert f_n == pytest.approx(hertz_N(2 * RADIUS - distance), rel=1e-9)


def test_an_unbonded_contact_keeps_its_history_when_the_bonded_pair_is_excluded(runs):
    _, on, _ = runs["on"]
    _, off, _ = runs["off"]
    col = {c: k for k, c in enumerate(_DUMP_COLUMNS)}
    force_3 = slice(col["fx"], col["fx"] + 3)
    # Particle 3 touches particle 1 only: its force, tangential history included, is the same
    # whether or not 1-2 was taken out of the list before it.
    assert np.abs(on[:, 2, force_3]).max() > 0
    np.testing.assert_array_equal(on[:, 2, force_3], off[:, 2, force_3])
    # The tangential part did build up (so the history was carried, not reset).
    assert np.abs(off[-1, 2, col["fy"]]) > 0.1 * hertz_N(DELTA0) * FRICTION


def test_a_bad_contact_value_is_refused_naming_the_keyword(tmp_path):
    with pytest.raises(SolverError, match="contact must be on or off"):
        run(tmp_path / "bad", " contact maybe")
