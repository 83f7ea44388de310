"""The example model files and the tour notebook, shipped inside the package so that they are there
after ``pip install`` too: ``rl.examples.path("three_link_chain.toml")``, ``rl.examples.names()``.
(In a source checkout, ``examples/`` at the top is a link to this folder.)"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["path", "names"]


def names() -> list[str]:
    """The example files (TOML models, the notebook)."""
    return sorted(p.name for p in resources.files(__name__).iterdir()
                  if p.name.endswith((".toml", ".ipynb")))


def path(name: str) -> Path:
    """The path of the example file ``name`` (e.g. ``"three_link_chain.toml"``)."""
    p = resources.files(__name__) / name
    if not p.is_file():
        raise FileNotFoundError(f"routhlab.examples.path({name!r}): no such example; the examples are {names()}")
    return Path(str(p))
