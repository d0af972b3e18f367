"""The launcher build, its identity, and what fix tomatodem/bond accepts and reports."""

from __future__ import annotations

import csv
import hashlib
import math
import subprocess
from dataclasses import replace

import numpy as np
import pytest

from tomatodem.errors import CaseError, SolverError
from tomatodem.solvers import twobody_scenarios as tb
from tomatodem.solvers.base import file_sha256
from tomatodem.solvers.liggghts import profile
from tomatodem.solvers.liggghts.bondfile import write_bond_file
from tomatodem.solvers.liggghts.lattice import write_lattice_deck
from tomatodem.solvers.liggghts.twobody import CONTACT, read_dump, read_thermo, run_two_particle, write_deck
from tomatodem.solvers.render import num, num_column

pytestmark = pytest.mark.solver

REL = 0.01


@pytest.fixture(scope="module")
def executable():
    return profile.build()


def test_version_stamps_the_source_hash(executable):
    src = profile.SOURCE_DIR
    # Same inputs, same order as the Makefile's STAMPED list.
    stamped = sorted([src / "main.cpp", *src.glob("fix_*.cpp"), *src.glob("*.h")], key=str)
    h = hashlib.sha256(b"".join(p.read_bytes() for p in [*stamped, src / "Makefile"])).hexdigest()
    assert profile.PROFILE.version.split() == ["liggghts-tomatodem", "source-sha256", h,
                                               "LIGGGHTS", "23", "Nov", "2013"]


def test_build_flags_are_portable(executable):
    recipe = subprocess.run(["make", "-n", "-B", "-C", str(profile.SOURCE_DIR)], capture_output=True,
                            text=True, check=True).stdout
    compile_line = next(ln for ln in recipe.splitlines() if "mpicxx" in ln)
    assert " -O2 " in compile_line
    for flag in ("-march", "-mtune", "-ffast-math", "-Ofast", "-O3"):
        assert flag not in compile_line


def test_identity_names_binary_and_library(executable):
    ident = profile.PROFILE.identity()
    assert ident["solver"] == "liggghts"
    assert ident["executable_sha256"] == file_sha256(executable)
    assert ident["library_sha256"] == file_sha256(profile.LIBRARY.resolve())


def test_overlapping_bonded_pair_keeps_its_hertz_contact(executable, tmp_path):
    """Spheres bonded while overlapping, then pressed together: the reaction is the Hertz
    force of the overlap plus the bond's k_n A times the approach. At t = 0 the bond is
    unstressed and the reaction is Hertz alone."""
    stiff = replace(tb.PAPER_BOND, kn_N_m3=2e10)
    s = replace(tb.axial(bond=stiff, displacement_m=-2e-6), gap_m=-1e-5)
    r = run_two_particle(s, tmp_path)
    shift = r.position_m[:, 1, 0] - r.position_m[0, 1, 0]  # < 0: pressed together
    overlap = -s.gap_m - shift
    e_eff = CONTACT["youngs"] / (2 * (1 - CONTACT["poisson"] ** 2))
    r_eff = s.particle_radius_m / 2
    hertz = 4 / 3 * e_eff * np.sqrt(r_eff) * overlap**1.5
    bond = stiff.kn_N_m3 * stiff.area_m2 * shift
    push_on_held = r.force_N[:, 0, 0]
    assert push_on_held[0] == pytest.approx(-hertz[0], rel=1e-9)
    assert push_on_held[-1] == pytest.approx(-hertz[-1] + bond[-1], rel=REL)
    assert abs(bond[-1]) > 0.5 * hertz[-1]  # both parts count


def test_more_than_one_process_is_refused(executable, tmp_path):
    write_deck(tb.axial(steps=10), tmp_path)
    proc = subprocess.run(["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", "2", str(executable),
                           "-in", profile.DECK, "-log", profile.LOG, "-screen", "none"],
                          cwd=tmp_path, capture_output=True, timeout=60)
    assert proc.returncode != 0
    # Two processes erroring at once can interleave stray bytes into the log: read it leniently.
    assert "runs on one MPI process only" in (tmp_path / profile.LOG).read_text(errors="replace")


def test_same_scenario_gives_byte_identical_output(executable, tmp_path):
    for run in ("a", "b"):
        run_two_particle(tb.shear(), tmp_path / run)
    assert (tmp_path / "a/particles.dump").read_bytes() == (tmp_path / "b/particles.dump").read_bytes()


@pytest.mark.parametrize("cause", ["sigma", "separation"])
def test_break_is_logged_and_counted_by_type(executable, cause, tmp_path):
    if cause == "sigma":
        s = tb.to_break("tension", "stress")
    else:
        s = replace(tb.axial(displacement_m=5e-5, steps=2000), separation_factor=1.1, output_every=1)
    r = run_two_particle(s, tmp_path)
    with open(tmp_path / "breaks.csv", newline="") as fh:
        events = list(csv.DictReader(fh))
    assert len(events) == 1
    e = events[0]
    first_broken = int(r.step[np.argmax(r.bonds_intact == 0)])
    assert int(e["step"]) == first_broken
    assert float(e["time_s"]) == pytest.approx(first_broken * s.timestep_s, rel=1e-12)
    assert (e["type"], e["id1"], e["id2"], e["criterion"]) == (str(s.bond.bond_type), "1", "2", cause)
    assert (float(e["sigma_Pa"]) > s.bond.sigma_max_Pa) == (cause == "sigma")
    # Logged at the contact point: mid-way between the equal spheres.
    k = list(r.step).index(first_broken)
    mid = 0.5 * (r.position_m[k, 0] + r.position_m[k, 1])
    assert [float(e[c]) for c in ("x_m", "y_m", "z_m")] == pytest.approx(list(mid), abs=1e-12)

    thermo = read_thermo(tmp_path / profile.LOG)
    assert thermo[-1, 3] == 1  # f_ID[2]: broken bonds
    assert thermo[-1, 5] == 1  # f_ID[3 + type]: broken bonds of the bond's type


def test_bond_frames_give_the_closed_form_ratios_of_an_axial_pull_until_the_bond_parts(executable, tmp_path):
    """Pulled apart along its axis, a bond carries F = k_n A (d - d0): sigma/sigma_max =
    k_n (d - d0)/sigma_max, and the separation rule's share is (d - d0)/(F (r_a + r_b) - d0),
    d from the dump of the same step; after the break the frames list no bond."""
    s = replace(tb.axial(displacement_m=5e-5, steps=2000), separation_factor=1.1, output_every=20)
    write_deck(s, tmp_path)
    deck = tmp_path / profile.DECK
    deck.write_text(deck.read_text().replace("breaklog breaks.csv", "breaklog breaks.csv frames 20 bondframe.*.csv"))
    profile.PROFILE.run(tmp_path, timeout_s=60)
    broke = int(next(csv.DictReader(open(tmp_path / "breaks.csv")))["step"])
    steps, table = read_dump(tmp_path / "particles.dump")
    d = np.linalg.norm(table[:, 1, 3:6] - table[:, 0, 3:6], axis=1)
    d0, limit = s.centre_distance_m, s.separation_factor * sum(s.radii_m)
    b = s.bond
    area = math.pi * b.radius_m**2
    ratios = []
    for step, dist in zip(steps, d):
        rows = list(csv.DictReader(open(tmp_path / f"bondframe.{step}.csv")))
        if step >= broke:
            assert rows == []
            continue
        (row,) = rows
        assert (row["id1"], row["id2"]) == ("1", "2")
        assert float(row["bond_force_N"]) == pytest.approx(b.kn_N_m3 * area * (dist - d0), rel=1e-6, abs=1e-15)
        assert float(row["sigma_ratio"]) == pytest.approx(b.kn_N_m3 * (dist - d0) / b.sigma_max_Pa, rel=1e-6, abs=1e-12)
        assert float(row["tau_ratio"]) == pytest.approx(0.0, abs=1e-9)
        assert float(row["separation_ratio"]) == pytest.approx((dist - d0) / (limit - d0), rel=1e-9, abs=1e-12)
        assert float(row["stress_ratio"]) == max(float(row[k]) for k in ("sigma_ratio", "tau_ratio", "separation_ratio"))
        ratios.append(float(row["stress_ratio"]))
    assert 0 < broke < steps[-1] and ratios[0] == 0.0
    # Rising to the rule's limit: the last frame before the break is within one frame's stretch of 1.
    assert np.all(np.diff(ratios) > 0) and 1.0 - 20 / broke * 1.5 < ratios[-1] <= 1.0


@pytest.mark.parametrize("option, message", [("frames 0 bondframe.*.csv", "frames needs EVERY"),
                                             ("frames 10 bondframe.csv", "exactly one '*'"),
                                             ("frames 10", "frames needs EVERY")])
def test_fix_refuses_bad_frames_options(executable, tmp_path, option, message):
    write_deck(tb.axial(steps=10), tmp_path)
    deck = tmp_path / profile.DECK
    deck.write_text(deck.read_text().replace("breaklog breaks.csv", f"breaklog breaks.csv {option}"))
    with pytest.raises(SolverError, match="tomatodem/bond") as err:
        profile.PROFILE.run(tmp_path, timeout_s=60)
    assert message in str(err.value)


def test_bond_state_survives_atom_sorting(executable, tmp_path):
    """Load a bonded lattice (spheres apart: bonds only), then run on with or without
    re-sorting the atoms first. Bonds are kept by atom ID, so sorting changes nothing."""
    dumps = {}
    for resort in (False, True):
        d = tmp_path / f"resort-{resort}"
        d.mkdir()
        write_lattice_deck(d, 4, 300, bonded=True, gap_fraction=0.05, sort_every=0, dump_every=100,
                           second_run_steps=300, sort_before_second_run=resort)
        profile.PROFILE.run(d, timeout_s=60)
        dumps[resort] = (d / "particles.dump").read_text()
    assert dumps[True] == dumps[False]
    # (Checked by hand: without `dump_modify sort id` the second run lists atoms 1 17 33 ...
    # where the first listed 1 2 3 ..., so the sort does permute the local order.)
    # The lattice really is loaded, so a bond mixed up by the sort would show: the spheres
    # spin, and only the bonds can spin them (no contacts across the gaps).
    last = np.array([ln.split() for ln in dumps[True].split("ITEM: TIMESTEP")[-1].splitlines()[9:]], dtype=float)
    assert np.abs(last[:, 7:10]).max() > 0


def test_sse2_and_avx_bond_passes_give_byte_identical_output(executable, tmp_path):
    """The bond pass is built for SSE2 and for AVX and picked at start-up; both must give the
    same bytes, or results would depend on the machine. `make sse2` builds the SSE2 pass
    alone. Checked on a spinning bonded lattice (atoms re-sorted mid-run) and on a bond that
    breaks; the full shear deck was checked by hand (3,492 breaks, history and break log)."""
    proc = subprocess.run(["make", "-s", "-C", str(profile.SOURCE_DIR), "sse2"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    sse2 = profile.LiggghtsProfile(executable=profile.EXECUTABLE.with_name(profile.EXECUTABLE.name + "-sse2"))
    out = {}
    for name, prof in (("default", profile.PROFILE), ("sse2", sse2)):
        lat = tmp_path / name / "lattice"
        lat.mkdir(parents=True)
        write_lattice_deck(lat, 4, 300, bonded=True, gap_fraction=0.05, sort_every=0, dump_every=50,
                           second_run_steps=200, sort_before_second_run=True)
        prof.run(lat, timeout_s=60)
        brk = tmp_path / name / "break"
        brk.mkdir()
        write_deck(tb.to_break("shear", "stress"), brk)
        prof.run(brk, timeout_s=120)
        out[name] = [(lat / "particles.dump").read_bytes(), (brk / "particles.dump").read_bytes(),
                     (brk / "breaks.csv").read_bytes()]
    assert out["default"] == out["sse2"]
    assert out["sse2"][2].count(b"\n") == 2  # header and the one break


def test_bond_state_survives_atom_sorting_within_a_run(executable, tmp_path):
    """The fix re-checks its cached local indices only after a neighbour-list build, which is
    when LIGGGHTS sorts atoms. Here the lattice is sheared, z velocity growing with x up to
    10 m/s, so atoms move across sort bins relative to each other, and sorting every 7th step
    (neighbour lists rebuilt every step) permutes them mid-run. That must give the same
    lattice as never sorting: the spheres are a diameter apart, so only bonds act, and their
    forces are summed in the bond list's order whatever the atoms' order. (Checked: with the
    indices checked only at setup, the two differ.)"""
    dumps = {}
    for sort_every in (0, 7):
        d = tmp_path / f"sort-{sort_every}"
        d.mkdir()
        write_lattice_deck(d, 4, 200, bonded=True, gap_fraction=1.0, sort_every=sort_every, dump_every=50)
        deck = d / profile.DECK
        text = deck.read_text()
        assert "neigh_modify    delay 0 every 1 check yes" in text
        text = text.replace("neigh_modify    delay 0 every 1 check yes", "neigh_modify    delay 0 every 1 check no")
        ramp = next(ln for ln in text.splitlines() if ln.startswith("velocity        all ramp vz"))
        lo, hi = ramp.split()[7:9]
        shear = f"velocity        all ramp vz 0 10.0 x {lo} {hi} sum yes units box"
        deck.write_text(text.replace(ramp, ramp + "\n" + shear))
        profile.PROFILE.run(d, timeout_s=60)
        dumps[sort_every] = (d / "particles.dump").read_text()
    assert dumps[7] == dumps[0]


GOOD = "# tomatodem bonds v1\n1\n1 2 3 2e8 1.3e8 4e7 3.2e7 3.25e-4\n"


@pytest.mark.parametrize(
    "text, message",
    [
        (GOOD.replace("v1", "v2"), "must start with"),
        (GOOD.replace("4e7", "nan"), "finite positive"),
        (GOOD.replace("1.3e8", "-1.3e8"), "finite positive"),
        (GOOD.replace(" 3 ", " 9 "), "type(1..8)"),
        (GOOD.replace("\n1\n", "\n2\n"), "declares 2 bonds but lists 1"),
        (GOOD + "2 1 3 2e8 1.3e8 4e7 3.2e7 3.25e-4\n", "bonded twice"),
        (GOOD.replace("1 2 3", "1 3 3"), "bonded atom 3 does not exist"),
    ],
)
def test_fix_refuses_bad_bond_files(executable, tmp_path, text, message):
    write_deck(tb.axial(steps=10), tmp_path)
    (tmp_path / "bonds.txt").write_text(text)
    with pytest.raises(SolverError, match="tomatodem/bond") as err:
        profile.PROFILE.run(tmp_path, timeout_s=60)
    assert message in str(err.value)


def test_num_writes_exact_numbers_and_refuses_everything_else():
    for x in (0.1, 1e-300, -2.5e8, 3.25e-4, math.pi):
        assert float(num(x)) == x
    assert num(np.float64(0.5)) == "0.5" and num(np.int64(7)) == "7" and num(3) == "3"
    for bad in (float("nan"), float("inf"), "1.0", "1; shell rm -rf /", True, None, [1.0]):
        with pytest.raises((TypeError, ValueError)):
            num(bad)


def test_num_column_writes_what_num_writes_and_refuses_the_same():
    rng = np.random.default_rng(3)
    reals = np.concatenate([rng.normal(0, 1, 500) * 10.0 ** rng.integers(-300, 300, 500), [0.0, -0.0, 0.1, math.pi]])
    ints = rng.integers(-2**40, 2**40, 500)
    assert num_column(reals) == [num(float(x)) for x in reals]
    assert num_column(ints) == [num(int(x)) for x in ints]
    for bad in (np.array([1.0, np.nan]), np.array([np.inf]), np.array([True, False]), np.array(["1.0"])):
        with pytest.raises((TypeError, ValueError)):
            num_column(bad)


def test_bond_file_round_trip_and_refusals(tmp_path):
    path = tmp_path / "bonds.txt"
    rb = 3.25e-4 * (1 + 1e-15)
    assert write_bond_file(path, [1, 2], [2, 3], [3, 5], [2e8, 6.4e7], [1.3e8, 4.3e7], [4e7, 8.4e6],
                           [3.2e7, 1.6e7], [3.25e-4, rb]) == 2
    lines = path.read_text().splitlines()
    assert lines[0] == "# tomatodem bonds v1" and lines[2] == "2"
    assert float(lines[4].split()[-1]) == rb
    good = dict(id1=[1], id2=[2], bond_type=[3], kn_N_m3=[2e8], ks_N_m3=[1.3e8], sigma_max_Pa=[4e7],
                tau_max_Pa=[3.2e7], rb_m=[3.25e-4])
    for field, value in [("kn_N_m3", [float("inf")]), ("rb_m", [0.0]), ("bond_type", [9]),
                         ("id2", [1]), ("id1", [1.5])]:
        with pytest.raises(CaseError):
            write_bond_file(path, **{**good, field: value})
    with pytest.raises(CaseError, match="bonded twice"):
        write_bond_file(path, **{k: v * 2 for k, v in good.items()})
