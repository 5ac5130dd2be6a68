"""The two hashes of an experiment, and what each one is for.

* :func:`config_hash` (12 hex digits) is a setup's identity: the experiment without its seed, name and agent list,
  and without the keys left at their default that a newer ind_sb3 added (``HASHED_WHEN_SET``), so runs of one
  setup with different seeds share it and a new option does not change the hash of the runs made before it. Board
  rows (their ``config_hash`` column), a run's ``summary.yaml`` and a benchmark cell's folder name carry it.
* :func:`resume_hash` (16 hex digits) guards ``--resume``: a hash of the run's whole ``config.yaml``, seed and
  name included, written at the run's start into ``checkpoints/run.yaml`` (under ``resume_hash``) and compared
  with the ``config.yaml`` found when the run is resumed, so a resume never continues an edited experiment.

A checkpoint itself records neither: the run's ``run.yaml`` is the one record a resume is checked against.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from typing import Any

import yaml

from ind_sb3.config import HASHED_WHEN_SET


def config_hash(config: Mapping[str, Any]) -> str:
    """A setup's identity: a short stable hash of an experiment config without its seed (see the module)."""
    data = {
        k: v
        for k, v in config.items()
        if k not in ("seed", "agents", "name") and not (k in HASHED_WHEN_SET and v == HASHED_WHEN_SET[k])
    }
    text = yaml.safe_dump(data, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def resume_hash(config: Mapping[str, Any]) -> str:
    """A hash of everything in a run's ``config.yaml`` (seed and name included): a resume must match it."""
    text = yaml.safe_dump(dict(config), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
