"""Sharded models: built block by block, equal to the local model, swept on a local Ray cluster."""

import numpy as np
import pytest
import scipy.sparse as sp

import bellkit as bk
from bellkit.mdp.examples import RANDOM_CHUNK_STATES
from bellkit.planning import ShardedMDP


@pytest.mark.parametrize("blocks", [1, 3, [0, 12_345, RANDOM_CHUNK_STATES + 1, 70_000]])
def test_random_sharded_model_is_random_mdp_whatever_the_blocks(blocks):
    local = bk.examples.random_mdp(70_000, 2, 3, seed=11, gamma=0.8)  # three generation chunks
    sharded = ShardedMDP.random(70_000, 2, 3, seed=11, gamma=0.8, blocks=blocks)
    assert sharded.gather() == local
    lo, hi = sharded.blocks[-1]
    T, R = sharded.block(len(sharded.blocks) - 1)
    rows = local.T[lo * 2 : hi * 2]
    np.testing.assert_array_equal(T.indptr, rows.indptr)
    np.testing.assert_array_equal(T.indices, rows.indices)
    np.testing.assert_array_equal(T.data, rows.data)
    np.testing.assert_array_equal(R, local.R[lo:hi])


def test_random_mdp_is_reproducible_from_any_seed_form():
    a = bk.examples.random_mdp(500, 3, 4, seed=5)
    assert bk.examples.random_mdp(500, 3, 4, seed=np.random.SeedSequence(5)) == a
    assert bk.examples.random_mdp(500, 3, 4, seed=6) != a
    assert not a.T.data.flags.writeable  # the model took the generated arrays without a copy


def _bad_rows(lo, hi):
    T = sp.csr_array(np.full(((hi - lo) * 2, 4), 0.3))  # rows sum to 1.2
    return T, np.zeros((hi - lo, 2))


def test_sharded_model_validates_its_arguments_and_blocks():
    with pytest.raises(ValueError, match=r"gamma must be in \[0, 1\) for a sharded model"):
        ShardedMDP(4, 2, 1.0, _bad_rows, 2)
    with pytest.raises(ValueError, match=r"blocks must be an integer in 1..4"):
        ShardedMDP(4, 2, 0.9, _bad_rows, 5)
    with pytest.raises(ValueError, match="block boundaries must rise strictly from 0 to n_states = 4"):
        ShardedMDP(4, 2, 0.9, _bad_rows, [0, 3, 2, 4])
    with pytest.raises(TypeError, match="build_block must be callable"):
        ShardedMDP(4, 2, 0.9, None, 2)  # type: ignore[arg-type]
    model = ShardedMDP(4, 2, 0.9, _bad_rows, [0, 1, 4])
    assert model.blocks == ((0, 1), (1, 4))
    with pytest.raises(
        ValueError, match=r"build_block\(0, 1\): T\[state 0, action 0, :\] sums to 1.2, not 1"
    ):
        model.gather()
    with pytest.raises(AttributeError, match="immutable"):
        model.gamma = 0.5
    with pytest.raises(ValueError, match="workers and address apply to backend='ray' only"):
        bk.value_iteration(bk.examples.robot_line(), workers=2)


@pytest.mark.ray
@pytest.mark.xdist_group("ray")
@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")
def test_value_iteration_on_ray_matches_the_local_solve():
    ray = pytest.importorskip("ray", reason="the Ray backend needs Ray: pip install 'bellkit[ray]'")
    assert not ray.is_initialized()
    sharded = ShardedMDP.random(60_000, 3, 6, seed=2, gamma=0.97, blocks=5)
    local = bk.value_iteration(sharded.gather(), tol=1e-9)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        on_ray = bk.value_iteration(sharded, tol=1e-9, workers=2)
        assert ray.is_initialized()  # a running cluster is joined, not shut down
        assert on_ray.converged and on_ray.iterations == local.iterations and on_ray.stopping_rule == "span"
        assert np.abs(on_ray.V - local.V).max() <= 1e-9
        np.testing.assert_array_equal(on_ray.policy, local.policy)
        assert on_ray.error_bound == pytest.approx(local.error_bound, rel=1e-6)
        # A local FiniteMDP is split into blocks and shipped; the sup-norm rule works the same way.
        small = bk.examples.random_mdp(3000, 2, 4, seed=1, gamma=0.9)
        sup = bk.value_iteration(small, tol=1e-8, stopping="sup", backend="ray", workers=2)
        np.testing.assert_allclose(sup.V, bk.value_iteration(small, tol=1e-8, stopping="sup").V, atol=1e-12)
    finally:
        ray.shutdown()
    with pytest.raises(ValueError, match="without terminal states"):
        bk.value_iteration(bk.examples.gridworld_4x4(), backend="ray")
    with pytest.raises(ValueError, match="record=True"):
        bk.value_iteration(sharded, record=True)
