"""The results folder under faults (full disk, unwritable) and across changed suites: nothing
finished is lost, every overwrite is refused or kept."""

from __future__ import annotations

import errno
import json

import pytest

from benchmark import files
from benchmark.__main__ import main
from benchmark.store import RunFolder
from tests.helpers import small_suite


def _run(path, results, *extra):
    return main(["run", str(path), "--results", str(results), "--workers", "1", *extra])


def _folders(results):
    return sorted(p for p in results.iterdir() if p.is_dir() and (p / "config.yaml").exists())


def test_full_disk_mid_suite_is_reported_and_loses_nothing(
    write_suite, tmp_path, capsys, monkeypatch
):
    path = write_suite(small_suite(seeds=[0, 1]))
    results = tmp_path / "results"
    real = files.atomic_write_bytes

    def full_for_seed_1(target, data):
        if "-s1-" in str(target):
            raise OSError(errno.ENOSPC, "No space left on device", str(target))
        real(target, data)

    monkeypatch.setattr(files, "atomic_write_bytes", full_for_seed_1)
    assert _run(path, results) == 1
    err = capsys.readouterr().err
    assert "No space left on device" in err and "Finished runs are kept" in err
    assert "Traceback" not in err
    [first] = [p for p in _folders(results) if "-s0-" in p.name]
    assert RunFolder(first).is_done() and RunFolder(first).modified_files() == []
    monkeypatch.setattr(files, "atomic_write_bytes", real)
    assert _run(path, results) == 0
    assert "1 were done already" in capsys.readouterr().out


def test_unwritable_results_folder(write_suite, tmp_path, capsys, monkeypatch):
    path = write_suite(small_suite())
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert _run(path, blocker / "results") == 1
    err = capsys.readouterr().err
    assert "cannot write the results folder" in err and "Traceback" not in err

    def denied(target, data):
        raise PermissionError(errno.EACCES, "Permission denied", str(target))

    monkeypatch.setattr(files, "atomic_write_bytes", denied)
    assert _run(path, tmp_path / "results") == 1
    err = capsys.readouterr().err
    assert "Permission denied" in err and "Traceback" not in err


def test_changed_suite_keeps_history_and_modified_runs_rerun_on_request(
    write_suite, tmp_path, capsys
):
    path = write_suite(small_suite())
    results = tmp_path / "results"
    assert _run(path, results) == 0
    [first] = _folders(results)

    # the same suite with another --set: the old suite.json is kept, its run stays on disk
    assert _run(path, results, "--set", "seeds=[1]") == 0
    err = capsys.readouterr().err
    assert "note: the suite differs" in err
    [kept] = (results / "suite-history").iterdir()
    assert json.loads(kept.read_text())["suite"]["seeds"] == [0]
    assert main(["status", str(results), "--json"]) == 0
    cells = {c["folder"]: c for c in json.loads(capsys.readouterr().out)}
    assert cells[first.name]["in_suite"] is False and cells[first.name]["status"] == "done"

    # another suite (by name) into the same folder is refused unless asked
    other = write_suite(small_suite(name="other"), name="other.yaml")
    assert _run(other, results) == 2
    assert "holds the results of suite 't'" in capsys.readouterr().err
    assert len(list((results / "suite-history").iterdir())) == 1

    # a finished run truncated later: reported (exit 1), rerun with --rerun-modified
    assert _run(path, results) == 0  # back to the first suite: its run is done
    capsys.readouterr()
    evals = first / "evals.csv"
    evals.write_text(evals.read_text().splitlines()[0] + "\n")
    assert _run(path, results) == 1
    assert "--rerun-modified reruns them" in capsys.readouterr().err
    assert _run(path, results, "--rerun-modified") == 0
    [aside] = (results / "replaced").iterdir()
    assert aside.name.startswith(first.name) and (aside / "done.json").exists()
    assert RunFolder(first).is_done() and RunFolder(first).modified_files() == []


@pytest.mark.parametrize("command", [["status"], ["verify"]])
def test_status_and_verify_of_a_non_results_folder(tmp_path, capsys, command):
    assert main([*command, str(tmp_path)]) == 2
    assert "no suite.json" in capsys.readouterr().err


def test_report_records_its_results_folder_and_never_overwrites_another(
    write_suite, tmp_path, capsys, monkeypatch
):
    import shutil

    monkeypatch.chdir(tmp_path)
    path = write_suite(small_suite())
    first = tmp_path / "a"
    assert _run(path, first) == 0
    assert _run(path, first, "--set", "seeds=[1]") == 0  # the seed-0 run is now not in the suite
    shutil.copytree(first, tmp_path / "elsewhere" / "a")
    shutil.copytree(first, tmp_path / "b")
    fast = ["--reps", "20", "--profile-reps", "20"]
    assert main(["report", str(first), *fast]) == 0
    out = capsys.readouterr().out
    assert "not scored: 1 run folders on disk" in out
    source = json.loads((tmp_path / "reports" / "a" / "source.json").read_text())
    assert source["results"] == str(first.resolve()) and len(source["runs_not_in_suite"]) == 1
    assert main(["report", "b", *fast]) == 0  # the same suite, another folder: its own report
    assert (tmp_path / "reports" / "b" / "index.html").exists()
    assert main(["report", str(tmp_path / "elsewhere" / "a"), *fast]) == 2
    assert "holds the report of another results folder" in capsys.readouterr().err
    assert main(["report", str(first), *fast]) == 0  # its own report is rebuilt in place
