"""YADE throughput: the tomatodem shear script against stock YADE CohFrict on one packing.

Both run the same small specimen, time step, step count, blade and anvil polyhedra on one
thread; each prints its own O.run wall time (setup excluded). "Stock" is YADE's usual
bonded-particle setup: CohFrictMat for the stem (FrictMat springs on the rig), bonds found by YADE's own detection with
setCohesionNow, the CohesionMoment law for every contact, no Python during the run.
The tomatodem script adds the exact bond list, Hertz-Mindlin for unbonded contacts and
the Python bond pass every fidelity.yade_check_interval steps (stress criterion, contact of
touching bonds, parting) and the rig's Hertz-radius pass every step (templates/yade/rig.py.j2).

    .venv/bin/python benchmarks/bench_yade.py [--length 3e-3] [--steps 6000] [--check-every 10 50] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import re
import tempfile
from pathlib import Path

from tomatodem.case import load_case
from tomatodem.contact_law import youngs_modulus
from tomatodem.solvers.render import num, render
from tomatodem.solvers.yade import PROFILE, TEMPLATE
from tomatodem.specimen import build_specimen
from tomatodem.timestep import time_step

TIMING = re.compile(r"tomatodem: (\d+) steps of (\d+) particles in ([0-9.e+-]+) s"
                    r"(?: \(bond pass ([0-9.e+-]+) s, rig radius pass ([0-9.e+-]+) s\))?")

# The rig is the tomatodem deck's own convex polyhedra (templates/yade/rig.py.j2, stock YADE bodies)
# without its RigRadius pass, so both scripts meet the same blade and anvil.
STOCK_HEAD = """\
import sys, time
sys.path.insert(0, "/usr/lib/x86_64-linux-gnu/yade-double/py")
import numpy as np
from yade import *
from yade import utils
from yade.minieigenHP import Vector3
"""

STOCK = """\
p = np.load("particles.npy")
# Cohesion far above any load for the first step, when gap bonds still carry YADE's initial tension.
stem = O.materials.append(CohFrictMat(young={young}, poisson={poisson}, density={density}, frictionAngle=0.5,
                                      normalCohesion=1e30, shearCohesion=1e30, isCohesive=True, momentRotationLaw=True))
# Steel is a FrictMat: Ig2_Sphere_Polyhedra_ScGeom makes a plain ScGeom, which the CohesionMoment
# law cannot take, so the rig's contacts are YADE's stock frictional springs.
steel = O.materials.append(FrictMat(young=2e11, poisson=0.3, density=7850, frictionAngle=0.5))
O.bodies.append([utils.sphere((float(a["x"]), float(a["y"]), float(a["z"])), float(a["r"]), material=stem) for a in p])
rig_pieces("blade.npy", steel, velocity=Vector3(0, 0, -{velocity}))
rig_pieces("anvil.npy", steel)
bo1 = Bo1_Sphere_Aabb(aabbEnlargeFactor={factor})
ig2 = Ig2_Sphere_Sphere_ScGeom6D(interactionDetectionFactor={factor})
O.engines = [ForceResetter(), InsertionSortCollider([bo1, Bo1_Polyhedra_Aabb()]),
             InteractionLoop([ig2, Ig2_Sphere_Polyhedra_ScGeom()],
                             [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(setCohesionNow=True), Ip2_FrictMat_FrictMat_FrictPhys()],
                             [Law2_ScGeom6D_CohFrictPhys_CohesionMoment(useIncrementalForm=True),
                              Law2_ScGeom_FrictPhys_CundallStrack()]),
             NewtonIntegrator(damping=0.0, gravity=Vector3(0, 0, -9.81))]
O.dt = 1e-30  # the first step only makes the bonds; nothing may move yet
O.step()
O.dt = {dt}
# The usual idiom: bonds are made on the first step, then detection returns to contact;
# the paper's per-bond springs and limits are set once (docs/bond-model.md), so both scripts
# integrate the same stiffness and the same motion.
bo1.aabbEnlargeFactor = ig2.interactionDetectionFactor = 1.0
table = np.load("bonds.npy")
row = {{(int(t["a"]), int(t["b"])): t for t in table}}
typical = table[len(table) // 2]
bonds = 0
for i in O.interactions:
    if i.isReal and isinstance(i.phys, CohFrictPhys) and not i.phys.cohesionBroken:
        t = row.get((min(i.id1, i.id2), max(i.id1, i.id2)), typical)
        i.phys.kn, i.phys.ks = float(t["kn_N_m"]), float(t["ks_N_m"])
        i.phys.kr, i.phys.ktw = float(t["kr_N_m_rad"]), float(t["ktw_N_m_rad"])
        i.phys.normalAdhesion, i.phys.shearAdhesion = float(t["fn_max_N"]), float(t["fs_max_N"])
        i.phys.unp = i.geom.penetrationDepth
        i.phys.maxRollPl = i.phys.maxTwistPl = -1.0
        bonds += 1
started = time.perf_counter()
O.run({steps}, True)
print("tomatodem: %d steps of %d particles in %.6f s" % ({steps}, len(p), time.perf_counter() - started))
print("stock bonds", bonds)
"""


def timed(folder: Path) -> tuple[int, int, float, float, float]:
    found = TIMING.search((folder / "yade.log").read_text())
    return int(found[1]), int(found[2]), float(found[3]), float(found[4] or 0.0), float(found[5] or 0.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--length", type=float, default=3e-3, help="specimen length, m")
    ap.add_argument("--steps", type=int, default=6000)
    ap.add_argument("--check-every", type=int, nargs="+", default=[10, 50])
    ap.add_argument("--repeat", type=int, default=3, help="runs of each script; the fastest counts")
    args = ap.parse_args()

    case = load_case("paper-enhanced")
    specimen = build_specimen(case, args.length)
    # The case's time step and blade; the stroke cut to the benchmark's number of steps.
    dt = time_step(case, specimen)["dt_s"]
    stroke = args.steps * dt * case.test.speed_m_s * case.fidelity.speedup
    case = case.with_values({"test.stroke_m": stroke})
    results = {}
    with tempfile.TemporaryDirectory(prefix="bench-yade-") as tmp:
        base = Path(tmp)
        folders = {}
        for k in args.check_every:
            folder = base / f"tomatodem-{k}"
            TEMPLATE.write(case.with_values({"fidelity.yade_check_interval": k}), specimen, folder)
            folders[f"tomatodem K={k}"] = folder
        meta = json.loads((folder / "run.json").read_text())
        stock = base / "stock"
        stock.mkdir()
        for name in ("particles.npy", "bonds.npy", "blade.npy", "anvil.npy"):
            (stock / name).write_bytes((folder / name).read_bytes())
        e = youngs_modulus(case.material.shear_modulus_Pa, case.material.poisson_ratio)
        (stock / "script.py").write_text(STOCK_HEAD + render("yade/rig.py.j2") + STOCK.format(
            young=num(e), poisson=num(case.material.poisson_ratio), density=num(case.material.density_kg_m3),
            velocity=num(meta["blade_velocity_m_s"]), factor=num(case.bonds.contact_radius_factor),
            dt=num(meta["dt_s"]), steps=num(meta["n_steps"] + 1)))
        folders["stock CohFrict"] = stock
        # Round-robin repeats, fastest of each: other load on the machine only slows runs down.
        for _ in range(args.repeat):
            for name, folder in folders.items():
                PROFILE.run(folder)
                timing = timed(folder)
                if name not in results or timing[2] < results[name][2]:
                    results[name] = timing
        stock_bonds = re.search(r"stock bonds (\d+)", (stock / "yade.log").read_text())[1]

    print(f"specimen: {len(specimen.radii)} particles, {len(specimen.bonds)} bonds "
          f"(stock detection: {stock_bonds}); {meta['n_steps'] + 1} steps of {meta['dt_s']:.3g} s, 1 thread")
    ref = results["stock CohFrict"]
    ref_rate = ref[0] * ref[1] / ref[2]
    print(f"{'run':<16} {'wall s':>8} {'particle-steps/s':>17} {'cost vs stock':>14} {'bond pass':>10} {'rig pass':>9}")
    for name, (steps, particles, seconds, bond_pass, rig_pass) in results.items():
        rate = steps * particles / seconds
        print(f"{name:<16} {seconds:8.2f} {rate:17.4g} {ref_rate / rate - 1:+13.1%} {bond_pass / seconds:10.1%}"
              f" {rig_pass / seconds:9.1%}")


if __name__ == "__main__":
    main()
