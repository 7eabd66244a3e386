import numpy as np
import pytest
import scipy.sparse as sp

import bellkit as bk
from bellkit.mdp.model import FiniteMDP


def tiny(**kw):
    T = np.zeros((2, 2, 2))
    T[0, 0] = [0.5, 0.5]
    T[0, 1] = [0.0, 1.0]
    T[1, :, 1] = 1.0
    R = np.array([[1.0, 0.0], [0.0, 2.0]])
    args = {"T": T, "R": R, "gamma": 0.9} | kw
    return FiniteMDP(**args)


def test_shapes_and_labels():
    m = tiny(states=["a", "b"], actions=["x", "y"])
    assert (m.n_states, m.n_actions, m.gamma) == (2, 2, 0.9)
    assert m.states == ("a", "b") and m.actions == ("x", "y")
    assert m.state_index("b") == 1 and m.action_index("y") == 1
    assert not m.is_sparse and m.T.shape == (2, 2, 2) and m.T_flat.shape == (4, 2)
    with pytest.raises(KeyError, match="no state labelled 'c'"):
        m.state_index("c")


def test_immutable():
    m = tiny()
    with pytest.raises(AttributeError, match="immutable"):
        m.gamma = 0.5
    with pytest.raises(ValueError, match="read-only"):
        m.T[0, 0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        m.R[0, 0] = 5.0
    s = m.to_sparse()
    with pytest.raises(ValueError, match="read-only"):
        s.T.data[0] = 0.3


def test_input_arrays_are_copied():
    T = np.zeros((1, 1, 1))
    T[0, 0, 0] = 1
    R = np.zeros((1, 1))
    m = FiniteMDP(T, R, 0.5)
    R[0, 0] = 99
    assert m.R[0, 0] == 0


def test_row_sum_error_names_state_action_and_sum():
    m = tiny()
    T = m.T.copy()
    T[0, 1] = [0.2, 0.7]
    with pytest.raises(ValueError, match=r"state 0, action 1.*sums to 0\.9.*not 1"):
        FiniteMDP(T, m.R, 0.9)
    with pytest.raises(ValueError, match=r"state 0 \('a'\), action 1 \('y'\)"):
        FiniteMDP(T, m.R, 0.9, states=["a", "b"], actions=["x", "y"])


def test_row_sum_tolerance_is_1e_8_absolute():
    m = tiny()
    T = m.T.copy()
    T[0, 1] = [0.0, 1.0 + 5e-9]
    FiniteMDP(T, m.R, 0.9)  # within tolerance: accepted, unchanged
    T[0, 1] = [0.0, 1.0 + 2e-8]
    with pytest.raises(ValueError, match="sums to"):
        FiniteMDP(T, m.R, 0.9)


def test_sparse_row_sum_error():
    T = sp.csr_array(np.array([[0.5, 0.4], [0, 1.0]]))
    with pytest.raises(ValueError, match=r"state 0, action 0.*sums to 0\.9"):
        FiniteMDP(T, np.zeros((2, 1)), 0.5)


@pytest.mark.parametrize("sparse", [False, True])
def test_negative_and_nan_entries(sparse):
    m = tiny()
    T = m.T.copy()
    T[1, 0] = [-0.5, 1.5]
    Tm = sp.csr_array(T.reshape(4, 2)) if sparse else T
    with pytest.raises(ValueError, match=r"state 1, action 0, next 0\] = -0\.5 is negative"):
        FiniteMDP(Tm, m.R, 0.9)
    T = m.T.copy()
    T[1, 1, 0] = np.nan
    Tm = sp.csr_array(T.reshape(4, 2)) if sparse else T
    with pytest.raises(ValueError, match=r"state 1, action 1, next 0\] is nan"):
        FiniteMDP(Tm, m.R, 0.9)


def test_reward_nan_inf():
    m = tiny()
    R = m.R.copy()
    R[1, 0] = np.inf
    with pytest.raises(ValueError, match=r"R\[state 1, action 0\] is inf"):
        FiniteMDP(m.T, R, 0.9)


def test_shape_mismatches():
    m = tiny()
    with pytest.raises(ValueError, match=r"dense T must have shape \(S, A, S\) = \(2, 2, 2\)"):
        FiniteMDP(m.T[:, :1], m.R, 0.9)
    with pytest.raises(ValueError, match=r"sparse T must have shape \(S\*A, S\) = \(4, 2\)"):
        FiniteMDP(sp.csr_array(np.eye(2)), m.R, 0.9)
    with pytest.raises(ValueError, match=r"R must have shape \(S, A\)"):
        FiniteMDP(m.T, np.zeros(2), 0.9)


@pytest.mark.parametrize("gamma", [-0.1, 1.0001, float("nan")])
def test_gamma_out_of_range(gamma):
    with pytest.raises(ValueError, match="gamma must be in"):
        tiny(gamma=gamma)


def test_labels_wrong_length_or_duplicated():
    with pytest.raises(ValueError, match="states has 3 labels but the model has 2"):
        tiny(states=["a", "b", "c"])
    with pytest.raises(ValueError, match="actions label 'x' appears twice"):
        tiny(actions=["x", "x"])


def test_terminal_forms():
    assert tiny(terminal=[1]).terminal.tolist() == [False, True]
    assert tiny(terminal=np.array([True, False])).terminal.tolist() == [True, False]
    with pytest.raises(ValueError, match="terminal state index 5 is out of range"):
        tiny(terminal=[5])
    with pytest.raises(ValueError, match=r"terminal mask must have shape \(2,\)"):
        tiny(terminal=np.array([True]))


def test_initial_and_allowed_validation():
    with pytest.raises(ValueError, match="initial sums to"):
        tiny(initial=[0.5, 0.4])
    with pytest.raises(ValueError, match="state 1 is not terminal but allows no action"):
        tiny(allowed=np.array([[True, False], [False, False]]))
    assert tiny(initial=[0, 1]).initial.tolist() == [0.0, 1.0]
    assert tiny(terminal=[1]).initial.tolist() == [1.0, 0.0]


def test_dense_sparse_equivalence_and_equality():
    m = tiny()
    s = m.to_sparse()
    assert s.is_sparse and s.T.shape == (4, 2)
    assert s == m and s.to_dense() == m
    np.testing.assert_allclose(s.expected_next(np.array([1.0, 2.0])), m.expected_next(np.array([1.0, 2.0])))
    assert m.replace(gamma=0.5) != m


def test_replace_validates():
    m = tiny()
    with pytest.raises(ValueError, match="gamma"):
        m.replace(gamma=2.0)
    with pytest.raises(TypeError, match="unknown FiniteMDP field"):
        m.replace(discount=0.5)


def test_from_function_matches_arrays():
    def transition(s, a):
        return {"a": 0.5, "b": 0.5} if (s, a) == ("a", "x") else {"b": 1.0}

    m = FiniteMDP.from_function(
        ["a", "b"], ["x", "y"], transition, lambda s, a: float(s == "a" and a == "x"), 0.9
    )
    expected = tiny(R=np.array([[1.0, 0.0], [0.0, 0.0]]))
    np.testing.assert_array_equal(m.T, expected.T)


def test_from_function_errors():
    with pytest.raises(ValueError, match="names unknown next state 'z'"):
        FiniteMDP.from_function(["a"], ["x"], lambda s, a: {"z": 1.0}, lambda s, a: 0.0, 0.9)
    with pytest.raises(ValueError, match="sums to 0.5"):
        FiniteMDP.from_function(["a"], ["x"], lambda s, a: {"a": 0.5}, lambda s, a: 0.0, 0.9)
    with pytest.raises(TypeError, match="must return a mapping"):
        FiniteMDP.from_function(["a"], ["x"], lambda s, a: [("a", 1.0)], lambda s, a: 0.0, 0.9)


@pytest.mark.parametrize("sparse", [False, True])
def test_save_load_round_trip(tmp_path, sparse):
    m = bk.examples.gambler(goal=10)
    m = m.to_sparse() if sparse else m
    path = tmp_path / "m.npz"
    m.save(path)
    loaded = FiniteMDP.load(path)
    assert loaded == m and loaded.is_sparse == sparse
    assert loaded.states == m.states and loaded.actions == m.actions
    np.testing.assert_array_equal(loaded.allowed, m.allowed)


def test_save_load_tuple_labels(tmp_path):
    m = bk.examples.gridworld_5x5()
    m.save(tmp_path / "g.npz")
    assert FiniteMDP.load(tmp_path / "g.npz").states[7] == (1, 2)


def test_load_refuses_pickle_and_garbage(tmp_path):
    bad = tmp_path / "obj.npz"
    np.savez(bad, format=np.array("bellkit.FiniteMDP"), R=np.array([object()], dtype=object))
    with pytest.raises(ValueError, match="pickled"):
        FiniteMDP.load(bad)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a valid .npz"):
        FiniteMDP.load(junk)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(2))
    with pytest.raises(ValueError, match="not a bellkit.FiniteMDP file"):
        FiniteMDP.load(other)
    missing = tmp_path / "missing.npz"
    np.savez(missing, format=np.array("bellkit.FiniteMDP"), version=np.array(1), R=np.zeros((1, 1)))
    with pytest.raises(ValueError, match="missing field 'T_data'"):
        FiniteMDP.load(missing)
    with pytest.raises(FileNotFoundError):
        FiniteMDP.load(tmp_path / "nope.npz")


def test_sparse_validation_never_densifies(monkeypatch):
    m = bk.examples.random_mdp(2000, 2, 3, seed=0)

    def boom(*args, **kwargs):
        raise AssertionError("dense S x S matrix built")

    monkeypatch.setattr(sp.csr_array, "toarray", boom)
    monkeypatch.setattr(sp.csr_array, "todense", boom)
    FiniteMDP(m.T, m.R, 1.0, terminal=[0])
    bk.value_iteration(m.replace(gamma=1.0, terminal=[0]), tol=1e-3, max_iterations=10)


def test_successor_graph():
    g = tiny().successor_graph()
    assert g.shape == (2, 2)
    assert g.toarray().tolist() == [[True, True], [False, True]]


def test_read_only_csr_arrays_are_taken_without_a_copy_and_writeable_ones_are_copied():
    import scipy.sparse as sp

    T = sp.csr_array(np.array([[0.5, 0.5], [0.0, 1.0], [1.0, 0.0], [0.2, 0.8]]))
    R = np.zeros((2, 2))
    copied = bk.FiniteMDP(T, R, 0.9)
    T.data[0] = 0.9  # the caller edits their array afterwards: the model is not affected
    assert copied.T.data[0] == 0.5 and not np.shares_memory(copied.T.data, T.data)
    T.data[0] = 0.5
    for arr in (T.data, T.indices, T.indptr):
        arr.flags.writeable = False
    taken = bk.FiniteMDP(T, R, 0.9)
    assert np.shares_memory(taken.T.data, T.data) and taken == copied
    bad = sp.csr_array((np.array([0.7, 0.7]), np.array([0, 1]), np.array([0, 1, 2, 2, 2])), shape=(4, 2))
    bad.data.flags.writeable = bad.indices.flags.writeable = bad.indptr.flags.writeable = False
    with pytest.raises(ValueError, match="sums to 0.7"):
        bk.FiniteMDP(bad, R, 0.9)  # taken as is, still validated
