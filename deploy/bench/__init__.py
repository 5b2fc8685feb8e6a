"""Benchmarks behind ``dacs bench NAME``: each returns one JSON-able dict of
figures measured in one run (ratios, never timed assertions).

A benchmark is a module here with ``register(sub)``, which calls
:func:`add_bench` with its name, help, options and the function that runs it;
``dacs bench`` finds the modules by listing this package.
"""
from __future__ import annotations

import importlib
import pkgutil
from typing import Callable


def add_bench(sub, name: str, help: str, run: Callable[..., dict]):
    """A ``dacs bench NAME`` parser; ``run(args)`` returns the figures."""
    sp = sub.add_parser(name, help=help)
    sp.add_argument("--json", action="store_true", help="the last line printed is one JSON object")
    sp.set_defaults(bench=run)
    return sp


def register_all(sub) -> None:
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        mod = importlib.import_module(f"{__name__}.{info.name}")
        if hasattr(mod, "register"):
            mod.register(sub)
