"""The Euler-Bernoulli baseline on the measured maize brace roots (no DEM): a user's
prediction of a root's bending slope from its CT section and the training roots' modulus.

For every curve that joins a root with geometry (tomatodem.brace_roots): the measured initial
slope (tomatodem.bending_features), the hollow-ellipse second moment I = pi/4 (ao^3 bo -
ai2^3 bi2) about the b axis (tomatodem.beam), and its modulus E = slope L^3 / (48 I), L = 17 mm.
Roots are split by plant (tomatodem.held_out); the training roots' median modulus (and, beside
it, the mean) predicts each held-out root's slope 48 E I / L^3. Prints the split, the moduli and
the prediction errors on the held-out roots.

    .venv/bin/python studies/beam_baseline_brace_roots.py DATA_FOLDER

DATA_FOLDER holds curves_index.csv, curves/ and the per-root table (specimens_2019.csv, or
specimens.csv as in reference/measured/maize-brace-root/).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tomatodem.beam import hollow_ellipse_second_moment, modulus_from_slope, three_point_slope
from tomatodem.brace_roots import measured_roots
from tomatodem.held_out import is_held_out, prediction_errors

SPAN_MM = 17.0


def joined_roots(folder: Path) -> tuple[list[dict], dict]:
    measured, counts = measured_roots(folder)
    out = []
    for m in measured:
        slope = m.features["initial_slope_N_m"] * 1e-3                       # N/mm
        i = hollow_ellipse_second_moment(*m.root.geometry_mm)                # mm^4
        out.append({"root": m.root.name, "plant": m.root.plant, "slope_N_mm": slope, "I_mm4": i,
                    "E_MPa": modulus_from_slope(slope, i, SPAN_MM), "held_out": is_held_out(m.root.plant)})
    return out, counts


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    args = ap.parse_args(argv)
    rows, counts = joined_roots(args.data)
    train = [r for r in rows if not r["held_out"]]
    test = [r for r in rows if r["held_out"]]
    plants = lambda rs: sorted({r["plant"] for r in rs})  # noqa: E731
    print(f"curves {counts['curves']}, unjoined {counts['unjoined']}, joined without geometry "
          f"{counts['no_geometry']}, used {len(rows)}")
    print(f"training: {len(train)} roots of {len(plants(train))} plants; held out: {len(test)} roots of "
          f"{len(plants(test))} plants {['%d-P%d' % p for p in plants(test)]}")
    e_train = np.array([r["E_MPa"] for r in train])
    q = np.percentile(e_train, [10, 25, 50, 75, 90])
    print(f"training modulus (MPa): mean {e_train.mean():.0f}, median {q[2]:.0f}, quartiles {q[1]:.0f}-{q[3]:.0f}, "
          f"10-90 % {q[0]:.0f}-{q[4]:.0f}")
    measured = np.array([r["slope_N_mm"] for r in test])
    print(f"held-out slopes (N/mm): median {np.median(measured):.2f}, range {measured.min():.2f}-{measured.max():.2f}")
    for name, modulus in (("median", q[2]), ("mean", e_train.mean())):
        predicted = np.array([three_point_slope(modulus, r["I_mm4"], SPAN_MM) for r in test])
        e = prediction_errors(predicted, measured)
        print(f"baseline with the training {name} modulus {modulus:.0f} MPa: median |error| "
              f"{e['median_abs_error']:.2f} N/mm ({100 * e['median_abs_rel_error']:.0f} %), bias {e['bias']:+.2f} N/mm "
              f"(median relative {100 * e['median_rel_error']:+.0f} %), R2 {e['r2']:.2f}, n {e['n']}")
    # Beam theory says slope ~ I at one modulus; the data's own exponent says how far from that.
    k, _ = np.polyfit(np.log([r["I_mm4"] for r in rows]), np.log([r["slope_N_mm"] for r in rows]), 1)
    print(f"all roots: slope ~ I^{k:.2f} (beam theory at one modulus: I^1)")
    e_test = np.array([r["E_MPa"] for r in test])
    print(f"held-out roots' own moduli (MPa): median {np.median(e_test):.0f}, CV {e_test.std() / e_test.mean():.2f}")


if __name__ == "__main__":
    main()
