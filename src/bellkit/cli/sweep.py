"""``bellkit sweep SWEEP.toml``: a grid of configurations x seeds, stored run by run, with statistics."""

from __future__ import annotations

import argparse
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from bellkit._files import read_text
from bellkit.cli.output import atomic_output, check_output, console, emit_json, print_table, show_progress
from bellkit.specs import check_number

_KEYS = {"name", "algorithm", "env", "seeds", "root_seed", "metric", "grid", "fixed", "env_kwargs", "policy"}


def add_parser(sub: Any) -> None:
    """Register ``sweep``."""
    p = sub.add_parser(
        "sweep",
        help="run a grid of configurations x seeds locally or on Ray; every run is stored at once",
        description=__doc__,
    )
    p.add_argument("file", metavar="SWEEP.toml", help="the sweep (see examples/sweeps/)")
    p.add_argument("--backend", choices=["local", "ray"], default="local")
    p.add_argument(
        "--address", default=None, help="Ray: 'auto' or ray://HOST:10001 (default: start a local cluster)"
    )
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: CPU count)")
    p.add_argument("--db", default=None, help="results file (default: SWEEP.sqlite beside the TOML)")
    p.add_argument(
        "--resume", action="store_true", help="skip the runs already committed to the results file"
    )
    p.add_argument("--retry-failed", action="store_true", help="with --resume, run failed runs again")
    p.add_argument("--max-retries", type=int, default=1, help="further attempts for a failed run (default 1)")
    p.add_argument("--seed", type=int, default=None, help="root seed (overrides the file's root_seed)")
    p.add_argument("--seeds", type=int, default=None, help="number of seeds (overrides the file's seeds)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a [fixed] option, e.g. --set steps=2000 (repeatable; for a quick try of a file)",
    )
    p.add_argument("--plot", metavar="DIR", default=None, help="write IQM bars and learning curves there")
    p.add_argument("--export", metavar="FILE", default=None, help="also write the runs to .csv or .parquet")
    p.add_argument("--format", choices=["table", "json"], default="table")
    p.set_defaults(run=run)


def load_spec(path: str | Path) -> dict[str, Any]:
    """Read and check a sweep file.

    Raises:
        ValueError: For a missing file, bad TOML, unknown keys or missing ``algorithm``/``env``/``grid``.
    """
    p = Path(path)
    text = read_text(p, "sweep file")
    try:
        spec = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{p}: not valid TOML ({exc})") from exc
    unknown = sorted(set(spec) - _KEYS)
    if unknown:
        raise ValueError(f"{p}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(_KEYS))}")
    for key in ("algorithm", "env", "grid"):
        if key not in spec:
            raise ValueError(f"{p}: missing {key!r}")
    if not isinstance(spec["grid"], dict) or not spec["grid"]:
        raise ValueError(f"{p}: 'grid' must be a table of lists, e.g. [grid] alpha = [0.1, 0.5]")
    spec.setdefault("name", p.stem)
    spec.setdefault("seeds", 5)
    spec.setdefault("root_seed", 0)
    spec.setdefault("fixed", {})
    return spec


def _metric(spec: dict[str, Any], records: Any) -> str:
    if "metric" in spec:
        return str(spec["metric"])
    for r in records:
        if r.status == "ok" and r.metrics:
            return str(next(iter(r.metrics)))
    return ""


def run(args: argparse.Namespace) -> int:
    """Entry point of ``bellkit sweep``."""
    from bellkit.experiments import sweep
    from bellkit.experiments.tasks import make_task

    spec = load_spec(args.file)
    task = make_task(
        spec["algorithm"],
        spec["env"],
        env_kwargs=spec.get("env_kwargs", {}),
        policy=spec.get("policy", "eps:0.1"),
    )
    if "metric" in spec and spec["metric"] not in task.metrics:
        raise ValueError(
            f"{args.file}: unknown metric {spec['metric']!r} for {spec['algorithm']}; "
            f"known: {', '.join(task.metrics)}"
        )
    check_output(args.export, "--export")
    if args.export and Path(args.export).suffix not in (".csv", ".parquet"):
        raise ValueError(f"--export writes .csv or .parquet, not {args.export!r}")
    if args.plot and Path(args.plot).exists() and not Path(args.plot).is_dir():
        raise ValueError(f"--plot {args.plot!r} is a file; it names the folder for the figures")
    fixed = {**spec["fixed"], **_overrides(args.set)}
    if args.seeds is not None:
        check_number("--seeds", args.seeds, low=1, integer=True)
        spec["seeds"] = args.seeds
    grid = [{**fixed, **cfg} for cfg in _product(spec["grid"])]
    db = args.db or str(Path(args.file).with_suffix(".sqlite"))
    check_output(db, "--db")
    res = sweep(
        task,
        grid,
        seeds=spec["seeds"],
        backend=args.backend,
        store=db,
        name=spec["name"],
        resume=args.resume,
        retry_failed=args.retry_failed,
        workers=args.workers,
        address=args.address,
        max_retries=args.max_retries,
        seed=spec["root_seed"] if args.seed is None else args.seed,
        progress=show_progress(args.progress),
    )
    metric = _metric(spec, res.records)
    rows = _rows(res, metric, spec)
    if args.export:
        from bellkit.experiments import ResultStore

        with ResultStore(db) as store, atomic_output(args.export) as tmp:
            store.export(tmp, res.name)
    if args.plot:
        _plots(res, rows, metric, Path(args.plot), spec)
    failures = [r for r in res.records if r.status != "ok"]
    if args.format == "json":
        emit_json(
            {
                "sweep": res.name,
                "db": db,
                "metric": metric,
                "ran": res.ran,
                "runs": len(res.records),
                "failed": len(failures),
                "seconds": res.seconds,
                "configs": rows,
            }
        )
        return 0 if not failures else 1
    _print(res, rows, metric, db, spec)
    return 0 if not failures else 1


def _rows(res: Any, metric: str, spec: dict[str, Any]) -> list[dict[str, Any]]:
    """Per configuration: its grid values, how many runs went well or failed, the mean and IQM intervals."""
    from bellkit.experiments import aggregate
    from bellkit.experiments.grid import config_label

    rows = []
    scores_of = res.scores(metric)
    for cfg, runs in res.by_config():
        label = config_label(cfg)
        scores = scores_of[label]
        shown = {k: v for k, v in cfg.items() if k in spec["grid"]}
        n_failed = sum(1 for r in runs if r.status != "ok")
        row: dict[str, Any] = {"config": shown, "label": label, "ok": int(scores.size), "failed": n_failed}
        finite = scores[np.isfinite(scores)]
        if finite.size >= 2:
            for stat in ("mean", "iqm"):
                iv = aggregate(finite, stat)
                row[stat] = [iv.value, iv.low, iv.high]
        elif finite.size == 1:
            row["mean"] = row["iqm"] = [float(finite[0]), math.nan, math.nan]
        rows.append(row)
    return rows


def _overrides(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        try:
            out[key.strip()] = tomllib.loads(f"v = {value.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            out[key.strip()] = value.strip()  # a bare word: a string
    return out


def _product(grid: dict[str, Any]) -> list[dict[str, Any]]:
    from bellkit.experiments.grid import expand_grid

    return expand_grid({k: v if isinstance(v, list) else [v] for k, v in grid.items()})


def _fmt(iv: list[float] | None) -> str:
    if iv is None:
        return "-"
    v, lo, hi = iv
    if math.isnan(lo):
        return f"{v:.4g}"
    return f"{v:.4g} [{lo:.4g}, {hi:.4g}]"


def _print(res: Any, rows: list[dict[str, Any]], metric: str, db: str, spec: dict[str, Any]) -> None:

    from bellkit.experiments.grid import config_label

    out = console()
    print_table(
        f"sweep {res.name}: {spec['algorithm']} on {spec['env']}, {metric} across seeds",
        ("config", "runs ok", "failed", "mean [95% CI]", "IQM [95% CI]"),
        (
            (
                config_label(r["config"]),
                str(r["ok"]),
                str(r["failed"]),
                _fmt(r.get("mean")),
                _fmt(r.get("iqm")),
            )
            for r in rows
        ),
        left=("config",),
        out=out,
    )
    skipped = len(res.records) - res.ran
    out.print(
        f"{res.ran} runs in {res.seconds:.1f} s"
        + (f" ({skipped} already in the store)" if skipped > 0 else "")
        + f"; results in {db}"
    )
    for r in res.failed[:3]:
        last = r.error.strip().splitlines()[-1] if r.error else "failed"
        out.print(f"[red]failed[/red] {r.config} seed {r.seed}: {last}")


def _plots(res: Any, rows: list[dict[str, Any]], metric: str, folder: Path, spec: dict[str, Any]) -> None:
    from bellkit.experiments.grid import config_label
    from bellkit.plot import plot_curves, plot_interval_bars

    folder.mkdir(parents=True, exist_ok=True)
    have = [r for r in rows if "iqm" in r]
    if have:
        labels = [config_label(r["config"]) for r in have]
        vals, lows, highs = ([r["iqm"][i] for r in have] for i in range(3))
        lows = [v if math.isnan(lo) else lo for v, lo in zip(vals, lows, strict=True)]
        highs = [v if math.isnan(hi) else hi for v, hi in zip(vals, highs, strict=True)]
        plot_interval_bars(
            labels, vals, lows, highs, folder / "iqm.png", f"{res.name}: IQM of {metric}", metric
        )
    names = sorted({name for r in res.records for name in r.curves})
    for name in names:
        curves = res.curves(name)
        if curves:
            width = min(c.shape[1] for c in curves.values())
            x = np.arange(1, width + 1)
            shown = {
                config_label({k: v for k, v in cfg.items() if k in spec["grid"]}): c[:, :width]
                for cfg, c in zip(res.configs, curves.values(), strict=False)
            }
            plot_curves(x, shown, folder / f"curve-{name}.png", f"{res.name}: {name}", name)
