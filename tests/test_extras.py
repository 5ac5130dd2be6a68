"""Optional extras: a missing one is one line naming its install command, before anything is written."""

from __future__ import annotations

import sys

import pytest

from ind_sb3 import evaluate, replay, tune
from ind_sb3.config import ConfigError
from ind_sb3.distributed import ray_cluster
from ind_sb3.extras import EXTRAS, require


def _missing(monkeypatch: pytest.MonkeyPatch, extra: str) -> None:
    monkeypatch.setitem(sys.modules, EXTRAS[extra][0], None)  # an import of it now raises ImportError


@pytest.mark.parametrize("extra", sorted(EXTRAS))
def test_a_missing_extra_names_its_install_command(extra, monkeypatch):
    require(extra)  # installed here (the dev extras have them all)
    _missing(monkeypatch, extra)
    with pytest.raises(ConfigError, match=rf'the {extra} extra: pip install -c constraints.txt -e "\.\[{extra}\]"'):
        require(extra)


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    return err


def test_video_without_its_extra_writes_nothing(monkeypatch, tmp_path, capsys):
    _missing(monkeypatch, "video")
    args = ["--baseline", "idle", "--episodes", "1", "--video", "--out", str(tmp_path / "out")]
    assert evaluate.main(args) == 2
    assert ".[video]" in _one_line(capsys) and not (tmp_path / "out").exists()
    assert replay.main(["--baseline", "idle", "--video", "--out", str(tmp_path / "out")]) == 2
    assert ".[video]" in _one_line(capsys) and not (tmp_path / "out").exists()


def test_postgres_and_ray_without_their_extras(monkeypatch, tmp_path, capsys):
    _missing(monkeypatch, "postgres")
    args = ["--algo", "dqn", "--trials", "1", "--episodes", "8", "--evals", "1", "--out", str(tmp_path / "out")]
    assert tune.main([*args, "--storage", "postgresql://postgres@127.0.0.1:5432/none"]) == 2
    assert ".[postgres]" in _one_line(capsys) and not (tmp_path / "out").exists()
    _missing(monkeypatch, "ray")
    with pytest.raises(ConfigError, match=r"--ray needs the ray extra"):
        ray_cluster.connect("127.0.0.1:1")
