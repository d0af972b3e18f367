"""The contact laws of both real solvers on two spheres pressed while they are sheared (no bond).

Sphere 1 is held, sphere 2 driven at constant velocity from first touch: approach v_n along the
centre line and v_t across it, so the overlap delta and the tangential displacement s grow together.
Hertz-Mindlin's k_t = 8 G* sqrt(R* delta) then separates the two update rules: LIGGGHTS's total form
(k_t(delta) s) against YADE's incremental one (the integral of k_t(delta) ds, 2/3 of it here). The
linear law (contact.law = "linear") has a constant k_s, so both forms are one force, and its k_n, k_s
are YADE's FrictPhys rule, which LIGGGHTS gets from tomatodem.contact_law per type pair. The spheres
are of unequal radius (two atom types in LIGGGHTS) so that the harmonic rule is exercised.
"""

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tomatodem.contact_law import stiffness
from tomatodem.contact_law import youngs_modulus
from tomatodem.solvers.render import num

pytestmark = pytest.mark.solver

LIGGGHTS = Path(__file__).resolve().parent.parent / "build" / "liggghts-tomatodem"
YADE_PYTHON = "/usr/bin/python3.11"
G, NU, RHO = 3.4e7, 0.34, 960.5            # the paper's stem tissue
E = youngs_modulus(G, NU)
R1, R2 = 1.875e-4, 2.5e-4                  # xylem and pith particles
MU = 0.9                                   # high enough that the contact sticks throughout
VN, VT = 2e-3, 6e-4                        # m/s: F_t / F_n stays near 0.4 (Hertz, total form)
DT, STEPS, EVERY = 1e-6, 2000, 100         # delta reaches 4 um, 2 % of R1


def liggghts_deck(law: str) -> str:
    if law == "linear":
        kn, ks = stiffness(E, NU, R1, E, NU, R2)
        pair = "gran model hooke/stiffness tangential history"
        extra = "".join(f"fix {name} all property/global {key} peratomtypepair 2 {num(v)} {num(v)} {num(v)} {num(v)}\n"
                        for name, key, v in (("m5", "kn", kn), ("m6", "kt", ks), ("m7", "gamman", 0.0),
                                             ("m8", "gammat", 0.0)))
    else:
        pair, extra = "gran model hertz tangential history", ""
    return f"""units si
atom_style sphere
atom_modify map array
boundary f f f
newton off
communicate single vel yes
region domain block -0.002 0.002 -0.002 0.002 -0.002 0.002 units box
create_box 2 domain
create_atoms 1 single 0 0 0 units box
create_atoms 2 single {num(R1 + R2)} 0 0 units box
set atom 1 diameter {num(2 * R1)} density {num(RHO)}
set atom 2 diameter {num(2 * R2)} density {num(RHO)}
group p2 id 2
neighbor {num(R1)} bin
neigh_modify delay 0
pair_style {pair}
pair_coeff * *
fix m1 all property/global youngsModulus peratomtype {num(E)} {num(E)}
fix m2 all property/global poissonsRatio peratomtype {num(NU)} {num(NU)}
fix m3 all property/global coefficientRestitution peratomtypepair 2 1 1 1 1
fix m4 all property/global coefficientFriction peratomtypepair 2 {num(MU)} {num(MU)} {num(MU)} {num(MU)}
{extra}fix drive p2 move linear {num(-VN)} {num(VT)} 0
timestep {num(DT)}
dump d all custom {EVERY} dump.txt id fx fy
dump_modify d sort id format "%d %.17g %.17g"
run {STEPS}
"""


def yade_script(law: str) -> str:
    if law == "linear":
        ip2, law2 = "Ip2_FrictMat_FrictMat_FrictPhys()", "Law2_ScGeom_FrictPhys_CundallStrack()"
    else:
        ip2 = "Ip2_FrictMat_FrictMat_MindlinPhys(en=MatchMaker(matches=((m, m, 1.0),)))"
        law2 = "Law2_ScGeom_MindlinPhys_Mindlin()"
    return f"""import sys
sys.path.insert(0, "/usr/lib/x86_64-linux-gnu/yade-double/py")
import numpy as np
from yade import *
from yade import utils
from yade.minieigenHP import Vector3
m = O.materials.append(FrictMat(young={num(E)}, poisson={num(NU)}, density={num(RHO)}, frictionAngle={num(math.atan(MU))}))
O.bodies.append([utils.sphere((0, 0, 0), {num(R1)}, material=m), utils.sphere(({num(R1 + R2)}, 0, 0), {num(R2)}, material=m)])
for b in O.bodies:
    b.dynamic = False
O.bodies[1].state.vel = Vector3({num(-VN)}, {num(VT)}, 0)
out = []
def record():
    if O.iter % {EVERY} == 0:
        f = O.forces.f(1)
        out.append((O.iter, f[0], f[1]))
O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb()]),
             InteractionLoop([Ig2_Sphere_Sphere_ScGeom6D(avoidGranularRatcheting=False)], [{ip2}], [{law2}]),
             PyRunner(command="record()", iterPeriod=1, initRun=True),
             NewtonIntegrator(damping=0.0, gravity=Vector3(0, 0, 0))]
O.dt = {num(DT)}
O.run({STEPS + 1}, True)
np.savetxt("forces.txt", np.array(out), fmt="%.17g")
"""


def contact_frame(steps):
    """(normal, tangential) force components on sphere 2 from (step, f_x, f_y) rows: sphere 2's position
    is prescribed, so the centre line is known at every step."""
    def project(rows):
        t = rows[:, 0] * DT
        x, y = R1 + R2 - VN * t, VT * t
        length = np.hypot(x, y)
        n = np.stack([x / length, y / length], axis=1)
        f = rows[:, 1:3]
        return np.sum(f * n, axis=1), np.sum(f * np.stack([-n[:, 1], n[:, 0]], axis=1), axis=1), R1 + R2 - length
    return project(steps)


@pytest.fixture(scope="module", params=["hertz", "linear"])
def forces(request, tmp_path_factory):
    law = request.param
    folder = tmp_path_factory.mktemp(law)
    (folder / "in.lmp").write_text(liggghts_deck(law))
    subprocess.run([str(LIGGGHTS), "-in", "in.lmp", "-log", "log.lammps", "-screen", "none"], cwd=folder, check=True)
    rows = []
    for block in (folder / "dump.txt").read_text().split("ITEM: TIMESTEP\n")[1:]:
        lines = block.strip().split("\n")
        (atom2,) = [line.split() for line in lines[8:] if line.split()[0] == "2"]
        rows.append((int(lines[0]), float(atom2[1]), float(atom2[2])))
    (folder / "script.py").write_text(yade_script(law))
    subprocess.run([YADE_PYTHON, "script.py"], cwd=folder, check=True, capture_output=True)
    yade = np.loadtxt(folder / "forces.txt")
    lig = np.array(rows)
    common = np.intersect1d(lig[:, 0], yade[:, 0])
    common = common[common > 0]
    pick = (lambda a: a[np.isin(a[:, 0], common)])
    return law, common * DT, contact_frame(pick(lig)), contact_frame(pick(yade))


def test_normal_forces_agree_and_the_tangential_update_decides_the_rest(forces):
    law, t, (fn_l, ft_l, delta), (fn_y, ft_y, _) = forces
    # Sphere 2 is pushed away from sphere 1 (+n) and dragged against its motion (-t) in both solvers.
    # Measured: the normal forces equal to 2e-11 under both laws.
    assert np.allclose(fn_y, fn_l, rtol=1e-8) and np.all(fn_l > 0)
    s = VT * t
    if law == "hertz":
        g_star = G / (2.0 * (2.0 - NU))   # 1 / ((2 - nu_a) / G_a + (2 - nu_b) / G_b)
        r_star = R1 * R2 / (R1 + R2)
        total = 8.0 * g_star * np.sqrt(r_star * delta) * s
        # Measured: LIGGGHTS 0.02-0.46 % above the total form, YADE 0.29-0.75 % above two thirds of it,
        # YADE / LIGGGHTS 0.6675-0.6715 over the samples.
        assert np.allclose(-ft_l, total, rtol=0.01)
        assert np.allclose(-ft_y, 2.0 / 3.0 * total, rtol=0.01)
        assert np.allclose(ft_y / ft_l, 2.0 / 3.0, rtol=0.01)
    else:
        _, ks = stiffness(E, NU, R1, E, NU, R2)
        # Measured: both 0.02-0.46 % above k_s s, and equal to each other to 1e-9.
        assert np.allclose(-ft_l, ks * s, rtol=0.01)
        assert np.allclose(ft_y, ft_l, rtol=1e-6)
