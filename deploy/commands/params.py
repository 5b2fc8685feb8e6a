"""``dacs params``: the level plugins, and one plugin's declared parameters."""
from __future__ import annotations

import json
import sys


def cmd_params(args) -> int:
    """A plugin's declared parameters: name, type, default, range, help (ROS 2's ``param describe``)."""
    from dacs_bus.params import describe
    from dacs_bus.plugin import PluginError, available_plugins, load_plugin_class

    if args.plugin is None:
        for name, ep in sorted(available_plugins().items()):
            print(f"{name:20s} {ep.value}")
        return 0
    try:
        cls = load_plugin_class(args.plugin)
    except PluginError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    rows = describe(cls.Params) if cls.Params is not None else []
    if args.json:
        print(json.dumps(rows, default=str))
        return 0
    print(f"{args.plugin}: commands {list(cls.commands)}, actions {list(cls.actions) or '(actuators)'}")
    for r in rows:
        allowed = f" {r['allowed']}" if r["allowed"] else ""
        print(f"  {r['name']} ({r['type']}{allowed}) = {json.dumps(r['default'], default=str)}\n      {r['help']}")
    if not rows:
        print("  (no declared parameters)")
    return 0


def register(sub) -> None:
    pp = sub.add_parser("params", help="list the level plugins, or one plugin's declared parameters")
    pp.add_argument("plugin", nargs="?", help="an entry point of group dacs.levels (default: list them)")
    pp.add_argument("--json", action="store_true")
    pp.set_defaults(fn=cmd_params)
