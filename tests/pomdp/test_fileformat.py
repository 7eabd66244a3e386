"""The ``.pomdp`` format: every form of the grammar, errors with line numbers, round trips."""

import warnings

import numpy as np
import pytest

from bellkit import pomdp
from bellkit.pomdp.fileformat import pomdp_text

from .test_model import random_pomdp

# The tiger problem written from its definition (Kaelbling, Littman and Cassandra 1998) in the
# format's matrix, identity, uniform and wildcard forms.
TIGER = """
# the tiger, from its definition
discount: 0.95
values: reward
states: tiger-left tiger-right
actions: listen open-left open-right
observations: tiger-left tiger-right
start: uniform

T:listen
identity
T:open-left
uniform
T: open-right
0.5 0.5
0.5 0.5

O:listen
0.85 0.15
0.15 0.85
O : open-left : tiger-left
uniform
O: open-left : tiger-right : tiger-left 0.5
O: open-left : 1 : 1 0.5
O: open-right : tiger-right
0.5 0.5
O: open-right : tiger-left : * 0.5

R:listen : * : * : * -1
R:open-left : tiger-left : * : * -100
R:open-left : tiger-right : * : * 10
R:open-right : tiger-left : * : * 10
R:open-right : tiger-right : * : * -100
"""


def _same(a: pomdp.FinitePOMDP, b: pomdp.FinitePOMDP, rtol: float = 0.0) -> None:
    for part in ("T", "Z", "R", "initial"):
        x, y = getattr(a, part), getattr(b, part)
        x = x.toarray() if hasattr(x, "toarray") else np.asarray(x)
        y = y.toarray() if hasattr(y, "toarray") else np.asarray(y)
        np.testing.assert_allclose(x, y, rtol=rtol, atol=0.0, err_msg=part)
    assert a.gamma == b.gamma


def test_the_tiger_file_is_the_tiger_builder():
    parsed = pomdp.parse_pomdp(TIGER)
    _same(parsed, pomdp.tiger(), rtol=1e-15)  # the file's 0.15 is the builder's 1 - 0.85 to the last bit
    assert parsed.observations == ("tiger-left", "tiger-right")


def test_single_entries_rows_counts_and_indices():
    text = """
    discount: 0.9
    states: 3
    actions: 2
    observations: 2
    start include: 0 2
    T: * : * : 0 1.0
    T: 1 : 2
    0 0.5 0.5
    O: * : * : 0 0.25
    O: * : * : 1 0.75
    R: 1 : 2 : 1 : 0 4.0
    R: 1 : 2 : 2
    8 0
    """
    m = pomdp.parse_pomdp(text)
    assert m.initial.tolist() == [0.5, 0.0, 0.5]
    T = np.asarray(m.T)
    assert T[2, 1].tolist() == [0.0, 0.5, 0.5] and T[0, 1].tolist() == [1.0, 0.0, 0.0]
    # R(2, 1) = sum_s' T sum_o Z R = 0.5 * (0.25 * 4) + 0.5 * (0.25 * 8)
    assert m.R[2, 1] == pytest.approx(1.5)
    assert m.R[0, 0] == 0.0


def test_a_reward_matrix_and_costs():
    text = """
    discount: 0.5
    values: cost
    states: a b
    actions: go
    observations: x y
    start: a
    T: go
    0 1
    1 0
    O: go
    1 0
    0 1
    R: go : a
    1 2
    3 4
    R: go : b : * : * 7
    """
    m = pomdp.parse_pomdp(text)
    # from a: go to b, observe y: R(a, go, b, y) = 4, a cost
    assert m.R[:, 0].tolist() == [-4.0, -7.0]
    assert m.initial.tolist() == [1.0, 0.0]


def test_start_exclude_and_reset():
    text = """
    discount: 0.9
    states: 3
    actions: 1
    observations: 1
    start exclude: 1
    T: 0 : 0
    reset
    T: 0 : 1 : 1 1
    T: 0 : 2 : 2 1
    O: 0
    uniform
    """
    m = pomdp.parse_pomdp(text)
    assert m.initial.tolist() == [0.5, 0.0, 0.5]
    assert np.asarray(m.T)[0, 0].tolist() == [0.5, 0.0, 0.5]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            "discount: 0.9\nstates: 2\nactions: 1\nobservations: 1\nT: 0\n1 0\n0",
            r"<pomdp>:7: expected 4 numbers for a matrix of T",
        ),
        (
            "discount: 0.9\nstates: a b\nactions: 1\nobservations: 1\nT: 0 : c : a 1",
            r"<pomdp>:5: unknown state 'c'",
        ),
        ("discount: 0.9\nstates: 2\nactions: 1\nobservations: 1\nQ: 0", r"<pomdp>:5: expected one of"),
        ("discount: 0.9\nvalues: rewards\n", r"<pomdp>:2: expected 'reward' or 'cost', got 'rewards'"),
        ("discount: x\n", r"<pomdp>:1: expected the discount \(a number\)"),
        ("discount: 0.9\nT: 0\nidentity", r"<pomdp>:2: the preamble must declare the states"),
        ("discount: 0.9\nstates: a uniform\n", r"<pomdp>:2: 'uniform' is not a state name"),
        (
            "discount: 0.9\nstates: 2\nactions: 1\nobservations: 1\nT: 0 : 0 : 1 1.5",
            r"<pomdp>:5: a probability",
        ),
        ("states: 1\nactions: 1\nobservations: 1\nT: 0\nidentity\nO: 0\nuniform", r"no 'discount:'"),
    ],
)
def test_a_malformed_file_is_one_line_with_its_line_number(text, match):
    with pytest.raises(ValueError, match=match):
        pomdp.parse_pomdp(text)


def test_a_row_that_does_not_sum_to_one_names_the_row_its_sum_and_its_line():
    text = "discount: 0.9\nstates: 2\nactions: go\nobservations: 1\nT: go\n0.5 0.4\n0 1\nO: go\nuniform\n"
    with pytest.raises(ValueError, match=r"T row for action go, state 0 sums to 0.9 \(last set on line 5\)"):
        pomdp.parse_pomdp(text)
    with pytest.raises(ValueError, match=r"T row for action go, state 0 sums to 0.0 \(never set\)"):
        pomdp.parse_pomdp("discount: 0.9\nstates: 2\nactions: go\nobservations: 1\nO: go\nuniform\n")


def test_rows_within_pomdp_solves_tolerance_are_normalised_with_a_warning():
    # as in pomdp.org's 1d.POMDP: thirds written as 0.333333
    text = "discount: 0.75\nstates: 3\nactions: 1\nobservations: 1\nT: 0\n0.333333 0.333333 0.333333\n0 1 0\n0 0 1\nO: 0\nuniform"
    with pytest.warns(UserWarning, match="1 rows sum to 1 only within 1e-05"):
        m = pomdp.parse_pomdp(text)
    assert np.asarray(m.T)[0, 0].sum() == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("seed", range(8))
def test_write_then_read_gives_the_same_model(seed, tmp_path):
    model = (
        [pomdp.tiger(), pomdp.baby()][seed]
        if seed < 2
        else random_pomdp(seed, S=2 + seed % 4, A=1 + seed % 3)
    )
    path = tmp_path / "m.pomdp"
    pomdp.write_pomdp(model, path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a written file needs no normalising
        back = pomdp.read_pomdp(path)
    _same(back, model)
    assert pomdp.read_pomdp(path).states == model.states or not all(isinstance(x, str) for x in model.states)


def test_a_sparse_model_is_written_entry_by_entry():
    import scipy.sparse as sp

    dense = random_pomdp(11, S=5)
    sparse = pomdp.FinitePOMDP(
        sp.csr_array(np.asarray(dense.T).reshape(-1, 5)), dense.Z, dense.R, dense.gamma, dense.initial
    )
    text = pomdp_text(sparse)
    assert "T: 0 : 0 : " in text
    _same(pomdp.parse_pomdp(text), dense)


def test_reading_a_special_file_is_refused(tmp_path):
    import os

    fifo = tmp_path / "pipe.pomdp"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="pipe.pomdp"):
        pomdp.read_pomdp(fifo)


def test_entries_set_to_zero_are_neither_stored_nor_written():
    # APPL's files open with "T: * : * : * 0.0" (every entry set) and then set the real ones:
    # TagAvoid.pomdp's 3.8 million zeros made a 100 MB file when written back, and took 137 s to read.
    import scipy.sparse as sp

    S = 130  # S * A * S past the dense limit: the reader keeps T sparse
    lines = [
        f"discount: 0.9\nvalues: reward\nstates: {S}\nactions: 120\nobservations: 1\n",
        "T: * : * : * 0.0",
    ]
    lines += [f"T: * : {s} : {(s + 1) % S} 1.0" for s in range(S)]
    lines += ["O: * : * : 0 1.0", "R: * : * : * : * 1.0"]
    m = pomdp.parse_pomdp("\n".join(lines))
    assert sp.issparse(m.T) and m.T.nnz == S * 120
    n = S * 120  # a model given explicit zeros: each row's 1 and a stored 0 beside it
    cols = np.stack([(np.arange(n) // 120 + 1) % S, (np.arange(n) // 120 + 2) % S], axis=1).ravel()
    data = np.tile([1.0, 0.0], n)
    model = pomdp.FinitePOMDP(
        sp.csr_array((data, cols, np.arange(0, 2 * n + 1, 2)), shape=(n, S)), m.Z, m.R, 0.9
    )
    stored = model.T.nnz
    text = pomdp_text(model)
    assert text.count("\nT: ") == n
    assert model.T.nnz == stored  # writing changed nothing in the model
