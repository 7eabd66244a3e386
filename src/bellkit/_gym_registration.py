"""Registers bellkit's Gymnasium ids (``bellkit/DeepSea-v0``) when Gymnasium is imported.

``import bellkit`` must stay fast, and Gymnasium takes a quarter of a second to import, so bellkit
does not import it: if it is already imported the ids are registered now, otherwise a finder on
``sys.meta_path`` registers them right after Gymnasium's own import finishes. Registering names an
entry point only; the env's module loads at ``gym.make``.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import Any

#: Gymnasium id -> entry point.
ENVS = {"bellkit/DeepSea-v0": "bellkit.mdp.deep_sea_env:DeepSeaEnv"}


def register_envs() -> None:
    """Register every id in :data:`ENVS` that Gymnasium does not know yet."""
    import gymnasium as gym

    for env_id, entry_point in ENVS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point)


class _AfterGymnasium(importlib.abc.MetaPathFinder):
    """Finds nothing itself; wraps Gymnasium's loader so that the ids are registered after it runs."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)  # once, and never while finding the real spec below
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None:
            return spec
        loader: Any = spec.loader
        run = loader.exec_module

        def exec_module(module: ModuleType) -> None:
            run(module)
            register_envs()

        loader.exec_module = exec_module
        return spec


def install() -> None:
    """Register now if Gymnasium is imported, else once it is."""
    if "gymnasium" in sys.modules:
        register_envs()
    elif not any(isinstance(f, _AfterGymnasium) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())
