"""What a sweep returns: :class:`SweepResult`, the runs as stored, grouped by configuration."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bellkit.experiments.grid import canonical_config, config_label
from bellkit.experiments.store import RunRecord

__all__ = ["SweepResult"]


_HTML_METRICS = 6
"""The most metrics a SweepResult's notebook view has columns for."""


@dataclass(frozen=True)
class SweepResult:
    """The runs of a sweep as stored (including runs committed by earlier, resumed invocations).

    Attributes:
        name: The sweep's name in the store.
        store: Path of the results file.
        records: Every run of the sweep.
        ran: Runs executed by this call (the rest were already committed).
        seconds: Wall time of this call.
        configs: The grid's configurations, in order.
    """

    name: str
    store: Path
    records: tuple[RunRecord, ...]
    ran: int
    seconds: float
    configs: tuple[dict[str, Any], ...] = field(default=())

    def by_config(self) -> list[tuple[dict[str, Any], list[RunRecord]]]:
        """Each configuration (in grid order) with its runs, by seed index: the one grouping of the runs."""
        runs: dict[str, list[RunRecord]] = {}  # one pass over the records, however many configs
        for r in sorted(self.records, key=lambda r: r.seed_index):
            runs.setdefault(canonical_config(r.config), []).append(r)
        configs = self.configs or tuple({canonical_config(r.config): r.config for r in self.records}.values())
        return [(dict(cfg), runs.get(canonical_config(cfg), [])) for cfg in configs]

    @property
    def failed(self) -> list[RunRecord]:
        """Runs whose every attempt failed."""
        return [r for r in self.records if r.status != "ok"]

    def __repr__(self) -> str:
        from bellkit._display import short_repr

        return short_repr(self, ("name", "store", "records", "ran", "seconds"))

    def _repr_html_(self) -> str:
        """The notebook view: the runs, and per configuration each metric's mean and 95% half-width."""
        from html import escape

        from bellkit._display import MAX_ROWS, card, mean_pm, num, table

        ok = [r for r in self.records if r.status == "ok"]
        metrics = sorted({m for r in ok for m in r.metrics})
        shown = metrics[:_HTML_METRICS]
        facts = [
            ("name", escape(self.name)),
            ("store", escape(str(self.store))),
            (
                "runs",
                f"{num(len(self.records))} ({num(self.ran)} run by this call, "
                f"{num(len(self.failed))} failed)",
            ),
            ("seconds", num(self.seconds)),
        ]
        if len(metrics) > len(shown):
            listed = ", ".join(metrics[:MAX_ROWS]) + (", ..." if len(metrics) > MAX_ROWS else "")
            facts.append(("metrics", f"{len(shown)} shown of {len(metrics):,}: {escape(listed)}"))
        groups = self.by_config()
        rows = []
        for cfg, runs in groups[:MAX_ROWS]:
            mine = [r for r in runs if r.status == "ok"]
            cells = []
            for m in shown:
                values = [r.metrics[m] for r in mine if m in r.metrics]
                cells.append(f"{mean_pm(values)} <small>(n={len(values)})</small>")
            rows.append([escape(config_label(cfg)), *cells])
        caption = "Per configuration: mean ± 95% half-width over seeds (Student t)"
        return card("SweepResult", facts, table(["configuration", *shown], rows, caption, total=len(groups)))

    def scores(self, metric: str) -> dict[str, np.ndarray]:
        """``{config label: metric over that config's successful seeds}``, in grid order."""
        return {
            config_label(cfg): np.asarray(
                [r.metrics[metric] for r in runs if r.status == "ok" and metric in r.metrics],
                dtype=np.float64,
            )
            for cfg, runs in self.by_config()
        }

    def curves(self, name: str) -> dict[str, np.ndarray]:
        """``{config label: (seeds, points) curve}`` for configs whose runs recorded curve ``name``."""
        out: dict[str, np.ndarray] = {}
        for cfg, runs in self.by_config() if self.configs else ():
            rows = [r.curves[name] for r in runs if name in r.curves]
            if rows:
                width = min(len(x) for x in rows)
                out[config_label(cfg)] = np.asarray([x[:width] for x in rows], dtype=np.float64)
        return out
