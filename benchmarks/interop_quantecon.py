"""``to_quantecon``, ``from_quantecon`` and ``to_pymdptoolbox`` against the peers themselves (not a timing).

Run in the benchmark environment, which has QuantEcon and pymdptoolbox (``make bench-interop``)::

    .bench-venv/bin/python benchmarks/interop_quantecon.py

1. Every built-in model (gamma < 1; at gamma = 1 with 0.95), in each form ``to_quantecon`` gives,
   is solved by QuantEcon's ``DiscreteDP.solve("policy_iteration")`` and by bellkit's
   ``policy_iteration``; ``V`` and the policy must agree (ties aside: the values of the two
   policies must agree).
2. The same models without action masks through ``to_pymdptoolbox`` and pymdptoolbox's
   ``PolicyIteration``.
3. QuantEcon's own models in both its forms (``DiscreteDP.to_sa_pair_form``) read back with
   ``from_quantecon`` from the DiscreteDP's attributes: bellkit's solution must equal QuantEcon's.

Exits 1 on any disagreement.
"""

from __future__ import annotations

import sys
import warnings

import numpy as np

import bellkit as bk
from bellkit.mdp.registry import resolve

MODELS = ["robot-line", "gridworld-5x5", "gridworld-4x4", "gambler", "mdptoolbox-small", "random:60x3x5"]


def _agree(name: str, mdp: bk.FiniteMDP, v: np.ndarray, sigma: np.ndarray) -> bool:
    ours = bk.policy_iteration(mdp)
    same_v = np.allclose(v, ours.V, rtol=1e-8, atol=1e-8)
    theirs = bk.evaluate_policy(mdp, np.asarray(sigma, dtype=np.int64))
    same_policy_value = np.allclose(theirs, ours.V, rtol=1e-8, atol=1e-8)
    ok = bool(same_v and same_policy_value)
    print(f"{'ok  ' if ok else 'FAIL'} {name}: max |V - V_bk| = {np.abs(v - ours.V).max():.2e}")
    return ok


def main() -> int:
    import mdptoolbox.mdp
    from quantecon.markov import DiscreteDP

    results = []
    for name in MODELS:
        mdp = resolve(name, seed=0).mdp
        if mdp.gamma >= 1:
            mdp = mdp.replace(gamma=0.95)
        for form in ("product", "pairs"):
            res = DiscreteDP(*mdp.to_quantecon(form=form)).solve("policy_iteration")
            results.append(_agree(f"{name}, QuantEcon {form} form", mdp, res.v, res.sigma))
        if mdp.allowed is None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                pi = mdptoolbox.mdp.PolicyIteration(*mdp.to_pymdptoolbox())
                pi.run()
            results.append(_agree(f"{name}, pymdptoolbox", mdp, np.asarray(pi.V), np.asarray(pi.policy)))
    R = np.array([[5, 10], [-1, -np.inf]])
    Q = np.array([[[0.5, 0.5], [0, 1]], [[0, 1], [0, 1]]])
    product = DiscreteDP(R, Q, 0.95)
    pairs = product.to_sa_pair_form()
    read_back = {
        "Puterman 3.1": (product, bk.FiniteMDP.from_quantecon(product.R, product.Q, product.beta)),
        "Puterman 3.1 pairs": (
            pairs,
            bk.FiniteMDP.from_quantecon(pairs.R, pairs.Q, pairs.beta, pairs.s_indices, pairs.a_indices),
        ),
    }
    for label, (ddp, mdp) in read_back.items():
        res = ddp.solve("policy_iteration")
        results.append(_agree(f"{label}, read back", mdp, res.v, res.sigma))
    print(f"{sum(results)}/{len(results)} agree")
    return 0 if all(results) else 1


if __name__ == "__main__":
    sys.exit(main())
