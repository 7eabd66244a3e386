import json

import pytest

pytest.importorskip("jax", reason="bellkit dqn needs JAX: pip install 'bellkit[deep]'")

FAST = "hidden_sizes=32,batch_size=32,buffer_size=2000,learning_starts=200,train_freq=4,gradient_steps=1"


def test_train_save_eval_round_trip(cli, tmp_path):
    model = tmp_path / "cp.safetensors"
    code, out, err = cli(
        "dqn",
        "train",
        "CartPole-v1",
        "--steps",
        "1500",
        "--config",
        FAST,
        "--save",
        str(model),
        "--eval-episodes",
        "3",
        "--format",
        "json",
        "--no-progress",
        "--log-dir",
        str(tmp_path / "log"),
    )
    assert code == 0, err
    report = json.loads(out)
    assert report["steps"] == 1500 and report["config"]["hidden_sizes"] == [32]
    trained = report["eval"]["0"]["mean"]
    code, out, err = cli("dqn", "eval", str(model), "--episodes", "3", "--format", "json")
    assert code == 0, err
    assert json.loads(out)["mean"] == trained  # the same greedy policy on the same resets
    assert (tmp_path / "log" / "progress.csv").exists()


def test_checkpoint_and_resume(cli, tmp_path):
    ckpt = tmp_path / "run.ckpt"
    args = [
        "dqn",
        "train",
        "CartPole-v1",
        "--config",
        FAST,
        "--no-progress",
        "--eval-episodes",
        "2",
        "--format",
        "json",
    ]
    code, out, err = cli(*args, "--steps", "1200", "--checkpoint", str(ckpt), "--checkpoint-every", "400")
    assert code == 0, err
    assert ckpt.exists()
    first = json.loads(out)["eval"]["0"]["mean"]
    code, out, err = cli(*args, "--steps", "1200", "--resume", str(ckpt))
    assert code == 0, err  # the run had reached its total: the resumed agent is the trained one
    assert json.loads(out)["eval"]["0"]["mean"] == first
    code, _, err = cli(*args, "--steps", "5000", "--resume", str(ckpt))
    assert code == 2 and "total_steps = 1200" in err


def test_compiled_many_seeds_table(cli):
    code, out, err = cli(
        "dqn",
        "train",
        "CartPole-v1",
        "--compiled",
        "--seeds",
        "2",
        "--steps",
        "1024",
        "--config",
        FAST,
        "--eval-episodes",
        "2",
    )
    assert code == 0, err
    assert "DQN on CartPole-v1" in out and out.count("\n") >= 6


def test_rl_zoo_hyperparameters_and_bad_input(cli):
    code, _, err = cli("dqn", "train", "LunarLander-v3", "--rl-zoo")
    assert code == 2 and "no RL-Zoo hyperparameters for 'LunarLander-v3'" in err
    code, _, err = cli("dqn", "train", "CartPole-v1", "--config", "batch_size=-3", "--steps", "100")
    assert code == 2 and "batch_size must be a positive integer, got -3" in err
    code, _, err = cli("dqn", "train", "CartPole-v1", "--config", "learning_rat=1", "--steps", "100")
    assert code == 2 and "learning_rat" in err
    code, _, err = cli("dqn", "eval", "missing.safetensors")
    assert code == 2 and "missing.safetensors" in err


def test_ablation_small(cli, tmp_path):
    plot = tmp_path / "ablation.png"
    code, out, err = cli(
        "dqn",
        "ablation",
        "CartPole-v1",
        "--seeds",
        "2",
        "--steps",
        "2000",
        "--plot",
        str(plot),
        "--format",
        "json",
    )
    assert code == 0, err
    report = json.loads(out)
    assert set(report["variants"]) == {"neither", "replay", "replay+target"}
    assert plot.stat().st_size > 10_000


def test_presets_and_config_fields_of_the_tricks(cli, tmp_path):
    model = tmp_path / "boot.safetensors"
    code, out, err = cli(
        "dqn", "train", "bellkit/DeepSea-v0", "--preset", "bootstrapped", "--config", FAST + ",ensemble=3",
        "--steps", "400", "--eval-episodes", "1", "--format", "json", "--no-progress", "--save", str(model),
    )  # fmt: skip
    assert code == 0, err
    report = json.loads(out)
    assert report["config"]["ensemble"] == 3 and report["config"]["prior_scale"] == 3.0
    code, out, err = cli("dqn", "eval", str(model), "--episodes", "1", "--format", "json")
    assert code == 0, err
    assert json.loads(out)["mean"] == report["eval"]["0"]["mean"]
    code, out, err = cli(
        "dqn", "train", "Acrobot-v1", "--compiled", "--config", FAST + ",distributional=c51,prioritized=true",
        "--steps", "300", "--eval-episodes", "1", "--format", "json",
    )  # fmt: skip
    assert code == 0, err
    report = json.loads(out)
    assert report["config"]["distributional"] == "c51" and report["config"]["prioritized"] is True
    (row,) = report["eval"].values()  # one run, its seed spawned from --seed 0
    assert -500.0 <= row["mean"] <= 0.0  # Acrobot's returns: -1 a step, at most 500


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--preset", "rainbow"], "unknown DQN preset 'rainbow'; known: dqn, double, c51"),
        (["--config", "prioritized=maybe"], "prioritized must be true or false, got 'maybe'"),
        (["--config", "distributional=iqn"], "distributional must be 'none', 'c51' or 'qr'"),
        (["--preset", "c51", "--config", "ensemble=4"], "ensemble = 4 needs distributional = 'none'"),
    ],
)
def test_bad_presets_and_trick_values_are_one_line_errors(cli, args, message):
    code, out, err = cli("dqn", "train", "CartPole-v1", "--steps", "10", *args)
    assert code == 2 and out == ""
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
