"""A separate package adds a level through the ``dacs.levels`` entry point,
without touching this repository, and runs in a deployment on the bus."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from .conftest import DACS

pytestmark = pytest.mark.bus

PLUGIN = '''
from dacs_bus.plugin import LevelInputs, LevelOutputs, LevelPlugin


class Waggle(LevelPlugin):
    """Bottom level: lifts and lowers the front right foot, counting its ticks."""
    commands = ("waggle",)
    bottom = True
    trace_fields = ("n", "belly")

    def __init__(self, params, seed):
        super().__init__(params, seed)
        self.n = 0

    def step(self, inputs: LevelInputs) -> LevelOutputs:
        self.n += 1
        action = [2 if self.n % 2 else 1, 0, 0, 0]
        return LevelOutputs(action=action, report=-1.0,
                            telemetry={"n": self.n, "belly": inputs.sense.belly_contact})

    def state_dict(self):
        return {"n": self.n}

    def load_state_dict(self, state):
        self.n = state["n"]
'''

DEPLOYMENT = '''
[run]
name = "plugin-test"
[[phases]]
name = "only"
ticks = 60
[[robots]]
name = "r0"
[[robots.levels]]
name = "waggle"
plugin = "waggle"
'''


def test_third_party_plugin_runs_in_a_deployment(tmp_path):
    pkg = tmp_path / "waggle-plugin"
    (pkg / "waggle_plugin").mkdir(parents=True)
    (pkg / "waggle_plugin" / "__init__.py").write_text(textwrap.dedent(PLUGIN))
    (pkg / "pyproject.toml").write_text(textwrap.dedent('''
        [build-system]
        requires = ["setuptools>=61"]
        build-backend = "setuptools.build_meta"
        [project]
        name = "waggle-plugin"
        version = "0.1"
        [project.entry-points."dacs.levels"]
        waggle = "waggle_plugin:Waggle"
        '''))
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                        "--target", str(site), str(pkg)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    dep = tmp_path / "plugin.toml"
    dep.write_text(DEPLOYMENT)
    from deploy.run.netutil import free_port

    out = tmp_path / "out"
    r = subprocess.run(DACS + ["up", str(dep), "--out", str(out), "--port", str(free_port()), "--quiet"],
                       capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = (out / "trace" / "r0.waggle.csv").read_text().splitlines()
    assert rows[0] == "tick,phase,n,belly" and len(rows) == 61 and rows[-1].startswith("59,0,60,")
    # without the package the same deployment is refused, naming the field
    r = subprocess.run(DACS + ["up", str(dep), "--out", str(out)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "robots[0].levels[0].plugin" in r.stderr and "waggle" in r.stderr
