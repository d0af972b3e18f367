"""A sphere pressed onto YADE's blade gets one Hertz contact wherever it touches.

The YADE deck used to draw the rig as facets, and Ig2_Facet_Sphere_ScGeom makes one interaction
per facet: a sphere on the blade's cutting edge (shared by two bevel facets) got two full contacts,
on a vertex of that edge six, over an internal diagonal of a face two (measured on YADE 2023.02a:
2.000, 6.000 and 2.000 times the force below). The deck now makes each convex piece of the rig one
polyhedron (templates/yade/rig.py.j2), so wherever the sphere touches it must feel one contact,
4/3 E* sqrt(R*) delta^1.5, with the Hertz radius the RigRadius pass gives it: R* = 2r/3 (a facet's
stand-in radius 2 r, YADE's default) or R* = r (1e8 r, fidelity.yade_facet_hertzian, LIGGGHTS's
plane).
"""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest

from tomatodem.contact_law import FACET_RADIUS_FACTOR
from tomatodem.rig import blade_profile, blade_triangles, convex_pieces
from tomatodem.solvers.render import render
from tomatodem.solvers.yade.template import rig_corners

pytestmark = pytest.mark.solver

RADIUS = 2.5e-4
OVERLAP = 2e-6
YOUNG, POISSON = 1e8, 0.3
BLADE = blade_triangles(blade_profile(1e-3, 30.0, 0.0, 4e-3), 12e-3, 0.0)

SCENE = """
mat = O.materials.append(FrictMat(young=%(young)r, poisson=%(poisson)r, density=1000.0, frictionAngle=0.5))
blade = rig_pieces("blade.npy", mat)
sphere = O.bodies.append(utils.sphere(%(centre)r, %(radius)r, material=mat, fixed=True))
rig_radius = RigRadius(blade, factor=%(factor)r)
O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Polyhedra_Aabb()]),
             PyRunner(command="rig_radius.apply()", iterPeriod=1, initRun=True),
             interaction_loop(Ip2_FrictMat_FrictMat_MindlinPhys(), Law2_ScGeom_MindlinPhys_Mindlin(includeMoment=True)),
             NewtonIntegrator(damping=0.0)]
O.dt = 1e-8
O.run(3, True)
touching = [i for i in O.interactions if i.isReal and i.geom.penetrationDepth > 0.0]
print(json.dumps({"force": list(O.forces.f(sphere)), "contacts": len(touching)}))
"""


def press(centre, normal, hertzian, tmp_path):
    centre = np.asarray(centre, float) + (RADIUS - OVERLAP) * np.asarray(normal, float)
    np.save(tmp_path / "blade.npy", rig_corners(BLADE), allow_pickle=False)
    script = (render("yade/prelude.py.j2") + "import json\n" + render("yade/rig.py.j2")
              + SCENE % {"young": YOUNG, "poisson": POISSON, "centre": tuple(centre.tolist()), "radius": RADIUS,
                         "factor": FACET_RADIUS_FACTOR[hertzian]})
    (tmp_path / "script.py").write_text(script)
    proc = subprocess.run(["/usr/bin/python3.11", "-I", "script.py"], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    return np.array(result["force"]), result["contacts"]


def hertz(hertzian):
    e_star = YOUNG / (2 * (1 - POISSON ** 2))
    r_star = RADIUS * FACET_RADIUS_FACTOR[hertzian] / (1 + FACET_RADIUS_FACTOR[hertzian])
    return 4 / 3 * e_star * math.sqrt(r_star) * OVERLAP ** 1.5


def left_bevel():
    """A triangle of the blade's left bevel face and its outward normal."""
    tri = BLADE[(BLADE[:, :, 0] <= 0.0).all(axis=1) & (BLADE[:, :, 2] < 2e-3).all(axis=1)]
    a, b, c = tri[0]
    n = np.cross(b - a, c - a)
    return tri, n / np.linalg.norm(n) * (1 if n[0] < 0 else -1)


def internal_diagonal_midpoint():
    tri, _ = left_bevel()
    # The diagonal of the face's quad at y in (-2, 0) mm: its midpoint lies on both triangles.
    quad = tri[(tri[:, :, 1] >= -2e-3 - 1e-12).all(axis=1) & (tri[:, :, 1] <= 1e-12).all(axis=1)]
    shared = [v for v in map(tuple, quad[0]) if any(np.allclose(v, w) for w in quad[1])]
    assert len(quad) == 2 and len(shared) == 2
    return np.mean(shared, axis=0)


PLACES = {
    "cutting edge": (lambda: (0.0, -1e-3, 0.0), lambda: (0.0, 0.0, -1.0)),  # two bevel facets met here
    "edge vertex": (lambda: (0.0, 0.0, 0.0), lambda: (0.0, 0.0, -1.0)),     # six
    "internal diagonal": (internal_diagonal_midpoint, lambda: left_bevel()[1]),  # two
    "inside a face": (lambda: left_bevel()[0][0].mean(axis=0), lambda: left_bevel()[1]),  # one
}


@pytest.mark.parametrize("hertzian", [False, True])
@pytest.mark.parametrize("where", list(PLACES))
def test_sphere_on_the_blade_gets_one_hertz_contact(where, hertzian, tmp_path):
    centre, normal = (f() for f in PLACES[where])
    force, contacts = press(centre, normal, hertzian, tmp_path)
    assert contacts == 1
    assert np.linalg.norm(force) == pytest.approx(hertz(hertzian), rel=1e-6)
    assert force / np.linalg.norm(force) == pytest.approx(np.asarray(normal), abs=1e-9)


def test_the_rig_pieces_are_the_convex_solids_of_its_surfaces():
    (blade,) = convex_pieces(BLADE)
    # Every triangle vertex lies on the hull, and the hull's corners are the profile's, extruded.
    assert len(blade) == 2 * len(blade_profile(1e-3, 30.0, 0.0, 4e-3))
    assert {tuple(v) for v in np.round(blade / 1e-9)} <= {tuple(v) for v in np.round(BLADE.reshape(-1, 3) / 1e-9)}
    # A surface that bounds no convex solid is refused rather than closed over.
    dent = BLADE.copy()
    dent[(dent[:, :, 0] == -5e-4) & (dent[:, :, 1] == 0.0)] += (2e-4, 0.0, 0.0)  # pushed into a flank
    with pytest.raises(ValueError, match="not convex"):
        convex_pieces(dent)
