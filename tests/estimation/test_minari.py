"""Logged data in and out of Minari (the offline extra), built locally: no download."""

import numpy as np
import pytest

import bellkit as bk
from bellkit.estimation import Transitions, estimate_mdp, offline

minari = pytest.importorskip("minari", reason="Minari (the offline extra) is not installed")


@pytest.fixture(autouse=True)
def _datasets_here(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))


def _same(a: Transitions, b: Transitions) -> None:
    for col in ("s", "a", "r", "s_next", "terminated", "truncated", "propensity"):
        assert np.array_equal(getattr(a, col), getattr(b, col)), col


def test_data_collector_gives_the_same_transitions_as_collect():
    policy = bk.estimation.EpsilonGreedyPolicy(np.eye(4)[[1, 2, 1, 0] * 4], 0.3)
    direct = bk.collect("FrozenLake-v1", policy, 800, seed=4)
    dataset = offline.collect_to_minari("FrozenLake-v1", policy, 800, "bk/frozen-eps-v0", seed=4)
    assert dataset.total_steps == 800 and dataset.spec.env_spec.id == "FrozenLake-v1"
    back = Transitions.from_minari("bk/frozen-eps-v0")
    # Minari closes the unfinished last episode as truncated, which collect leaves open
    assert back.truncated[-1] and not direct.truncated[-1] and not direct.terminated[-1]
    _same(back[: len(back) - 1], direct[: len(direct) - 1])
    counts = estimate_mdp(back, 16, 4, 0.9).counts.toarray()
    assert np.array_equal(counts, estimate_mdp(direct, 16, 4, 0.9).counts.toarray())


def test_round_trip_through_minari_keeps_every_column(tmp_path):
    mdp = bk.examples.robot_line()
    data = bk.ope.sample_episodes(mdp, np.full((7, 2), 0.5), 40, 15, seed=0)
    dataset = data.to_minari("bk/robot-v0", n_states=7, n_actions=2, algorithm_name="uniform")
    assert dataset.total_episodes == 40
    back = Transitions.from_minari(dataset)
    _same(back, data)
    assert np.array_equal(back.episode, data.episode)
    # the npz path and the Minari path give the same model counts
    data.save(tmp_path / "d.npz")
    npz = Transitions.load(tmp_path / "d.npz")
    assert np.array_equal(estimate_mdp(npz, 7, 2, 0.9).visits, estimate_mdp(back, 7, 2, 0.9).visits)
    # and OPE reads the propensities from the Minari infos
    pi = bk.value_iteration(mdp).policy
    a = bk.ope.evaluate(back, pi, None, 0.9, ["pdis"], horizon=15)["pdis"]
    b = bk.ope.evaluate(data, pi, np.full((7, 2), 0.5), 0.9, ["pdis"], horizon=15)["pdis"]
    assert a == b


def test_without_propensities_and_without_episode_ids():
    data = Transitions(
        [0, 1, 2, 0], [1, 1, 0, 1], [0.0, 1.0, 0.0, 0.0], [1, 2, 0, 1], [0, 1, 0, 0], [0, 0, 0, 1]
    )
    dataset = data.to_minari("bk/plain-v0")
    back = Transitions.from_minari(dataset)
    assert back.propensity is None and np.array_equal(back.s, data.s) and dataset.total_episodes == 2


def test_refusals():
    data = Transitions([0, 2], [1, 1], [0.0, 1.0], [1, 2], [0, 0], [0, 1])
    with pytest.raises(ValueError, match="row 1: s = 2 does not follow the previous s_next 1"):
        data.to_minari("bk/broken-v0")
    with pytest.raises(ValueError, match=r"must read \[NAMESPACE/\]NAME-vVERSION"):
        data.to_minari("no version")
    ok = Transitions([0], [1], [0.0], [1], [0], [1])
    ok.to_minari("bk/once-v0")
    with pytest.raises(ValueError, match="exists already"):
        ok.to_minari("bk/once-v0")
    with pytest.raises(ValueError, match="no local Minari dataset 'bk/absent-v0'"):
        Transitions.from_minari("bk/absent-v0")
    with pytest.raises(ValueError, match="needs the behaviour's probabilities"):
        offline.collect_to_minari("FrozenLake-v1", lambda s, rng: 0, 10, "bk/callable-v0")


@pytest.mark.parametrize("bad", ["../escape-v0", "a/../b-v0", ".hidden-v0", "/abs/x-v0", "x", "x-v", ""])
def test_ids_cannot_leave_minaris_folder(bad, tmp_path):
    data = Transitions([0], [1], [0.0], [1], [0], [1])
    with pytest.raises(ValueError, match=r"\[NAMESPACE/\]NAME-vVERSION"):
        data.to_minari(bad)
    assert not (tmp_path / "escape-v0").exists()
