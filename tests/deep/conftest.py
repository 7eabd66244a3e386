import pytest

pytest.importorskip("jax", reason="the deep tests need JAX: pip install 'bellkit[deep]'")
