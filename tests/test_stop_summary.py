"""After a Ctrl-C the summary names each cell that was running (stopped, with its step) on a
line of its own and counts the cells that never started as "not started", not "interrupted"."""

from __future__ import annotations

import signal
from typing import Any

from benchmark.__main__ import EXIT_INTERRUPTED, main
from benchmark.launchers.display import Display
from benchmark.store import RunFolder
from tests.helpers import small_suite


def test_a_ctrl_c_names_the_stopped_cell_and_counts_the_others_as_not_started(
    write_suite, tmp_path, monkeypatch, capsys
):
    update = Display.update
    pressed = False

    def ctrl_c_at_the_first_progress(self: Display, name: str, message: Any) -> None:
        nonlocal pressed
        update(self, name, message)
        if not pressed:  # the first run's first step: it stops at its next episode start
            pressed = True
            signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(Display, "update", ctrl_c_at_the_first_progress)
    results = tmp_path / "results"
    suite = write_suite(small_suite(seeds=[0, 1, 2], eval={"interval": 200, "episodes": 1}))
    argv = ["run", str(suite), "--results", str(results), "--artifacts", str(tmp_path / "a")]
    assert main([*argv, "--workers", "1"]) == EXIT_INTERRUPTED
    lines = capsys.readouterr().out.splitlines()
    folders = sorted(p for p in results.iterdir() if p.is_dir())
    [ran] = [p for p in folders if RunFolder(p).status() == "interrupted"]
    assert lines[0].startswith(
        "0/3 cells done (0 were done already), 0 failed, 1 interrupted, 2 not started;"
    ), lines
    assert lines[1:] == [f"  interrupted: {ran.name} at step 200 (resumes from its checkpoint)"]
