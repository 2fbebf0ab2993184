"""`status` and `verify` on a small finished suite; done.json checksums catch later edits."""

from __future__ import annotations

import json
import random
import subprocess

import pytest

from benchmark import provenance
from benchmark.__main__ import main
from benchmark.files import file_sha256, read_json
from benchmark.store import RunFolder, rows_sessions
from benchmark.verify import by_commit, cell_commit, cell_platform
from tests.helpers import small_suite


@pytest.fixture
def finished(write_suite, tmp_path, monkeypatch):
    """A finished two-seed suite (SAC, 600 env steps), run in this process. The commit is fixed:
    other people commit to this checkout while the tests run."""
    monkeypatch.setattr(provenance, "git_state", lambda root=None: {"sha": "abc", "dirty": False})
    path = write_suite(small_suite(seeds=[0, 1]))
    results = tmp_path / "results"
    assert main(["run", str(path), "--results", str(results), "--workers", "1"]) == 0
    return results


def _folders(results):
    return sorted(p for p in results.iterdir() if p.is_dir())


def test_status_verify_and_checksums(finished, capsys):
    results = finished
    capsys.readouterr()
    folders = _folders(results)
    assert len(folders) == 2
    done = read_json(folders[0] / "done.json")
    assert set(done["checksums"]) == {"config.yaml", "provenance.json", "evals.csv", "episodes.csv"}

    assert main(["status", str(results), "--json"]) == 0
    cells = json.loads(capsys.readouterr().out)
    assert [c["status"] for c in cells] == ["done", "done"]
    assert all(c["last_step"] == 600 and c["final_return"] is not None for c in cells)
    assert main(["status", str(results)]) == 0
    assert "2 cells: 2 done" in capsys.readouterr().out

    # a rerun of 400 env steps gives the same rows
    assert main(["verify", str(results), "--sample", "2", "--steps", "400", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == "checksums: all 2 finished cells match their done.json"
    assert [line.split()[0] for line in out.splitlines()[1:3]] == ["same", "same"], out
    audit = read_json(results / "verify.json")["audits"]["abc"]
    assert audit["ok"] and len(audit["cells"]) == 2 and audit["steps"] == 400

    # one stored row edited: status says modified, verify shows the difference and exits 1
    evals = folders[0] / "evals.csv"
    lines = evals.read_text().splitlines()
    fields = lines[2].split(",")  # the row of step 200
    assert fields[0] == "200"
    fields[1] = repr(float(fields[1]) + 1.0)
    lines[2] = ",".join(fields)
    evals.write_text("\n".join(lines) + "\n")
    assert RunFolder(folders[0]).modified_files() == ["evals.csv"]
    assert main(["status", str(results)]) == 0
    assert "done (modified)" in capsys.readouterr().out
    code = main(["verify", str(results), "--sample", "2", "--steps", "400", "--seed", "1"])
    out = capsys.readouterr().out
    assert code == 1, out
    assert f"differs  {folders[0].name}" in out
    assert "step 200: return stored" in out
    assert "modified after it finished (checksums in done.json): evals.csv" in out
    assert f"same     {folders[1].name}" in out
    assert not read_json(results / "verify.json")["audits"]["abc"]["ok"]


def _rewrite_recorded(folder, name, text):
    """Write a file of a finished run and record its new checksum in done.json (a run that
    finished so, not one edited later)."""
    (folder / name).write_text(text)
    done = read_json(folder / "done.json")
    done["checksums"][name] = file_sha256(folder / name)
    (folder / "done.json").write_text(json.dumps(done))


def test_verify_checks_every_finished_cells_checksums_drawn_or_not(finished, capsys):
    """A cell edited after it finished is reported and fails the verify even when the draw
    (here one cell of two, seeded) does not pick it."""
    results = finished
    first, second = _folders(results)
    (first / "episodes.csv").write_text("edited\n")
    capsys.readouterr()
    for seed in range(20):  # a seed whose draw of one cell is the unedited one
        chosen = sorted(random.Random(seed).sample([first.name, second.name], 1))
        if chosen == [second.name]:
            break
    code = main(["verify", str(results), "--sample", "1", "--steps", "200", "--seed", str(seed)])
    out = capsys.readouterr().out
    assert code == 1, out
    assert f"same     {second.name}" in out and f"differs  {first.name}" not in out
    assert (
        f"checksums: 1 of 2 finished cells changed since their done.json: {first.name} "
        "(episodes.csv)" in out
    )
    assert "1 finished cells modified after they finished (checksums)" in out
    audit = read_json(results / "verify.json")["audits"]["abc"]
    assert audit["modified_cells"] == {first.name: ["episodes.csv"]}


def test_verify_needs_a_finished_cell(tmp_path, capsys):
    (tmp_path / "suite.json").write_text(json.dumps({"cells": []}))
    assert main(["verify", str(tmp_path)]) == 2
    assert "no finished cell" in capsys.readouterr().err
    assert main(["status", str(tmp_path / "nope")]) == 2


def test_verify_draws_only_the_cells_of_this_checkouts_commit(finished, capsys, monkeypatch):
    results = finished  # both cells ran at commit "abc"
    monkeypatch.setattr(provenance, "git_state", lambda root=None: {"sha": "def", "dirty": False})
    capsys.readouterr()
    assert main(["verify", str(results), "--steps", "200"]) == 2
    err = capsys.readouterr().err
    assert "none of its 2 finished cells ran at this checkout's commit def (2 at abc)" in err
    assert "--any-commit" in err

    # --any-commit compares them anyway: same rows, the commit a difference
    assert main(["verify", str(results), "--steps", "200", "--any-commit"]) == 1
    out = capsys.readouterr().out
    assert "git sha: run 'abc', now 'def'" in out and "step" not in out.split("git sha")[0]

    # each checkout's last audit is kept beside the others'
    monkeypatch.setattr(provenance, "git_state", lambda root=None: {"sha": "abc", "dirty": False})
    assert main(["verify", str(results), "--steps", "200"]) == 0
    assert "abc: 1 of 2 finished cells run at it (2 in all) verified" in capsys.readouterr().out
    audits = read_json(results / "verify.json")["audits"]
    assert sorted(audits) == ["abc", "def"]
    assert audits["abc"]["ok"] and not audits["def"]["ok"] and audits["def"]["any_commit"]


def test_verify_draws_only_the_cells_of_this_machines_numerics_platform(
    finished, capsys, monkeypatch
):
    """A seeded run reproduces its rows only on CPUs with its kernels: a cell recorded on
    another platform is counted, not drawn; with none of this platform's, nothing is verified."""
    results = finished
    here = provenance.numerics_platform()
    first, second = _folders(results)
    record = read_json(first / "provenance.json")
    for session in record["sessions"]:
        session["numerics"] = "AVX2-Elsewhere"
    _rewrite_recorded(first, "provenance.json", json.dumps(record))
    capsys.readouterr()
    assert main(["verify", str(results), "--sample", "2", "--steps", "200"]) == 0
    out = capsys.readouterr().out
    assert "1 finished cells ran on other numerics platforms" in out
    assert "(1 on AVX2-Elsewhere): not drawn" in out
    assert f"same     {second.name}" in out and first.name not in out
    audit = read_json(results / "verify.json")["audits"]["abc"]
    assert [c["folder"] for c in audit["cells"]] == [second.name]
    assert (audit["platform"], audit["finished_cells"], audit["drawn_from"]) == (here, 2, 1)

    monkeypatch.setattr(provenance, "numerics_platform", lambda: "AVX512-Other")
    assert main(["verify", str(results), "--steps", "200"]) == 2
    err = capsys.readouterr().err
    assert (
        "none of its 2 finished cells ran on this machine's numerics platform AVX512-Other" in err
    )
    counts = ", ".join(f"1 on {name}" for name in sorted(["AVX2-Elsewhere", here]))  # by name
    assert f"({counts})" in err


def test_cell_commit_reads_the_sessions_sha(tmp_path):
    def folder(name, *shas):
        path = tmp_path / name
        path.mkdir()
        sessions = [{"git": {"sha": sha, "dirty": False}} for sha in shas]
        (path / "provenance.json").write_text(json.dumps({"sessions": sessions}))
        return path

    assert cell_commit(folder("one", "abc", "abc")) == "abc"
    assert cell_commit(folder("two", "abc", "def")) == "mixed"
    assert cell_commit(folder("none")) == "unknown"
    assert cell_platform(tmp_path / "one") == "unknown"  # sessions without a platform
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "provenance.json").write_text("{not json")
    assert cell_commit(tmp_path / "bad") == "unknown"
    assert by_commit(tmp_path, ["one", "two", "bad"]) == {
        "abc": ["one"],
        "mixed": ["two"],
        "unknown": ["bad"],
    }


def test_a_run_begun_again_from_step_0_is_of_the_session_that_began_it_again(tmp_path):
    # Its checkpoint stayed on the first machine's disk: the second started afresh, and its
    # rows are all the second's, on the second's platform and commit.
    lost = {"numerics": "AVX512-Other", "git": {"sha": "abc"}, "resumed_at_step": 0}
    again = {"numerics": "AVX2-Here", "git": {"sha": "abc"}, "resumed_at_step": 0}
    resumed = {"numerics": "AVX512-Other", "git": {"sha": "def"}, "resumed_at_step": 90000}
    for name, sessions in {"again": [lost, again], "resumed": [again, resumed]}.items():
        (tmp_path / name).mkdir()
        record = {"sessions": sessions}
        (tmp_path / name / "provenance.json").write_text(json.dumps(record))
        assert rows_sessions(record) == (sessions[1:] if name == "again" else sessions)
    assert cell_platform(tmp_path / "again") == "AVX2-Here"
    assert cell_platform(tmp_path / "resumed") == "mixed"  # both sessions' work is in its rows
    assert cell_commit(tmp_path / "resumed") == "mixed"


def test_verify_each_commit_reruns_another_commits_cells_with_its_own_code(
    write_suite, tmp_path, capsys, monkeypatch
):
    head = provenance.git_state()  # the real one: the worktree is made of this commit
    if not head["sha"]:
        pytest.skip("not a git checkout")
    monkeypatch.setattr(
        provenance, "git_state", lambda root=None: {"sha": head["sha"], "dirty": False}
    )
    results = tmp_path / "results"
    assert (
        main(["run", str(write_suite(small_suite())), "--results", str(results), "--workers", "1"])
        == 0
    )
    monkeypatch.setattr(provenance, "git_state", lambda root=None: {"sha": "def", "dirty": False})
    capsys.readouterr()
    code = main(["verify", str(results), "--steps", "200", "--each-commit"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"1 finished cells ran at {head['sha'][:12]}: verifying from a worktree of it" in out
    assert f"  [{head['sha'][:12]}] same " in out  # the worktree's own verify, its verdict
    audit = read_json(results / "verify.json")["audits"][head["sha"]]
    assert audit["ok"] and audit["checkout"]["git"]["sha"] == head["sha"]
    assert audit["results"] == str(results.resolve()) and len(audit["cells"]) == 1
    worktrees = subprocess.run(
        ["git", "-C", str(provenance.REPO_ROOT), "worktree", "list"], capture_output=True, text=True
    ).stdout
    assert "verify-at-" not in worktrees  # the temporary worktree is gone
