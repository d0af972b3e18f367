"""LIGGGHTS on the paper specimen: particle-steps per CPU second with bonds and with plain contacts.

The case's real shear deck (paper-enhanced, a stem of ``--length``, by default the whole 50 mm, at quick
fidelity, the case's time step and blade speed), the stroke cut to ``--steps`` steps: the
blade starts 0.2 mm above the stem and touches it after about 600 steps. "Plain" is the
same deck without the bond fix (``tomatodem deck --plain-contacts``). Costs are CPU seconds
per step (benchlib: start-up subtracted, best of ``--repeat``, decks interleaved).
``--baseline EXE`` runs the same decks with another build of the launcher, side by side.

A third deck, "limp", has every bond at k_n = k_s = 1e-30 N/m3 and no separation breakage
(benchlib.limp_case): the bond fix does all its work, but the stem moves as the plain one
does. Bonded over plain is what bonds cost a user; limp over plain is what the fix itself
costs. The difference is the granular pair style working longer, because real bonds hold
overlapping neighbours in contact that push apart in the plain stem (benchmarks/README.md,
fifth and seventh rounds): the model's Hertz contact, not the fix.

It also prints LIGGGHTS' own timers of the three long runs the figures come from (wall seconds
of the time loop, so the slowdowns they give are near, not equal to, the CPU-time ones):
"other" holds the fixes, the bond fix among them, "pair" the granular pair style.

    .venv/bin/python benchmarks/bench_liggghts_specimen.py [--length 50e-3] [--steps 1500]
        [--repeat 2] [--baseline build/liggghts-old] [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from benchlib import limp_case, load_line, measure_all, segment_case, specimen_of, write_deck

from tomatodem.solvers.liggghts.profile import PROFILE, LiggghtsProfile

TARGET_PARTICLE_STEPS = 2e6  # per CPU second, with bonds (issue 10)
TARGET_SLOWDOWN = 2.0        # bonds on vs plain contacts


def print_split(timers: dict[str, dict[str, float]]) -> None:
    """LIGGGHTS' timers of each deck's long run, and each loop over the plain one as the sum of
    its timers' excesses (the parts of its slowdown)."""
    names = ["pair", "neigh", "other"]
    table = {label: {**{n: t[n] for n in names}, "rest": t["loop"] - sum(t[n] for n in names)}
             for label, t in timers.items()}
    plain = timers["plain"]["loop"]
    print("LIGGGHTS' timers of these runs (wall s of the time loop; other = the fixes, the bond fix among them),")
    print("and each loop's slowdown as the excess of each timer over plain's, in plain loops:")
    print(f"{'':<8} {'loop':>8} " + " ".join(f"{n:>8}" for n in table["plain"]) + "   slowdown")
    for label, t in table.items():
        parts = " ".join(f"{(v - table['plain'][n]) / plain:+.2f} {n}" for n, v in t.items())
        print(f"{label:<8} {timers[label]['loop']:8.2f} " + " ".join(f"{v:8.2f}" for v in t.values())
              + f"   {timers[label]['loop'] / plain:.2f}x = 1 {parts}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--length", type=float, default=50e-3, help="segment length, m (50 mm: the whole paper specimen)")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--baseline", type=Path, help="another liggghts-tomatodem to compare with")
    ap.add_argument("--quick", action="store_true", help="tiny specimen and few steps (smoke test)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.quick:
        args.length, args.steps, args.repeat = 3e-3, 600, 1

    case = segment_case(args.length)
    specimen = specimen_of(case)
    builds = {"current": PROFILE}
    if args.baseline:
        builds["baseline"] = LiggghtsProfile(executable=args.baseline.resolve())
    with tempfile.TemporaryDirectory(prefix="bench-liggghts-") as tmp:
        decks = {}
        for name, profile in builds.items():
            for bonded in (True, False):
                label = f"{name}-{'bonded' if bonded else 'plain'}"
                decks[label] = write_deck(Path(tmp), label, case, specimen, args.steps, bonded=bonded, profile=profile)
        limp = limp_case(case)
        decks["current-limp"] = write_deck(Path(tmp), "current-limp", limp, specimen_of(limp), args.steps)
        measure_all(list(decks.values()), args.repeat)

    bonds = len(specimen.bonds)
    result = {"particles": len(specimen.radii), "bonds": bonds, "steps": decks["current-bonded"].extra_steps,
              "repeat": args.repeat, "load": load_line()}
    for name in builds:
        b, p = decks[f"{name}-bonded"], decks[f"{name}-plain"]
        result[name] = {
            "bonded_us_per_step": 1e6 * b.step_s, "plain_us_per_step": 1e6 * p.step_s,
            "bonded_particle_steps_per_s": b.particle_steps_per_s, "plain_particle_steps_per_s": p.particle_steps_per_s,
            "slowdown": b.step_s / p.step_s, "ns_per_bond_step": 1e9 * (b.step_s - p.step_s) / bonds,
            "timers_bonded_s": b.timers, "timers_plain_s": p.timers,
        }
    print(f"paper-enhanced segment {args.length * 1e3:g} mm: {result['particles']} particles, {bonds} bonds, "
          f"{result['steps']} steps, best of {args.repeat}, CPU time per step; {result['load']}")
    print(f"{'build':<9} {'bonded M p-steps/s':>19} {'plain M p-steps/s':>18} {'slowdown':>9} {'ns/bond-step':>13}")
    for name in builds:
        r = result[name]
        print(f"{name:<9} {r['bonded_particle_steps_per_s'] / 1e6:19.3f} {r['plain_particle_steps_per_s'] / 1e6:18.3f} "
              f"{r['slowdown']:8.2f}x {r['ns_per_bond_step']:13.1f}")
    if args.baseline:
        speedup = result["baseline"]["bonded_us_per_step"] / result["current"]["bonded_us_per_step"]
        print(f"bonded step: {speedup:.2f}x faster than the baseline")
    limp = decks["current-limp"]
    r = result["current"]
    r.update({"limp_us_per_step": 1e6 * limp.step_s, "limp_slowdown": limp.step_s / decks["current-plain"].step_s,
              "timers_limp_s": limp.timers})
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"limp bonds (the fix's work, the plain stem's motion): {limp.particle_steps_per_s / 1e6:.3f} M p-steps/s, "
          f"{r['limp_slowdown']:.2f}x plain: the bond fix's own cost; bonded over limp "
          f"{r['bonded_us_per_step'] / r['limp_us_per_step']:.2f}x: the contacts the bonds hold")
    print_split({"bonded": r["timers_bonded_s"], "limp": r["timers_limp_s"], "plain": r["timers_plain_s"]})
    print(f"targets: >= {TARGET_PARTICLE_STEPS / 1e6:g} M particle-steps/s with bonds: "
          f"{'met' if r['bonded_particle_steps_per_s'] >= TARGET_PARTICLE_STEPS else 'NOT met'}; "
          f"slowdown <= {TARGET_SLOWDOWN:g}x: {'met' if r['slowdown'] <= TARGET_SLOWDOWN else 'NOT met'} "
          f"({r['slowdown']:.2f}x; the fix's own, limp: {r['limp_slowdown']:.2f}x)")


if __name__ == "__main__":
    main()
