"""What LIGGGHTS's mesh wall gives a sphere pressed onto the rig's blade (a characterisation).

The counterpart of tests/test_yade_rig_contacts.py, where YADE's polyhedra give one Hertz contact
wherever the sphere touches. LIGGGHTS's surface mesh marks a shared edge active for one of its two
triangles and tests every triangle the sphere reaches, so a sphere over the face of the triangle that
does *not* own the cutting edge, near that edge, also gets the edge's contact from the other face's
triangle: two contacts where the solid has one. Measured on Debian's LIGGGHTS 3.8.0 (one step of a
sphere held 2 um into the blade): 1 x Hertz on the cutting edge, over an internal diagonal and over
one bevel face near the edge, 1.85 x over the other bevel face 10 um from the edge, 2 x on a vertex of
the cutting edge. If this test fails, LIGGGHTS counts blade contacts differently and docs/compare.md's
account of what matched mode leaves apart must be measured again.
"""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest

from tomatodem.rig import blade_profile, blade_triangles, write_stl
from tomatodem.solvers.liggghts.profile import PROFILE

pytestmark = pytest.mark.solver

RADIUS, OVERLAP = 2.5e-4, 2e-6
YOUNG, POISSON = 1e8, 0.3
BLADE = blade_triangles(blade_profile(1e-3, 30.0, 0.0, 4e-3), 12e-3, 0.0)
HALF_ANGLE = math.radians(15.0)

DECK = """units si
atom_style sphere
atom_modify map array
boundary f f f
newton off
processors 1 1 1
hard_particles yes
communicate single vel yes
read_data sphere.data
neighbor 1e-4 bin
neigh_modify delay 0 every 1 check yes
fix m1 all property/global youngsModulus peratomtype {young!r}
fix m2 all property/global poissonsRatio peratomtype {poisson!r}
fix m3 all property/global coefficientRestitution peratomtypepair 1 1.0
fix m4 all property/global coefficientFriction peratomtypepair 1 0.5
pair_style gran model hertz tangential history
pair_coeff * *
timestep 1e-8
fix blade all mesh/surface/stress file blade.stl type 1 stress on
fix walls all wall/gran model hertz tangential history mesh n_meshes 1 meshes blade
variable fx equal fx[1]
variable fy equal fy[1]
variable fz equal fz[1]
run 1
print "FORCE ${{fx}} ${{fy}} ${{fz}}"
"""

DATA = """LIGGGHTS data

1 atoms
1 atom types

-0.01 0.01 xlo xhi
-0.01 0.01 ylo yhi
-0.01 0.01 zlo zhi

Atoms

1 1 {diameter!r} 1000.0 {x!r} {y!r} {z!r}
"""


def press(point, normal, tmp_path):
    centre = np.asarray(point, float) + (RADIUS - OVERLAP) * np.asarray(normal, float)
    write_stl(tmp_path / "blade.stl", BLADE, "blade")
    (tmp_path / "sphere.data").write_text(DATA.format(diameter=2 * RADIUS, x=float(centre[0]), y=float(centre[1]),
                                                      z=float(centre[2])))
    (tmp_path / "deck.lmp").write_text(DECK.format(young=YOUNG, poisson=POISSON))
    proc = subprocess.run([str(PROFILE.executable), "-in", "deck.lmp", "-log", "none"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr
    (line,) = [ln for ln in proc.stdout.splitlines() if ln.startswith("FORCE")]
    return np.array([float(v) for v in line.split()[1:]])


def hertz():
    return 4 / 3 * YOUNG / (2 * (1 - POISSON ** 2)) * math.sqrt(RADIUS) * OVERLAP ** 1.5


def bevel_normal(side):
    """Outward normal of the bevel face on the side x < 0 (side -1) or x > 0 (side +1)."""
    return np.array([side * math.cos(HALF_ANGLE), 0.0, -math.sin(HALF_ANGLE)])


def near_edge(side, distance=1e-5):
    """A point on a bevel face ``distance`` from the cutting edge (at y = -1 mm, between vertices)."""
    up = np.array([side * math.sin(HALF_ANGLE), 0.0, math.cos(HALF_ANGLE)])
    return np.array([0.0, -1e-3, 0.0]) + distance * up


def test_a_sphere_on_the_cutting_edge_or_inside_a_face_gets_one_contact(tmp_path):
    down = np.array([0.0, 0.0, -1.0])
    for point, normal in (((0.0, -1e-3, 0.0), down), (near_edge(+1), bevel_normal(+1)),
                          (near_edge(-1, 5e-4), bevel_normal(-1))):
        force = press(point, normal, tmp_path)
        assert np.linalg.norm(force) == pytest.approx(hertz(), rel=1e-3)
        assert force / np.linalg.norm(force) == pytest.approx(normal, abs=1e-6)


def test_near_the_edge_of_the_other_bevel_face_the_edge_contact_is_added(tmp_path):
    # The sphere's nearest point is on the face at x < 0; its distance to the edge line is
    # sqrt((r - delta)^2 + (10 um)^2), and that second overlap's Hertz force adds (0.85 x).
    force = press(near_edge(-1), bevel_normal(-1), tmp_path)
    d = RADIUS - math.hypot(RADIUS - OVERLAP, 1e-5)
    second = (d / OVERLAP) ** 1.5
    assert np.linalg.norm(force) / hertz() == pytest.approx(math.sqrt(1 + second ** 2 + 2 * second * math.cos(
        math.atan2(1e-5, RADIUS - OVERLAP))), rel=2e-3)


def test_a_vertex_of_the_cutting_edge_gives_two_contacts(tmp_path):
    force = press((0.0, 0.0, 0.0), (0.0, 0.0, -1.0), tmp_path)
    assert np.linalg.norm(force) / hertz() == pytest.approx(2.0, rel=1e-3)
