"""Fuzzing `run` end to end: whatever a suite file and its --set values hold, the command either
refuses it (exit 2, one line per problem, no traceback, nothing written) or plans cells whose run
folders all lie inside the results folder. No cell is trained: the launcher is replaced."""

from __future__ import annotations

import os
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from benchmark.__main__ import main
from benchmark.launchers import local
from tests.helpers import small_suite

_scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**40), 2**40),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.sampled_from(["..", ".", "../x", "/tmp", "gym/Pendulum-v1", "sac", "-1", "1e9", "~"]),
)
_values = st.recursive(
    _scalars,
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)
_keys = st.sampled_from(
    [
        "name",
        "tasks",
        "algorithms",
        "seeds",
        "budget",
        "eval",
        "eval.interval",
        "eval.episodes",
        "variants",
        "checkpoint",
        "checkpoint.interval",
        "include_base",
        "device",
        "bogus",
        "algorithms.sac.batch_size",
        "tasks.0",
    ]
)


@st.composite
def suite_and_sets(draw):
    suite = small_suite()
    for _ in range(draw(st.integers(0, 3))):
        key = draw(_keys).split(".")[0]
        if draw(st.booleans()):
            suite.pop(key, None)
        else:
            suite[key] = draw(_values)
    sets = [
        f"{draw(_keys)}={yaml.safe_dump(draw(_values), default_flow_style=True).strip()}"
        if draw(st.booleans())
        else draw(st.text(max_size=12))
        for _ in range(draw(st.integers(0, 2)))
    ]
    return suite, sets


class _Planned(Exception):
    pass


@settings(
    max_examples=120,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(suite_and_sets(), st.booleans())
def test_run_never_crashes_and_never_writes_outside(tmp_path_factory, monkeypatch, case, as_text):
    suite, sets = case
    root = tmp_path_factory.mktemp("fuzz")
    path = root / "suite.yaml"
    path.write_text(yaml.safe_dump(suite) if not as_text else str(suite))
    results = root / "out" / "results"
    planned: list[Path] = []

    def fake_launch(cells, where, **kwargs):
        planned.extend(c.folder(where) for c in cells)
        raise _Planned

    monkeypatch.setattr(local, "launch", fake_launch)
    argv = ["run", str(path), "--results", str(results)]
    # `--set=VALUE`: a value that starts with "-" would otherwise be argparse's to refuse
    argv += [f"--set={value}" for value in sets]
    before = set(os.listdir(root))
    try:
        code = main(argv)
    except _Planned:
        assert planned
        for folder in planned:
            assert folder.resolve().parent == results.resolve(), folder
        return
    assert code == 2
    assert set(os.listdir(root)) == before, "a refused suite writes nothing"
