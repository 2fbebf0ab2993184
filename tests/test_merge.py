"""Shards and `merge`: a suite split over folders that share nothing, merged, equals the suite run
in one folder; `merge` refuses different copies of one cell, modified runs, other suites and corrupt
skill models, and then writes nothing."""

from __future__ import annotations

import json
import os
import random
import shutil
from pathlib import Path
from typing import Any

import pytest
import yaml

from benchmark import provenance
from benchmark.__main__ import main
from benchmark.artifacts.store import ArtifactStore
from benchmark.files import read_json, write_json
from benchmark.plan import expand
from benchmark.shards import parse_shard, select_shard
from benchmark.spec import load_suite
from benchmark.store import RunFolder
from tests.helpers import eval_table, small_suite

SUITE = small_suite(
    seeds=[0, 1],
    budget=400,
    eval={"interval": 200, "episodes": 1},
    variants=[{"name": "small_batch", "overrides": {"batch_size": 16}}],
)
"""Four cells (base and one variant, two seeds) of SAC on Pendulum, seconds each."""


@pytest.fixture(scope="module")
def shards(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The suite run whole into `full`, and with `--shard 1/2` and `--shard 2/2` into `one` and
    `two`. The commit is fixed: other people commit to this checkout while the tests run."""
    root = tmp_path_factory.mktemp("shards")
    suite_path = root / "suite.yaml"
    suite_path.write_text(yaml.safe_dump(SUITE))
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(provenance, "git_state", lambda root=None: {"sha": "abc", "dirty": False})
        full = root / "full"
        assert main(["run", str(suite_path), "--results", str(full), "--workers", "1"]) == 0
        for name, shard in (("one", "1/2"), ("two", "2/2")):
            argv = ["run", str(suite_path), "--results", str(root / name), "--workers", "1"]
            assert main([*argv, "--shard", shard]) == 0
    return {"suite": suite_path, "full": full, "one": root / "one", "two": root / "two"}


def _copy(source: Path, dest: Path) -> Path:
    shutil.copytree(source, dest)
    return dest


def _runs(results: Path) -> list[Path]:
    return sorted(p for p in results.iterdir() if (p / "config.yaml").is_file())


def _listing(folder: Path) -> dict[str, tuple[int, int]]:
    """Every file under `folder` with its size and mtime: what "nothing written" compares."""
    if not folder.exists():
        return {}
    return {
        str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
    }


def _comparable(results: Path) -> dict[str, Any]:
    """Every file of a results folder, with what measures the machine left out: evals.csv's
    wall_time column, done.json's wall_time (and the checksums of the files that hold wall
    times), provenance's start times and hosts, TensorBoard event files' names and bytes."""
    out: dict[str, Any] = {}
    for path in sorted(p for p in results.rglob("*") if p.is_file()):
        name = str(path.relative_to(results))
        if path.parent.name == "tb":
            out[str(path.parent.relative_to(results))] = "events"
        elif path.name == "evals.csv":
            out[name] = eval_table(path.parent)
        elif path.name == "done.json":
            done = read_json(path)
            done.pop("wall_time")
            for timed in ("evals.csv", "provenance.json"):
                done["checksums"].pop(timed)
            out[name] = done
        elif path.name == "provenance.json":
            record = read_json(path)
            for session in record["sessions"]:
                session.pop("started"), session.pop("host")
            out[name] = record
        else:
            out[name] = path.read_bytes()
    return out


def _merge(*argv: Path | str) -> int:
    return main(["merge", *map(str, argv)])


# ---- shards ------------------------------------------------------------------------------


def test_parse_shard():
    assert parse_shard("1/1") == (1, 1)
    assert parse_shard(" 2/4 ") == (2, 4)
    for bad in ("0/2", "3/2", "1", "1/2/3", "a/b", "", "-1/2", "1.5/2"):
        with pytest.raises(ValueError, match=r"expected K/N with 1 <= K <= N") as error:
            parse_shard(bad)
        assert repr(bad) in str(error.value)


def test_select_shard_is_a_stable_balanced_partition(write_suite):
    """Every cell in exactly one shard, in the suite's order, whatever order the cells come in;
    the shards' budgets differ by at most one cell's."""
    path = write_suite(SUITE)
    cells = expand(load_suite(path))
    short = expand(load_suite(path, ["budget=100", "eval.interval=50", "seeds=3"]))
    for group in (cells, cells + short):
        names = [c.folder_name for c in group]
        shuffled = random.Random(0).sample(group, len(group))
        for n in range(1, len(group) + 2):
            parts = [select_shard(group, k, n) for k in range(1, n + 1)]
            assert sorted(c.folder_name for part in parts for c in part) == sorted(names)
            for k, part in enumerate(parts, 1):  # in the suite's order; any input order alike
                assert [c.folder_name for c in part] == [m for m in names if m in part_names(part)]
                assert part_names(select_shard(shuffled, k, n)) == part_names(part)
            loads = [sum(c.budget for c in part) for part in parts]
            assert max(loads) - min(loads) <= max(c.budget for c in group)
    with pytest.raises(ValueError):
        select_shard(cells, 3, 2)


def part_names(cells) -> set[str]:
    return {c.folder_name for c in cells}


# ---- merge -------------------------------------------------------------------------------


def test_merged_shards_equal_the_suite_run_in_one_folder(shards, tmp_path, capsys, monkeypatch):
    one, two = (_runs(shards[k]) for k in ("one", "two"))
    assert len(one) == len(two) == 2 and not {p.name for p in one} & {p.name for p in two}
    merged = tmp_path / "merged"
    capsys.readouterr()
    assert _merge(shards["one"], shards["two"], "--into", merged) == 0
    out = capsys.readouterr().out
    assert "4 runs copied, 0 already present, 0 unfinished skipped, 0 skill models copied" in out
    assert _comparable(merged) == _comparable(shards["full"])
    assert not list(merged.glob(".*"))  # no temporary folder left

    # merging again copies nothing
    assert _merge(shards["one"], shards["two"], "--into", merged) == 0
    assert "0 runs copied, 4 already present" in capsys.readouterr().out
    assert _comparable(merged) == _comparable(shards["full"])

    # status agrees with the folder run in one place, verify passes, run has nothing to do
    statuses = []
    for results in (merged, shards["full"]):
        assert main(["status", str(results), "--json"]) == 0
        statuses.append(json.loads(capsys.readouterr().out))
    assert statuses[0] == statuses[1]
    assert [c["status"] for c in statuses[0]] == ["done"] * 4
    monkeypatch.setattr(provenance, "git_state", lambda root=None: {"sha": "abc", "dirty": False})
    assert main(["verify", str(merged), "--sample", "2", "--steps", "200"]) == 0
    assert main(["run", str(shards["suite"]), "--results", str(merged), "--workers", "1"]) == 0
    assert "4/4 cells done (4 were done already)" in capsys.readouterr().out
    assert not (merged / "suite-history").exists()


def _edit_return(run: Path, delta: float, *, rechecksum: bool) -> None:
    """Change the return of the step-200 evaluation; with `rechecksum`, done.json's checksums
    are recomputed, so that the run looks finished and intact: a different result."""
    _edit_evals(run, 1, lambda value: repr(float(value) + delta), rechecksum)


def _edit_evals(run: Path, column: int, change, rechecksum: bool) -> None:
    evals = run / "evals.csv"
    lines = evals.read_text().splitlines()
    fields = lines[2].split(",")
    assert fields[0] == "200"
    fields[column] = change(fields[column])
    lines[2] = ",".join(fields)
    evals.write_text("\n".join(lines) + "\n")
    if rechecksum:
        done = read_json(run / "done.json")
        done["checksums"] = RunFolder(run).checksums()
        write_json(run / "done.json", done)


def test_two_different_finished_copies_of_a_cell_are_refused(shards, tmp_path, capsys):
    dest = _copy(shards["one"], tmp_path / "dest")
    other = _copy(shards["one"], tmp_path / "other")
    edited = _runs(other)[0]
    _edit_return(edited, 1.0, rechecksum=True)
    before = _listing(dest)
    capsys.readouterr()
    assert _merge(shards["two"], other, "--into", dest) == 2
    err = capsys.readouterr().err
    assert "nothing written" in err and str(dest / edited.name) in err and str(edited) in err
    assert "(their evals.csv differ, wall_time aside)" in err
    assert _listing(dest) == before

    # into a new folder: the first SRC's copy and the edited one, both named; no folder made
    fresh = tmp_path / "fresh"
    assert _merge(shards["one"], other, "--into", fresh) == 2
    err = capsys.readouterr().err
    assert str(shards["one"] / edited.name) in err and str(edited) in err
    assert not fresh.exists()


def test_the_same_result_from_another_machine_is_kept_once(shards, tmp_path, capsys):
    """Another machine's honest copy differs in its wall times only: DEST's is kept."""
    dest = _copy(shards["one"], tmp_path / "dest")
    other = _copy(shards["one"], tmp_path / "other")
    rerun = _runs(other)[0]
    _edit_evals(rerun, 5, lambda value: repr(float(value) * 2), rechecksum=True)  # wall_time
    before = _listing(dest)
    capsys.readouterr()
    assert _merge(other, "--into", dest) == 0
    out = capsys.readouterr().out
    assert f"{rerun} holds the same result as {dest / rerun.name}" in out
    assert "0 runs copied, 2 already present" in out
    assert _listing(dest) == before


def test_a_modified_run_is_refused(shards, tmp_path, capsys):
    dest = _copy(shards["one"], tmp_path / "dest")
    source = _copy(shards["two"], tmp_path / "source")
    edited = _runs(source)[1]
    _edit_return(edited, 1.0, rechecksum=False)
    before = _listing(dest)
    capsys.readouterr()
    assert _merge(source, "--into", dest) == 2
    err = capsys.readouterr().err
    assert f"{edited}: modified after it finished" in err and "evals.csv" in err
    assert _listing(dest) == before


def test_results_of_another_suite_are_refused(shards, tmp_path, capsys):
    dest = _copy(shards["one"], tmp_path / "dest")
    source = _copy(shards["two"], tmp_path / "source")
    record = read_json(source / "suite.json")
    record["suite"]["name"] = "other"
    write_json(source / "suite.json", record)
    before = _listing(dest)
    capsys.readouterr()
    assert _merge(source, "--into", dest) == 2
    err = capsys.readouterr().err
    assert str(dest) in err and str(source) in err and "'other'" in err
    assert _listing(dest) == before
    assert _merge(tmp_path / "nothing", "--into", dest) == 2
    assert "no suite.json" in capsys.readouterr().err


def test_unfinished_runs_and_suite_history(shards, tmp_path, capsys):
    """An unfinished SRC run is not copied; a finished one replaces DEST's unfinished copy; a
    SRC suite.json of another plan goes into DEST's history, DEST's stays."""
    dest = _copy(shards["one"], tmp_path / "dest")
    source = _copy(shards["two"], tmp_path / "source")
    unfinished, finished = _runs(source)
    (unfinished / "done.json").unlink()
    # DEST holds an unfinished copy of `finished`, written long ago (not running)
    partial = _copy(finished, dest / finished.name)
    (partial / "done.json").unlink()
    for path in partial.rglob("*"):
        os.utime(path, (0, 0))
    record = read_json(source / "suite.json")
    record["set"] = ["budget=400"]
    write_json(source / "suite.json", record)
    dest_record = (dest / "suite.json").read_bytes()
    capsys.readouterr()
    assert _merge(source, "--into", dest) == 0
    out = capsys.readouterr().out
    assert f"skipped  {unfinished} (interrupted; not copied: `run` into DEST runs it)" in out
    assert "1 runs copied, 0 already present, 1 unfinished skipped" in out
    assert not (dest / unfinished.name).exists()
    assert (dest / finished.name / "done.json").is_file()
    [aside] = (dest / "replaced").iterdir()
    assert aside.name.startswith(finished.name) and not (aside / "done.json").exists()
    assert (dest / "suite.json").read_bytes() == dest_record
    [kept] = (dest / "suite-history").iterdir()
    assert read_json(kept) == record
    assert _merge(source, "--into", dest) == 0  # kept once
    assert len(list((dest / "suite-history").iterdir())) == 1


def _skill_model(results: Path, weights: bytes, name: str = "a") -> Path:
    """A skill-model artifact under `results/skills/<hash>/`, as runs carry them."""
    build = lambda folder: (folder / "skill_model.pt").write_bytes(weights)  # noqa: E731
    return ArtifactStore(results).get_or_build("skills", {"model": name}, build)


def test_skill_models_are_verified_and_copied(shards, tmp_path, capsys):
    dest = _copy(shards["one"], tmp_path / "dest")
    source = _copy(shards["two"], tmp_path / "source")
    model = _skill_model(source, b"weights")
    capsys.readouterr()
    assert _merge(source, "--into", dest) == 0
    assert "2 runs copied, 0 already present, 0 unfinished skipped, 1 skill models copied" in (
        capsys.readouterr().out
    )
    copy = dest / "skills" / model.name
    assert sorted(p.name for p in copy.iterdir()) == sorted(p.name for p in model.iterdir())
    assert _merge(source, "--into", dest) == 0
    assert "0 skill models copied" in capsys.readouterr().out

    # a corrupt model, and one of the same hash with other weights, are refused
    (model / "skill_model.pt").write_bytes(b"edited")
    before = _listing(dest)
    assert _merge(source, "--into", dest) == 2
    assert f"{model}: skill_model.pt does not match" in capsys.readouterr().err
    shutil.rmtree(model)
    assert _skill_model(source, b"other weights") == model
    assert _merge(source, "--into", dest) == 2
    err = capsys.readouterr().err
    assert f"{model} and {copy} hold different weights" in err
    assert _listing(dest) == before
