"""The Ray launcher gives the same evaluation rows as the local one (and skips finished runs)."""

from __future__ import annotations

import pytest

from benchmark.__main__ import main
from tests.conftest import small_suite
from tests.test_runner import eval_table

pytest.importorskip("ray", reason="the Ray launcher is an optional extra: pip install -e '.[ray]'")


def test_ray_launcher_matches_local(write_suite, tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    path = write_suite(small_suite(seeds=[0, 1]))
    ray_results, local_results = tmp_path / "ray", tmp_path / "local"
    assert main(["run", str(path), "--results", str(ray_results), "--launcher", "ray"]) == 0
    assert main(["run", str(path), "--results", str(local_results), "--workers", "1"]) == 0
    folders = [p for p in ray_results.iterdir() if p.is_dir()]
    assert len(folders) == 2
    for folder in folders:
        assert (folder / "done.json").exists()
        assert eval_table(folder) == eval_table(local_results / folder.name)
    capsys.readouterr()
    assert main(["run", str(path), "--results", str(ray_results), "--launcher", "ray"]) == 0
    assert "2/2 cells done (2 were done already)" in capsys.readouterr().out
