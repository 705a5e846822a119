"""Sweeps and tuning at scale on Ray (the optional extra ``piezotrack[ray]``).

* :mod:`piezotrack.sweep.spec` — a SPEC TOML: plants x seeds x methods x settings x trajectories;
* :mod:`piezotrack.sweep.plants` — :func:`~piezotrack.sweep.plants.plant_config`, the one place
  a plant entry (preset name or TOML path) is resolved;
* :mod:`piezotrack.sweep.trial` — one trial, plain Python (record, fit, score);
* :mod:`piezotrack.sweep.store` — the per-trial cache and the tidy results table;
* :mod:`piezotrack.sweep.engine` — the trials as Ray tasks, resumable;
* :mod:`piezotrack.sweep.tune` — Optuna search of Closed-LSTM settings on Ray workers.

Only :mod:`~piezotrack.sweep.engine` and :mod:`~piezotrack.sweep.tune` import Ray, inside
their functions, so everything else (and ``piezotrack sweep --help``) works without it.
"""
