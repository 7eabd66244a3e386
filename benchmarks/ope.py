"""Off-policy evaluation (issue 26): OBP's synthetic example, digits, speed at 10^6 rounds, MDP OPE.

Parts (``--parts``, comma-separated):

``obp``
    Open Bandit Pipeline's synthetic example (``examples/synthetic``: ``--runs`` runs of
    ``--rounds`` rounds, 30 actions, 5 features, beta = -3; the evaluation policy from
    ``IPWLearner`` with a logistic regression, C = 100, on a second sample; the reward model a
    logistic regression on ``[x, one_hot(a)]``, 3-fold cross-fitted; Switch-DR and DRos tuned by
    SLOPE over 10, 50, ..., 10^4, inf). Three rows: OBP itself (when ``obp`` imports: this
    script then runs in the benchmark venv), bellkit on OBP's own arrays (the same data, policy
    and reward model, so any difference is the estimators'), and bellkit's own pipeline
    (``SyntheticBanditProblem``, ``ipw_learner``, the ridge reward model, 3 folds), with the
    published row beside them. Cells: mean relative error over runs with a 95% t interval.
``digits``
    The multi-class reduction on scikit-learn's digits (``multiclass_logged_data``), ``--runs``
    seeds: each estimator's relative error.
``speed``
    10^6 logged rounds, 10 actions: seconds per estimator (value and interval) given the reward
    model's predictions, median of ``--reps``, beside OBP's ``estimate_policy_value`` on the same
    arrays when obp imports; the ridge fit and the balancing classifier are timed apart.
``mdp``
    After Voloshin et al. (2019): behaviour epsilon-greedy (0.3) on a weaker policy (greedy on
    the uniform policy's Q), evaluation pi*, n = 10, 100, 1000 episodes, ``--datasets`` datasets
    each, on robot-line, FrozenLake, Taxi and RiverSwim; RMSE and bias against the exact H-step
    value. ``--plot`` draws RMSE against n on log-log axes.

Results go to ``--json`` (JSON lines, appended) and stdout (Markdown tables).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from bellkit import bandits as b
from bellkit import ope
from bellkit.ope import bandit
from bellkit.stats import mean_interval

OBP_PUBLISHED = {
    "dm": 0.074390,
    "ipw": 0.009481,
    "snipw": 0.006665,
    "dr": 0.006175,
    "sndr": 0.006118,
    "switch-dr": 0.006175,
    "dros": 0.021951,
}
OBP_SET = list(OBP_PUBLISHED)
EXTRA = ["sg-ipw", "sg-dr", "bipw"]
GRID = [10, 50, 100, 500, 1000, 5000, 10000, np.inf]


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    info = Path("/proc/cpuinfo")
    if info.exists():
        names = [
            line.split(":", 1)[1].strip()
            for line in info.read_text().splitlines()
            if line.startswith("model name")
        ]
        cpu = names[0] if names else cpu
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def _emit(path: str | None, record: dict[str, Any]) -> None:
    if path:
        with open(path, "a") as fh:
            fh.write(json.dumps(record) + "\n")


def _cell(xs: list[float]) -> str:
    m, h = mean_interval(np.asarray(xs))
    return f"{float(m):.4f} ± {float(h):.4f}"


def _have_obp() -> bool:
    try:
        import obp  # noqa: F401
    except ImportError:
        return False
    return True


# ---------------------------------------------------------------------- OBP's synthetic example
def _obp_run(i: int, n: int, A: int, d: int, beta: float) -> dict[str, Any]:
    """One run of OBP's own example, and its arrays for bellkit."""
    from obp.dataset import SyntheticBanditDataset, logistic_reward_function
    from obp.ope import (
        DirectMethod,
        DoublyRobust,
        DoublyRobustWithShrinkageTuning,
        InverseProbabilityWeighting,
        OffPolicyEvaluation,
        RegressionModel,
        SelfNormalizedDoublyRobust,
        SelfNormalizedInverseProbabilityWeighting,
        SwitchDoublyRobustTuning,
    )
    from obp.policy import IPWLearner
    from sklearn.linear_model import LogisticRegression

    lr = dict(max_iter=10000, C=100, random_state=12345)
    ds = SyntheticBanditDataset(
        n_actions=A, dim_context=d, reward_function=logistic_reward_function, beta=beta, random_state=i
    )
    train, test = ds.obtain_batch_bandit_feedback(n_rounds=n), ds.obtain_batch_bandit_feedback(n_rounds=n)
    learner = IPWLearner(n_actions=A, base_classifier=LogisticRegression(**lr))
    learner.fit(
        context=train["context"], action=train["action"], reward=train["reward"], pscore=train["pscore"]
    )
    action_dist = learner.predict_proba(context=test["context"])
    reg = RegressionModel(n_actions=A, action_context=ds.action_context, base_model=LogisticRegression(**lr))
    q_hat = reg.fit_predict(
        context=test["context"], action=test["action"], reward=test["reward"], n_folds=3, random_state=12345
    )
    estimators = [
        DirectMethod(),
        InverseProbabilityWeighting(),
        SelfNormalizedInverseProbabilityWeighting(),
        DoublyRobust(),
        SelfNormalizedDoublyRobust(),
        SwitchDoublyRobustTuning(lambdas=GRID),
        DoublyRobustWithShrinkageTuning(lambdas=GRID),
    ]
    values = OffPolicyEvaluation(bandit_feedback=test, ope_estimators=estimators).estimate_policy_values(
        action_dist=action_dist, estimated_rewards_by_reg_model=q_hat
    )
    truth = ds.calc_ground_truth_policy_value(
        expected_reward=test["expected_reward"], action_dist=action_dist
    )
    names = dict(zip(["dm", "ipw", "snipw", "dr", "sndr", "switch-dr", "dros"], values.values(), strict=True))
    return {
        "truth": float(truth),
        "obp": names,
        "test": test,
        "action_dist": action_dist[:, :, 0],
        "q_hat": q_hat[:, :, 0],
        "delta": float(estimators[-1].delta),  # SLOPE's delta: 0.05 in OBP 0.5.2, 0.1 in 0.5.7
    }


def part_obp(args: argparse.Namespace) -> None:
    peer = _have_obp()
    version = __import__("obp").__version__ if peer else "-"
    own_row, peer_row, same_row = "bellkit", f"OBP {version}", f"bellkit on OBP {version}'s arrays"
    rows: dict[str, dict[str, list[float]]] = {peer_row: {}, same_row: {}, own_row: {}}
    agreement: dict[str, float] = {}
    if not peer:
        print("obp does not import here: its row and the same-arrays row are left out (see --help)")
    A, d, beta, n = 30, 5, args.beta, args.rounds
    for i in range(args.runs):
        t0 = time.perf_counter()
        if peer:
            run = _obp_run(i, n, A, d, beta)
            test = run["test"]
            same = ope.evaluate(
                {k: test[k] for k in ("action", "reward", "pscore", "context")} | {"n_actions": A},
                run["action_dist"],
                OBP_SET,
                reward_model=run["q_hat"],
                slope_delta=run["delta"],
            )
            for k in OBP_SET:
                rows[peer_row].setdefault(k, []).append(ope.relative_error(run["obp"][k], run["truth"]))
                rows[same_row].setdefault(k, []).append(ope.relative_error(same[k], run["truth"]))
                agreement[k] = max(agreement.get(k, 0.0), abs(same[k].value - run["obp"][k]))
        problem = ope.SyntheticBanditProblem(A, d, beta, seed=i)
        train, test_b = (
            problem.sample(n, seed=np.random.SeedSequence([i, 0])),
            problem.sample(n, seed=np.random.SeedSequence([i, 1])),
        )
        pi = ope.ipw_learner(train, test_b.context)
        truth = test_b.truth(pi)
        own = ope.evaluate(test_b, pi, OBP_SET + EXTRA, seed=i, folds=3)
        for k, e in own.items():
            rows[own_row].setdefault(k, []).append(ope.relative_error(e, truth))
        print(f"run {i}: {time.perf_counter() - t0:.1f} s", flush=True)
    cols = OBP_SET + EXTRA
    print(
        f"\nOBP's synthetic example: {args.runs} runs x {n} rounds, {A} actions, {d} features, beta = {beta}"
    )
    print("mean relative error over runs ± 95% t interval\n")
    print("| row | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    print(
        "| OBP published | "
        + " | ".join(f"{OBP_PUBLISHED[k]:.4f}" if k in OBP_PUBLISHED else "-" for k in cols)
        + " |"
    )
    for name, row in rows.items():
        if row:
            print(f"| {name} | " + " | ".join(_cell(row[k]) if k in row else "-" for k in cols) + " |")
    if agreement:
        print(
            "\nlargest |bellkit - OBP| on the same arrays: "
            + ", ".join(f"{k} {v:.2g}" for k, v in agreement.items())
        )
    _emit(
        args.json,
        {
            "part": "obp",
            "runs": args.runs,
            "rounds": n,
            "beta": beta,
            "rows": rows,
            "agreement": agreement,
            "machine": _machine(),
        },
    )


# ---------------------------------------------------------------------- digits
def part_digits(args: argparse.Namespace) -> None:
    digits = b.digits_bandit()
    specs = OBP_SET + EXTRA
    errs: dict[str, list[float]] = {}
    for seed in range(args.runs):
        log, pi_e, truth = ope.multiclass_logged_data(digits.X, digits.y, seed=seed)
        out = ope.evaluate(log, pi_e, specs, seed=seed, folds=3)
        for k, e in out.items():
            errs.setdefault(k, []).append(ope.relative_error(e, truth))
    print(f"\ndigits as logged data ({args.runs} seeds; alpha_b 0.8, alpha_e 0.9, 70% logged)\n")
    print("| " + " | ".join(specs) + " |")
    print("|---" * len(specs) + "|")
    print("| " + " | ".join(_cell(errs[k]) for k in specs) + " |")
    _emit(args.json, {"part": "digits", "runs": args.runs, "errors": errs, "machine": _machine()})


# ---------------------------------------------------------------------- speed
def part_speed(args: argparse.Namespace) -> None:
    n, A = args.speed_rounds, 10
    data = ope.synthetic_logged_data(n, A, 5, beta=-1.0, seed=0)
    pi = ope.synthetic.softmax(2.0 * data.expected_reward)
    t = time.perf_counter()
    q_hat = ope.RidgeRewardModel().fit_predict(data.context, data.action, data.reward, A, data.context, n)
    fit = time.perf_counter() - t
    peer = _have_obp()
    specs = [
        "dm",
        "ipw",
        "ipw:100",
        "snipw",
        "dr",
        "sndr",
        "switch-dr:100",
        "dros:100",
        "switch-dr",
        "dros",
        "sg-ipw",
        "sg-dr",
    ]
    print(f"\n{n:,} rounds, {A} actions; ridge fit {fit:.2f} s; median of {args.reps}")
    print("| estimator | bellkit s (value + interval) | OBP s (value) | OBP / bellkit |")
    print("|---|---|---|---|")
    records = []
    for spec in specs:
        times = []
        for _ in range(args.reps):
            t = time.perf_counter()
            ope.evaluate(data, pi, [spec], reward_model=q_hat)
            times.append(time.perf_counter() - t)
        ours = float(np.median(times))
        theirs = _obp_time(spec, data, pi, q_hat, args.reps) if peer else None
        ratio = f"{theirs / ours:.1f}x" if theirs else "-"
        print(f"| {spec} | {ours:.3f} | {'-' if theirs is None else f'{theirs:.3f}'} | {ratio} |", flush=True)
        records.append({"spec": spec, "bellkit_s": ours, "obp_s": theirs})
    t = time.perf_counter()
    ope.evaluate(data, pi, ["bipw"], seed=0)
    bal = time.perf_counter() - t
    print(f"| bipw (with its classifier fit) | {bal:.2f} | - | - |")
    _emit(
        args.json,
        {
            "part": "speed",
            "rounds": n,
            "ridge_fit_s": fit,
            "bipw_s": bal,
            "records": records,
            "machine": _machine(),
        },
    )


def _obp_time(spec: str, data: Any, pi: Any, q_hat: Any, reps: int) -> float | None:
    from obp import ope as o

    name, _, arg = spec.partition(":")
    lam = float(arg) if arg else None
    make = {
        "dm": lambda: o.DirectMethod(),
        "ipw": lambda: o.InverseProbabilityWeighting(lambda_=lam) if lam else o.InverseProbabilityWeighting(),
        "snipw": lambda: o.SelfNormalizedInverseProbabilityWeighting(),
        "dr": lambda: o.DoublyRobust(),
        "sndr": lambda: o.SelfNormalizedDoublyRobust(),
        "switch-dr": lambda: (
            o.SwitchDoublyRobust(lambda_=lam) if lam else o.SwitchDoublyRobustTuning(lambdas=GRID)
        ),
        "dros": lambda: (
            o.DoublyRobustWithShrinkage(lambda_=lam)
            if lam
            else o.DoublyRobustWithShrinkageTuning(lambdas=GRID)
        ),
        "sg-ipw": lambda: o.SubGaussianInverseProbabilityWeightingTuning(lambdas=list(bandit._SG_GRID)),
        "sg-dr": lambda: o.SubGaussianDoublyRobustTuning(lambdas=list(bandit._SG_GRID)),
    }
    if name not in make:
        return None
    kwargs = dict(
        reward=data.reward,
        action=data.action,
        pscore=data.pscore,
        action_dist=pi[:, :, None],
        estimated_rewards_by_reg_model=q_hat[:, :, None],
        position=np.zeros(data.n_rounds, dtype=int),
    )
    times = []
    for _ in range(reps):
        est = make[name]()
        t = time.perf_counter()
        est.estimate_policy_value(**kwargs)
        times.append(time.perf_counter() - t)
    return float(np.median(times))


# ---------------------------------------------------------------------- MDP OPE
MDP_ENVS = {  # name: (gamma, horizon)
    "robot-line": (0.9, 30),
    "FrozenLake-v1": (0.95, 50),
    "Taxi-v4": (0.95, 100),
    "riverswim": (0.95, 20),
}
MDP_SPECS = ["is", "wis", "pdis", "pdwis", "dr", "wdr", "magic", "fqe", "model-based", "model-based:0"]


def part_mdp(args: argparse.Namespace) -> dict[str, Any]:
    import bellkit as bk
    from bellkit import ope as mope
    from bellkit.mdp.registry import resolve
    from bellkit.planning.evaluation import evaluate_policy

    results: dict[str, Any] = {}
    for env, (gamma, H) in MDP_ENVS.items():
        mdp = resolve(env, gamma=gamma).mdp
        S, A = mdp.n_states, mdp.n_actions
        pi_star = bk.value_iteration(mdp).policy
        uniform = np.full((S, A), 1.0 / A)
        Qu = mdp.R + gamma * mdp.expected_next(evaluate_policy(mdp, uniform))
        weak = np.eye(A)[Qu.argmax(axis=1)]
        mu = (1 - args.epsilon) * weak + args.epsilon * uniform
        truth = mope.true_value(mdp, pi_star, horizon=H)
        results[env] = {"truth": truth, "gamma": gamma, "horizon": H, "S": S, "A": A, "n": {}}
        t0 = time.perf_counter()
        for n in args.episodes:
            errs: dict[str, list[float]] = {k: [] for k in MDP_SPECS}
            for rep in range(args.datasets):
                data = mope.sample_episodes(mdp, mu, n, H, seed=np.random.SeedSequence([n, rep]))
                out = mope.evaluate(
                    data, pi_star, mu, gamma, MDP_SPECS, n_states=S, n_actions=A, horizon=H, n_bootstrap=0
                )
                for k, e in out.items():
                    errs[k].append(e.value - truth)
            results[env]["n"][n] = {
                k: {"rmse": float(np.sqrt(np.mean(np.square(v)))), "bias": float(np.mean(v))}
                for k, v in errs.items()
            }
        print(f"{env}: {time.perf_counter() - t0:.1f} s", flush=True)
    print(
        f"\nMDP OPE after Voloshin et al. (2019): behaviour {args.epsilon}-greedy on a weaker policy, "
        f"evaluation pi*, {args.datasets} datasets each; RMSE (bias) against the exact H-step value\n"
    )
    for env, res in results.items():
        print(
            f"**{env}** (S = {res['S']}, A = {res['A']}, gamma = {res['gamma']}, H = {res['horizon']}, "
            f"truth {res['truth']:.4f})\n"
        )
        print("| n | " + " | ".join(MDP_SPECS) + " |")
        print("|---" * (len(MDP_SPECS) + 1) + "|")
        for n, cells in res["n"].items():
            print(
                f"| {n} | "
                + " | ".join(f"{cells[k]['rmse']:.3g} ({cells[k]['bias']:+.2g})" for k in MDP_SPECS)
                + " |"
            )
        print()
    last = max(args.episodes)
    print(f"relative RMSE (RMSE / |truth|) at n = {last}\n")
    print("| env (S, A, gamma, H) | " + " | ".join(MDP_SPECS) + " |")
    print("|---" * (len(MDP_SPECS) + 1) + "|")
    for env, res in results.items():
        cells = res["n"][last]
        head = f"{env} ({res['S']}, {res['A']}, {res['gamma']}, {res['horizon']})"
        rel = " | ".join(f"{cells[k]['rmse'] / abs(res['truth']):.2g}" for k in MDP_SPECS)
        print(f"| {head} | {rel} |")
    print()
    _emit(
        args.json,
        {
            "part": "mdp",
            "epsilon": args.epsilon,
            "datasets": args.datasets,
            "results": results,
            "machine": _machine(),
        },
    )
    if args.plot:
        _plot(results, args.plot)
    return results


def _plot(results: dict[str, Any], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 3.6))
    for ax, (env, res) in zip(np.atleast_1d(axes), results.items(), strict=True):
        ns = list(res["n"])
        for i, k in enumerate(MDP_SPECS):
            rel = [res["n"][n][k]["rmse"] / abs(res["truth"]) for n in ns]
            style = "--" if k in ("fqe", "model-based:0") else "-"  # the two coincide where all is seen
            ax.plot(ns, rel, style, marker="os^vD<>xP*h"[i], label=k)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(env)
        ax.set_xlabel("episodes n")
    np.atleast_1d(axes)[0].set_ylabel("RMSE / |truth|")
    handles, labels = np.atleast_1d(axes)[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=8)
    fig.tight_layout(rect=(0, 0, 0.9, 1))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--parts", default="obp,digits,speed,mdp")
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--rounds", type=int, default=10_000)
    p.add_argument("--beta", type=float, default=-3.0)
    p.add_argument("--speed-rounds", type=int, default=1_000_000)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--episodes", type=int, nargs="+", default=[10, 100, 1000])
    p.add_argument("--datasets", type=int, default=100)
    p.add_argument("--epsilon", type=float, default=0.3)
    p.add_argument("--json", default=None)
    p.add_argument("--plot", default=None)
    args = p.parse_args()
    print(f"machine: {_machine()}")
    for part in args.parts.split(","):
        {"obp": part_obp, "digits": part_digits, "speed": part_speed, "mdp": part_mdp}[part](args)


if __name__ == "__main__":
    main()
