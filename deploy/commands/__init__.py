"""The ``dacs`` subcommands, one module per group.

Each module here has ``register(sub)``, which adds its subcommands to the
``argparse`` subparsers ``sub`` and sets ``fn`` to the function that runs one
(it takes the parsed arguments and returns the exit status). ``deploy.cli``
finds the modules by listing this package, so a new command is a new file.
"""
from __future__ import annotations

import importlib
import pkgutil


def register_all(sub) -> None:
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        importlib.import_module(f"{__name__}.{info.name}").register(sub)
