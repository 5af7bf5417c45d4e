"""``Only(target, Protocol)``: the target seen through one interface alone.  A test hands it to
code that should need nothing more than that interface (the worker a JobQueue, the reproduction
a Catalog); any other attribute raises AttributeError naming the interface."""
from __future__ import annotations

from typing import Any


class Only:
    def __init__(self, target: Any, protocol: type):
        self._target, self._protocol = target, protocol.__name__
        self._names = frozenset(n for n in vars(protocol) if not n.startswith("_"))

    def __getattr__(self, name: str) -> Any:
        if name not in self._names:
            raise AttributeError(f"{name!r} is not part of the {self._protocol} interface")
        return getattr(self._target, name)
