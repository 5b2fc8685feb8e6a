"""Reports as plugins: what a deployment's ``[report]`` table builds after a run.

A report kind is a class registered under the entry point group ``dacs.reports``
(:data:`ENTRY_POINT_GROUP`), so a new deployment brings its own report without
edits to ``deploy/``. ``kind = "paper"`` is :class:`deploy.reports.paper.PaperReport`
(the paper's Figs. 6-9 and Tables 1-2).

The deployment file names the kind and, beside it, the fields that kind takes::

    [report]
    kind = "forage"
    arena_plot = true        # a field the kind declares in its ``fields``

:func:`deploy.run.deployment.load_deployment` checks that the kind is installed and
that the table holds only ``kind`` and the kind's ``fields``, and constructs the
class once with them (a ``ValueError`` from the constructor stops the load with
the file and field named). After the run, ``dacs up`` and ``dacs run`` call
:func:`build_report`, which constructs the class with the fields and calls
:meth:`Report.build`.

A new kind, e.g. ``forage`` in a package of its own (or in this one)::

    # my_package/forage_report.py
    from deploy.reports.plugin import Report

    class ForageReport(Report):
        fields = ("arena_plot",)          # optional fields of [report] besides kind

        def __init__(self, params):
            super().__init__(params)       # stores self.params; rejects unknown fields
            if not isinstance(self.params.get("arena_plot", True), bool):
                raise ValueError("arena_plot: expected true or false")

        def build(self, dep, out, wall_s=None):
            # read out / "trace" / f"{robot}.{level}.csv" (deploy.reports.analysis.read_trace),
            # out / "checkpoints", write figures and out / "report.md"
            summary = {"deployment": dep.name, "seed": dep.seed}
            (out / "report.md").write_text(f"# {dep.name}\\n")
            return summary

    # its pyproject.toml
    [project.entry-points."dacs.reports"]
    forage = "my_package.forage_report:ForageReport"

(reinstall the package, ``pip install -e .``, for a new entry point to show up).
A report finds the levels it reads through the deployment: ``robot.levels[0]``
is the bottom level, ``robot.judge`` the level directly above it, the judge of
the bottom level's transitions (the gait drive in ``deploy/paper.toml``).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, ClassVar

Deployment = Any  # a deploy.run.deployment.Deployment (that module imports this one: no import back)

ENTRY_POINT_GROUP = "dacs.reports"


class ReportError(RuntimeError):
    """A report kind that cannot be found or is not a :class:`Report`."""


class Report(ABC):
    """What ``dacs up`` / ``dacs run`` need from a report kind."""

    #: the fields of the deployment's [report] table this kind takes besides ``kind``
    fields: ClassVar[tuple[str, ...]] = ()

    def __init__(self, params: dict | None = None) -> None:
        self.params = dict(params or {})
        unknown = sorted(set(self.params) - set(self.fields))
        if unknown:
            raise ValueError(f"unknown field {unknown[0]!r} (expected one of {sorted(self.fields)})")

    @abstractmethod
    def build(self, dep: Deployment, out: Path, wall_s: float | None = None) -> dict:
        """The report of the finished run in ``out`` (its trace/ and checkpoints/),
        written into ``out``; returns its summary (as also written to summary.json)."""


def available_reports() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def load_report(kind: str) -> type[Report]:
    """The class of report ``kind``; :class:`ReportError` naming the installed kinds."""
    eps = available_reports()
    if kind not in eps:
        raise ReportError(f"no report kind {kind!r} in entry point group {ENTRY_POINT_GROUP!r}; "
                          f"installed: {sorted(eps)}")
    cls = eps[kind].load()
    if not (isinstance(cls, type) and issubclass(cls, Report)):
        raise ReportError(f"entry point {kind!r} -> {cls!r} is not a deploy.reports.plugin.Report subclass")
    return cls


def build_report(dep: Deployment, out: Path, wall_s: float | None = None) -> dict | None:
    """The report the deployment's [report] table asks for (None without one)."""
    if not dep.report:
        return None
    params = {k: v for k, v in dep.report.items() if k != "kind"}
    return load_report(dep.report["kind"])(params).build(dep, Path(out), wall_s=wall_s)
