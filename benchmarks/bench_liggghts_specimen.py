"""LIGGGHTS on the paper specimen: particle-steps per CPU second with bonds and with plain contacts.

The case's real shear deck (paper-enhanced, a stem of ``--length``, by default the whole 50 mm, at quick
fidelity, the case's time step and blade speed), the stroke cut to ``--steps`` steps: the
blade starts 0.2 mm above the stem and touches it after about 600 steps. "Plain" is the
same deck without the bond fix (``tomatodem deck --plain-contacts``). Costs are CPU seconds
per step (benchlib: start-up subtracted, best of ``--repeat``, decks interleaved).
``--baseline EXE`` runs the same decks with another build of the launcher, side by side.

It also prints where the bonded loop's extra time goes, from LIGGGHTS' own timers in the two
long runs the figures come from (wall seconds of the time loop, so the slowdown they give is
near, not equal to, the CPU-time one): "other" holds the fixes, among them the bond fix, and
"pair" is the granular pair style, which works longer with bonds because the bonds hold
overlapping neighbours in contact that push apart in the plain stem (benchmarks/README.md,
fifth round). That second part is the model's Hertz contact, not the bond fix.

    .venv/bin/python benchmarks/bench_liggghts_specimen.py [--length 50e-3] [--steps 1500]
        [--repeat 2] [--baseline build/liggghts-old] [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from benchlib import load_line, measure_all, segment_case, specimen_of, write_deck

from tomatodem.solvers.liggghts.profile import PROFILE, LiggghtsProfile

TARGET_PARTICLE_STEPS = 2e6  # per CPU second, with bonds (issue 10)
TARGET_SLOWDOWN = 2.0        # bonds on vs plain contacts


def print_split(bonded: dict[str, float], plain: dict[str, float]) -> None:
    """The bonded loop's time over the plain one, timer by timer, as parts of the slowdown."""
    names = ["pair", "neigh", "other"]
    rest = {k: t["loop"] - sum(t[n] for n in names) for k, t in (("bonded", bonded), ("plain", plain))}
    print("LIGGGHTS' timers of these runs (wall s of the time loop; other = the fixes, the bond fix among them):")
    print(f"{'':<8} {'loop':>8} {'pair':>8} {'neigh':>8} {'other':>8} {'rest':>8}")
    for label, t in (("bonded", bonded), ("plain", plain)):
        print(f"{label:<8} {t['loop']:8.2f} " + " ".join(f"{t[n]:8.2f}" for n in names) + f" {rest[label]:8.2f}")
    base = plain["loop"]
    parts = {n: (bonded[n] - plain[n]) / base for n in names}
    parts["rest"] = (rest["bonded"] - rest["plain"]) / base
    print(f"slowdown of the loop {bonded['loop'] / base:.2f}x = 1 " + " ".join(f"{v:+.2f} ({n})" for n, v in parts.items())
          + f"; without the pair style's extra work (held contacts) {(bonded['loop'] - bonded['pair'] + plain['pair']) / base:.2f}x")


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
    if args.json:
        print(json.dumps(result, indent=2))
        return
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
    r = result["current"]
    print_split(r["timers_bonded_s"], r["timers_plain_s"])
    print(f"targets: >= {TARGET_PARTICLE_STEPS / 1e6:g} M particle-steps/s with bonds: "
          f"{'met' if r['bonded_particle_steps_per_s'] >= TARGET_PARTICLE_STEPS else 'NOT met'}; "
          f"slowdown <= {TARGET_SLOWDOWN:g}x: {'met' if r['slowdown'] <= TARGET_SLOWDOWN else 'NOT met'}")


if __name__ == "__main__":
    main()
