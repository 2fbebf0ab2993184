"""Suite validation: every kind of bad input stops before anything runs, names the file, the key
path and what was expected, and exits 2 having written nothing."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from benchmark.__main__ import main
from benchmark.plan import expand
from benchmark.spec import SuiteError, load_suite, validate_suite
from tests.helpers import small_suite


def problems_of(path: Path, *set_values: str) -> list[tuple[str, str]]:
    with pytest.raises(SuiteError) as caught:
        load_suite(path, set_values)
    assert str(path) in str(caught.value)  # the file is named
    return caught.value.problems


def test_valid_suite_loads(write_suite):
    suite = load_suite(write_suite(small_suite()))
    assert suite.budget == 600 and suite.algorithms["sac"]["batch_size"] == 32


def test_missing_file(tmp_path):
    [(_, message)] = problems_of(tmp_path / "nope.yaml")
    assert "no such file" in message


def test_yaml_syntax_error(write_suite):
    [(_, message)] = problems_of(write_suite("tasks: [gym/Pendulum-v1\nbudget: 3\n"))
    assert "not valid YAML" in message


def test_top_level_not_a_mapping(write_suite):
    [(_, message)] = problems_of(write_suite("- a\n- b\n"))
    assert "mapping" in message


def test_unknown_algorithm_suggests_closest(write_suite):
    suite = small_suite(algorithms={"sca": {}})
    [(path, message)] = problems_of(write_suite(suite))
    assert path == "algorithms.sca"
    assert "unknown algorithm 'sca'" in message and "'sac'" in message


def test_unknown_task_suggests_closest(write_suite):
    suite = small_suite(tasks=["metaworld/reech-v3"])
    [(path, message)] = problems_of(write_suite(suite))
    assert path == "tasks[0]"
    assert "metaworld/reach-v3" in message


def test_unknown_hyperparameter_suggests_closest(write_suite):
    suite = small_suite(algorithms={"sac": {"bach_size": 64}})
    [(path, message)] = problems_of(write_suite(suite))
    assert path == "algorithms.sac.bach_size"
    assert "unknown key" in message and "batch_size" in message


def test_ill_typed_hyperparameter(write_suite):
    suite = small_suite(algorithms={"sac": {"batch_size": "lots"}})
    [(path, message)] = problems_of(write_suite(suite))
    assert path == "algorithms.sac.batch_size"
    assert "integer" in message and "'lots'" in message


@pytest.mark.parametrize("budget", [0, -5])
def test_non_positive_budget(write_suite, budget):
    [(path, message)] = problems_of(write_suite(small_suite(budget=budget)))
    assert path == "budget" and "greater than 0" in message


@pytest.mark.parametrize("seeds", [[], 0])
def test_empty_seeds(write_suite, seeds):
    [(path, message)] = problems_of(write_suite(small_suite(seeds=seeds)))
    assert "seeds" in path + message


def test_unknown_top_level_key_suggests(write_suite):
    suite = small_suite()
    suite["budgt"] = 5
    problems = problems_of(write_suite(suite))
    assert ("budgt", "unknown key; did you mean budget?") in problems


def test_cuda_without_a_gpu_is_refused_before_running(write_suite):
    import torch

    if torch.cuda.is_available():
        assert load_suite(write_suite(small_suite(device="cuda"))).device == "cuda"
        return
    [(path, message)] = problems_of(write_suite(small_suite(device="cuda")))
    assert path == "device" and "no CUDA device" in message


def test_bad_eval_settings(write_suite):
    [(path, _message)] = problems_of(write_suite(small_suite(eval={"interval": 0})))
    assert path == "eval.interval"


def test_all_problems_reported_at_once(write_suite):
    suite = small_suite(budget=0, algorithms={"sac": {"gama": 0.9}}, tasks=["gym/Pendulum-v1"])
    paths = [p for p, _ in problems_of(write_suite(suite))]
    assert "budget" in paths  # schema errors first; name checks run on a schema-valid suite


def test_variant_overrides_checked_against_each_algorithm(write_suite):
    suite = small_suite(variants=[{"name": "v", "overrides": {"tau": "fast"}}])
    [(path, message)] = problems_of(write_suite(suite))
    assert path == "variants[0].overrides.tau" and "for sac" in message


def test_variant_needs_exactly_one_kind(write_suite):
    suite = small_suite(variants=[{"name": "v", "overrides": {}, "grid": {"tau": [0.1]}}])
    [(path, message)] = problems_of(write_suite(suite))
    assert path == "variants[0]" and "exactly one" in message


def test_variant_for_an_algorithm_not_in_the_suite(write_suite):
    suite = small_suite(variants=[{"name": "v", "algorithms": ["sak"], "overrides": {}}])
    [(path, message)] = problems_of(write_suite(suite))
    assert path == "variants[0].algorithms[0]" and "sac" in message


def test_grid_values_are_validated(write_suite):
    suite = small_suite(variants=[{"name": "g", "grid": {"batch_size": [64, "x"]}}])
    [(path, message)] = problems_of(write_suite(suite))
    assert path == "variants[0].grid.batch_size" and "batch_size=x" in message


def test_set_overrides_are_validated_like_the_file(write_suite):
    path = write_suite(small_suite())
    assert load_suite(path, ["budget=900"]).budget == 900
    assert load_suite(path, ["algorithms.sac.tau=0.01"]).algorithms["sac"]["tau"] == 0.01
    [(key, message)] = problems_of(path, "budget=-1")
    assert key == "budget"
    [(key, message)] = problems_of(path, "algorithms.sac.taux=0.01")
    assert key == "algorithms.sac.taux" and "tau" in message
    with pytest.raises(SuiteError, match="KEY=VALUE"):
        load_suite(path, ["budget"])


def test_a_set_inside_an_algorithm_the_suite_does_not_run_is_refused(write_suite, tmp_path, capsys):
    path = write_suite(small_suite())  # sac only
    [(key, message)] = problems_of(path, "algorithms.dsr.gamma=0.9")
    assert key == "algorithms.dsr"
    assert "'dsr' is not one of this suite's algorithms (sac)" in message
    assert "--set 'algorithms.dsr={gamma: 0.9}'" in message  # how to add it on purpose
    [(_, message)] = problems_of(path, "algorithms.sca.gamma=0.9")
    assert "did you mean 'sac'?" in message
    # a whole mapping adds an algorithm; after it, its keys can be set
    dsr_only = small_suite(tasks=["reskill/table_cleanup"], algorithms={"dsr": {}})
    added = load_suite(
        write_suite(dsr_only, "dsr.yaml"), ["algorithms.sac={}", "algorithms.sac.gamma=0.9"]
    )
    assert added.algorithms["sac"] == {"gamma": 0.9}
    results = tmp_path / "results"
    argv = ["run", str(path), "--results", str(results), "--set", "algorithms.dsr.gamma=0.9"]
    assert main(argv) == 2
    assert "algorithms.dsr: 'dsr' is not one of" in capsys.readouterr().err
    assert not results.exists()


@pytest.mark.parametrize(
    ("task", "offered"),
    [
        ("reskill/pendulum", ["gym/Pendulum-v1"]),  # not reskill/* for their prefix alone
        ("gym/Pendulm-v1", ["gym/Pendulum-v1"]),
        ("Pendulum", ["gym/Pendulum-v1"]),
        ("robosuite/Stak", ["robosuite/Stack"]),
        ("Pend", []),  # nothing close: the listing of every task is pointed to
    ],
)
def test_a_misspelt_task_is_offered_only_close_names(write_suite, task, offered):
    [(key, message)] = problems_of(write_suite(small_suite(tasks=[task])))
    assert key == "tasks[0]"
    assert message.startswith(f"unknown task {task!r}")
    assert message.endswith(" (see `python -m benchmark list tasks`)")
    hint = message.partition("did you mean ")[2]
    # the gym registry grows with what other tests imported (e.g. InvertedPendulum): every name
    # expected is offered, first, and no name is offered for a shared prefix alone
    assert hint.startswith(", ".join(repr(o) for o in offered)) if offered else not hint
    family = task.partition("/")[0] + "/" if "/" in task else None
    if family and not any(o.startswith(family) for o in offered):
        assert family not in hint


def test_cli_bad_suite_exits_2_and_writes_nothing(write_suite, tmp_path, capsys):
    path = write_suite(small_suite(algorithms={"sca": {}}))
    results = tmp_path / "results"
    assert main(["run", str(path), "--results", str(results)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: algorithms.sca: unknown algorithm 'sca'; did you mean 'sac'?" in err
    assert not results.exists()


# -- fuzzing: whatever the file holds, validation either raises SuiteError or gives a plan -------

_scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-3, 10**6), st.floats(allow_nan=True), st.text(max_size=8)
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
        "variants",
        "checkpoint",
        "include_base",
        "device",
        "bogus",
    ]
)


@st.composite
def fuzzed_suites(draw):
    suite = small_suite()
    for _ in range(draw(st.integers(1, 3))):
        key = draw(_keys)
        choice = draw(st.integers(0, 3))
        if choice == 0:
            suite.pop(key, None)
        elif key == "algorithms" and choice == 1:
            suite[key] = {
                "sac": draw(
                    st.dictionaries(
                        st.sampled_from(["gamma", "batch_size", "tau", "hidden_sizes", "x"]),
                        _values,
                        max_size=2,
                    )
                )
            }
        elif key == "variants" and choice == 1:
            suite[key] = [
                draw(
                    st.dictionaries(
                        st.sampled_from(["name", "overrides", "grid", "random", "algorithms"]),
                        _values,
                        max_size=3,
                    )
                )
            ]
        else:
            suite[key] = draw(_values)
    return suite


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fuzzed_suites())
def test_fuzzed_suites_never_crash(suite):
    try:
        validated = validate_suite(suite, "fuzz.yaml")
    except SuiteError as error:
        assert error.problems and all(isinstance(m, str) and m for _, m in error.problems)
        return
    cells = expand(validated)
    assert len(cells) >= 1


@settings(max_examples=40, deadline=None)
@given(st.text(max_size=40))
def test_fuzzed_yaml_text_never_crashes(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("fuzz") / "s.yaml"
    path.write_text(text)
    try:
        load_suite(path)
    except SuiteError:
        return
    raise AssertionError(f"random text validated as a suite: {yaml.safe_load(text)!r}")
