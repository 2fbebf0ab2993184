"""Refactoring changes no number: the report's tables for a fixed synthetic results folder, the
evaluation and training-episode rows of two short seeded runs (a flat and a skill-based one) and a
small skill model's content key and weights are reproduced byte for byte against the copies in
`tests/golden/`, recorded before the architecture refactor.

The runs and the skill model are floats from torch, MKL and numpy, whose kernels differ between
CPUs: the same seeded run differs in its last digits on a machine with other kernels
(`benchmark.provenance.numerics_platform`). Their copies for such a machine live in
`tests/golden/platforms/<platform>/` and are used there; elsewhere the copies in `tests/golden/`
(recorded on the first development machine). A platform's copies are recorded from a commit whose
default copies pass on their own machine, so both sets hold the same code's numbers.

To re-record after a change that is meant to change numbers: `GOLDEN_UPDATE=1 pytest
tests/test_golden.py` (the default copies; `GOLDEN_UPDATE=platform` this machine's platform
copies), and say why in the commit message. A session sees one platform, so a change to a run's
numbers also bumps that run's version in `NUMERICS` and re-records the copies it can; each copy set
records the version it holds (`runs/<algorithm>.numerics`), and a run whose copies on this platform
hold an older version is skipped, saying so, until a machine of that platform records them.
"""

from __future__ import annotations

import csv
import hashlib
import io
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from benchmark.__main__ import main
from benchmark.provenance import numerics_platform
from benchmark.report import ReportOptions, generate_report
from benchmark.tasks.base import Reference, Score
from tests.helpers import only_run
from tests.synthetic_results import (
    SyntheticSuite,
    SyntheticTask,
    synthetic_lookup,
    write_synthetic_results,
)

GOLDEN = Path(__file__).parent / "golden"
RECORDING = os.environ.get("GOLDEN_UPDATE")
UPDATE = RECORDING in ("1", "platform")
PLATFORM = GOLDEN / "platforms" / numerics_platform()
PLATFORM_DEPENDENT = ("runs/", "skills/")
"""Golden files whose floats come from the CPU's kernels (the report's tables do not)."""

TASKS = [
    SyntheticTask(
        "synthetic/ret",
        Score("return", -100.0, 0.0),
        (Reference("Paper (2022), Fig. 1", "sac", "return", -30.0, 9000),),
    ),
    SyntheticTask("synthetic/succ", Score("success", 0.0, 1.0)),
    SyntheticTask("synthetic/raw", None),
]
FAST = {"reps": 300, "profile_reps": 100, "task_reps": 300, "curve_reps": 100}
NUMERICS = {"sac": 3, "dsr": 1}
"""The version of each golden run's numbers, bumped by a change meant to change them. sac 2: the
critics' one-output layer as a matrix-vector product per member (`EnsembleLinear`, 2026-12-24).
sac 3: an evaluation due at a step runs at the next env call, after the update that
follows the step (2026-12-25)."""

TINY_SKILLS: dict[str, Any] = {
    "dataset_episodes": 12,
    "epochs": 2,
    "batch_size": 16,
    "validation_segments": 50,
    "encoder_hidden": 32,
    "decoder_hidden": [32, 32],
    "flow_hidden": 32,
}
SAC_SUITE: dict[str, Any] = {
    "name": "golden-sac",
    "tasks": ["gym/Pendulum-v1"],
    "algorithms": {
        "sac": {
            "learning_starts": 200,
            "batch_size": 32,
            "hidden_sizes": [32, 32],
            "log_interval": 50,
        }
    },
    "seeds": [0],
    "budget": 600,
    "eval": {"interval": 200, "episodes": 2},
}
DSR_SUITE: dict[str, Any] = {
    "name": "golden-dsr",
    "tasks": ["reskill/place_multigoal"],
    "algorithms": {
        "dsr": {
            "skills": {"preset": "reskill", "overrides": TINY_SKILLS},
            "hl_steps_per_epoch": 6,
            "hidden_sizes": [16, 16],
            "train_pi_iters": 5,
            "train_v_iters": 5,
        },
    },
    "seeds": [0],
    "budget": 600,
    "eval": {"interval": 200, "episodes": 2},
}


def curve(method: str, task: str, seed: int, steps: np.ndarray) -> np.ndarray:
    """A different score at every evaluation, method and seed: every statistic is exercised."""
    offset = {"sac": 0.5, "ppo": 0.3, "sac:small": 0.4}.get(method, 0.2)
    return np.asarray(offset + 0.07 * seed + 0.013 * np.arange(len(steps)), dtype=float)


def golden_path(name: str) -> Path:
    """Where golden file `name` is for this machine: its platform's copy if there is one."""
    to_platform = RECORDING == "platform" or (PLATFORM / name).is_file()
    if name.startswith(PLATFORM_DEPENDENT) and to_platform:
        return PLATFORM / name
    return GOLDEN / name


def check(name: str, produced: bytes) -> None:
    """Compare `produced` with the golden file `name` byte for byte (update mode: record it)."""
    path = golden_path(name)
    if UPDATE:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(produced)
        return
    assert path.is_file(), f"no golden copy of {name}: record one with GOLDEN_UPDATE=1"
    assert produced == path.read_bytes(), f"{name} differs from its golden copy"


def without_columns(text: str, dropped: set[str]) -> bytes:
    """The CSV `text` without the columns in `dropped` (wall-clock times differ between runs)."""
    rows = list(csv.reader(io.StringIO(text)))
    keep = [i for i, name in enumerate(rows[0]) if name not in dropped]
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerows([[row[i] for i in keep] for row in rows])
    return out.getvalue().encode()


def test_report_tables_are_unchanged(tmp_path):
    suite = SyntheticSuite(
        "golden-synth",
        TASKS,
        ["sac", "ppo"],
        [0, 1, 2],
        curve,
        evaluations=8,
        variants=[
            {"name": "small", "algorithms": ["sac"], "overrides": {"batch_size": 64}},
            {"name": "lr", "algorithms": ["sac"], "grid": {"policy_lr": [1.0e-4, 1.0e-3]}},
        ],
        statuses={("ppo", "synthetic/raw", 2): "failed"},
        episodes_per_interval=2,
    )
    results = write_synthetic_results(tmp_path / "results", suite)
    options = ReportOptions(**FAST, lookup=synthetic_lookup(TASKS))
    output = generate_report(results, tmp_path / "report", options)
    tables = sorted((output.out / "tables").iterdir())
    assert tables, "the report wrote no tables"
    names = [t.name for t in tables]
    check("report_tables/index.txt", ("\n".join(names) + "\n").encode())
    for table in tables:
        check(f"report_tables/{table.name}", table.read_bytes())


def weights_digest(model_file: Path) -> str:
    """sha256 over the skill model's parameter names, shapes and bytes (not the zip container,
    whose member names depend on the file name it was saved under)."""
    saved = torch.load(model_file, weights_only=False)
    digest = hashlib.sha256()
    for name, tensor in sorted(saved["state_dict"].items()):
        array = tensor.detach().cpu().contiguous().numpy()
        digest.update(f"{name}:{tuple(array.shape)}:{array.dtype}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def recorded_numerics(algorithm: str) -> int:
    """The numbers' version that this platform's copies of `algorithm`'s run hold (1: before
    versions were recorded)."""
    path = golden_path(f"runs/{algorithm}.numerics")
    return int(path.read_text()) if path.is_file() else 1


@pytest.mark.parametrize("algorithm", ["sac", "dsr"])
def test_seeded_run_is_unchanged(algorithm, write_suite, tmp_path):
    """A seeded run's evaluation, episode and diagnostics rows; DSR's also its skill model's."""
    recorded = recorded_numerics(algorithm)
    if not UPDATE and recorded != NUMERICS[algorithm]:
        pytest.skip(
            f"the golden copies of {algorithm}'s run for {numerics_platform()} hold its numbers "
            f"version {recorded}, the code's is {NUMERICS[algorithm]}: record them on this "
            "platform (GOLDEN_UPDATE=1, or =platform where it has copies of its own)"
        )
    artifacts = tmp_path / "artifacts"
    results = tmp_path / algorithm
    suite = {"sac": SAC_SUITE, "dsr": DSR_SUITE}[algorithm]
    path = write_suite(suite, f"{algorithm}.yaml")
    stores = ["--results", str(results), "--artifacts", str(artifacts)]
    assert main(["run", str(path), *stores, "--workers", "1"]) == 0
    run = only_run(results)
    evals = (run / "evals.csv").read_text()
    check(f"runs/{algorithm}.evals.csv", without_columns(evals, {"wall_time"}))
    check(f"runs/{algorithm}.episodes.csv", (run / "episodes.csv").read_bytes())
    check(f"runs/{algorithm}.diagnostics.jsonl", (run / "diagnostics.jsonl").read_bytes())
    if UPDATE:
        check(f"runs/{algorithm}.numerics", f"{NUMERICS[algorithm]}\n".encode())
    if algorithm == "dsr":
        [skills] = [p for p in (artifacts / "skills").iterdir() if p.is_dir()]
        record = f"key {skills.name}\nweights {weights_digest(skills / 'skill_model.pt')}\n"
        check("skills/tiny_reskill.txt", record.encode())
        check("skills/tiny_reskill.curves.csv", (skills / "curves.csv").read_bytes())


@pytest.mark.skipif(UPDATE, reason="recording")
def test_golden_copies_exist():
    """The comparison above is only as good as the recorded copies: they must be in the tree."""
    assert (GOLDEN / "report_tables" / "index.txt").is_file()
    assert (GOLDEN / "runs" / "dsr.evals.csv").is_file()
