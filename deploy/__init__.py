"""Orchestration and everything a user runs (the top layer: it may import dacs_bus,
services and world). ``run/``: deployments, the supervisor, the in-process run;
``security/``: credentials, access lists, the tools' sessions; ``tools/``: record,
replay, top, viewer; ``reports/``: a run's report and figures; ``bench/``: the
benchmarks; ``envs/``: the Gymnasium and PettingZoo environments; ``baselines/``:
Stable-Baselines3 against the ABM; ``commands/`` and ``cli.py``: the ``dacs`` CLI.
The deployment files (``*.toml``) sit here."""
