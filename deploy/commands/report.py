"""``dacs report FILE DIR...``: one report from the results folders of a run's hosts."""
from __future__ import annotations

import shutil
from pathlib import Path


def gather(dep, out: Path, folders: list[Path]) -> list[str]:
    """Copy each host's ``trace/``, ``checkpoints/`` and ``world_stats.json`` into ``out``;
    the services whose trace is missing (every level with a trace needs one)."""
    from deploy.run.deployment import DeploymentError

    for d in folders:
        if not (d / "trace").is_dir():
            raise DeploymentError(f"{d}: no trace/ folder; expected the --out folder of a host of {dep.path}")
    out.mkdir(parents=True, exist_ok=True)
    for d in folders:
        for sub in ("trace", "checkpoints"):
            if (d / sub).is_dir():
                shutil.copytree(d / sub, out / sub, dirs_exist_ok=True)
        if (d / "world_stats.json").is_file():
            shutil.copy2(d / "world_stats.json", out / "world_stats.json")
    have = {p.stem for p in (out / "trace").glob("*.csv")}
    return [f"{r.name}.{lv.name}" for r in dep.robots for lv in r.levels[:1] if f"{r.name}.{lv.name}" not in have]


def cmd_report(args) -> int:
    from deploy.run.deployment import DeploymentError, load_deployment
    from deploy.reports.plugin import build_report

    dep = load_deployment(args.file).with_overrides(seed=args.seed, ticks=args.ticks)
    if not dep.report:
        raise DeploymentError(f"{dep.path}: no [report] table; nothing to build")
    out = Path(args.out)
    missing = gather(dep, out, [Path(d) for d in args.dirs])
    if missing:
        raise DeploymentError(f"no trace of {', '.join(missing)} in {', '.join(args.dirs)}; expected the --out "
                              f"folders of every host of the run")
    build_report(dep, out)
    print(f"dacs: report in {out / 'report.md'}", flush=True)
    return 0


def register(sub) -> None:
    r = sub.add_parser("report", help="build a run's report from its hosts' results folders (several hosts)")
    r.add_argument("file", help="the deployment file (TOML) the run used")
    r.add_argument("dirs", nargs="+", metavar="DIR", help="the --out folder of each host")
    r.add_argument("--out", required=True, help="the folder for the gathered files and the report")
    r.add_argument("--seed", type=int, help="the run's --seed, if it had one")
    r.add_argument("--ticks", type=int, help="the run's --ticks, if it had one")
    r.set_defaults(fn=cmd_report)
