"""The names DESIGN.md's contract promises, reachable from a fresh interpreter."""

import subprocess
import sys

CONTRACT = """
import bellkit as bk
from bellkit import bandits
names = [bk.FiniteMDP, bk.FiniteMDP.from_function, bk.FiniteMDP.from_gymnasium, bk.FiniteMDP.load,
         bk.examples.robot_line, bk.examples.gridworld_5x5, bk.examples.gridworld_4x4, bk.examples.gambler,
         bk.examples.car_rental, bk.examples.random_mdp, bk.value_iteration, bk.policy_iteration,
         bk.modified_policy_iteration, bk.linear_programming, bk.evaluate_policy, bk.backward_induction,
         bk.collect, bk.estimate_mdp, bk.q_learning, bk.sarsa, bk.expected_sarsa, bk.double_q_learning,
         bandits.BernoulliBandit, bandits.GaussianBandit, bandits.Testbed, bandits.EpsilonGreedy, bandits.UCB1,
         bandits.KLUCB, bandits.ThompsonSampling, bandits.EXP3, bandits.GradientBandit, bandits.simulate,
         bandits.LinUCB, bandits.LinearThompson, bandits.SupervisedBandit,
         bk.DQN, bk.DQNConfig, bk.DQN.load, bk.DQN.resume, bk.deep.train_many]
missing = [n for n in bk.__all__ if not hasattr(bk, n)]
assert not missing, missing
for sub in ("tabular", "estimation", "bandits", "experiments", "planning", "mdp", "examples", "deep"):
    getattr(bk, sub)
print("ok", len(names))
"""


def test_contract_names_exist_in_a_fresh_interpreter():
    out = subprocess.run([sys.executable, "-c", CONTRACT], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok")


def test_import_is_lazy():
    code = "import sys, bellkit; print(sorted(m for m in ('numba', 'gymnasium', 'matplotlib', 'scipy.optimize', 'jax') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
