"""The LIGGGHTS deck lists atoms along a Hilbert curve and bonds in the order of their atoms'
rows, every atom under its own ID: the same specimen in a cache-friendly memory order."""

import itertools

import numpy as np
import pytest

from tomatodem.case import load_case
from tomatodem.solvers.liggghts import TEMPLATE
from tomatodem.solvers.liggghts.template import hilbert_index, hilbert_order
from tomatodem.specimen import build_specimen


@pytest.mark.parametrize("bits", [1, 2, 3, 4])
def test_the_curve_visits_every_cell_once_stepping_to_a_face_neighbour(bits):
    # What makes a curve a Hilbert curve, checked on every cell of the cube rather than
    # against a second implementation of the same algorithm.
    cells = np.array(list(itertools.product(range(2**bits), repeat=3)))
    index = hilbert_index(cells, bits)
    assert np.array_equal(np.sort(index), np.arange(8**bits))
    path = cells[np.argsort(index)]
    assert np.all(np.abs(np.diff(path, axis=0)).sum(axis=1) == 1)
    assert np.array_equal(path[0], [0, 0, 0])


def test_the_order_is_a_permutation_that_keeps_neighbours_close():
    pos = np.random.default_rng(3).uniform(0.0, 1.0, (4000, 3)) * [50.0, 3.0, 3.0]
    rows = hilbert_order(pos)
    assert np.array_equal(np.sort(rows), np.arange(len(pos)))
    step = np.linalg.norm(np.diff(pos[rows], axis=0), axis=1)
    assert np.median(step) < 0.1 * np.median(np.linalg.norm(np.diff(pos, axis=0), axis=1))


@pytest.fixture(scope="module")
def deck(tmp_path_factory):
    case = load_case("paper-enhanced").with_values({"fidelity.segment_length_m": 2e-3})
    specimen = build_specimen(case)
    out = tmp_path_factory.mktemp("deck")
    TEMPLATE.write(case, specimen, out)
    lines = (out / "particles.data").read_text().splitlines()
    atoms = np.array([line.split() for line in lines[lines.index("Atoms") + 2:]], float)
    bonds = np.array([line.split() for line in (out / "bonds.txt").read_text().splitlines()[3:]], float)
    return specimen, atoms, bonds


def test_each_row_carries_its_own_atom_under_its_id(deck):
    specimen, atoms, _ = deck
    ids = atoms[:, 0].astype(int) - 1
    assert not np.array_equal(ids, np.arange(len(ids)))
    assert np.array_equal(np.sort(ids), np.arange(len(specimen.radii)))
    assert np.array_equal(atoms[:, 1], specimen.layer[ids] + 1)
    assert np.array_equal(atoms[:, 2], 2.0 * specimen.radii[ids])
    assert np.array_equal(atoms[:, 4:7], specimen.positions[ids])


def test_the_bonds_are_the_specimens_in_the_order_of_their_atoms_rows(deck):
    specimen, atoms, bonds = deck
    pairs = bonds[:, :2].astype(int) - 1
    assert np.array_equal(pairs, np.sort(pairs, axis=1))  # each bond keeps its orientation, i < j
    expected = np.column_stack([specimen.bonds, specimen.bond_type + 1, specimen.bond_kn, specimen.bond_ks,
                                specimen.bond_sigma, specimen.bond_tau, specimen.bond_radius])
    index = {tuple(p): k for k, p in enumerate(specimen.bonds.tolist())}
    assert np.array_equal(bonds[:, 2:], expected[[index[tuple(p)] for p in pairs.tolist()], 2:])
    assert len(index) == len(pairs)
    row_of = np.empty(len(atoms), int)
    row_of[atoms[:, 0].astype(int) - 1] = np.arange(len(atoms))
    key = [tuple(sorted(row_of[p])) for p in pairs]
    assert key == sorted(key) and len(set(key)) == len(key)
