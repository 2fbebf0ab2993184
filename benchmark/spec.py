"""Suite files: their typed schema, loading, `--set` overrides and validation.

A suite is tasks × algorithms × (base + variants) × seeds, with one budget and one evaluation
protocol for all of its cells:

    name: smoke
    tasks: [gym/Pendulum-v1]
    algorithms:            # registry name -> config overrides ({} for the published defaults)
      sac: {learning_starts: 500}
    seeds: [0, 1]          # or a count: `seeds: 3` means [0, 1, 2]
    budget: 5000           # env steps per run
    eval: {interval: 1000, episodes: 5}
    variants:              # optional: ablations (overrides) and sweeps (grid or seeded random)
      - {name: small_batch, algorithms: [sac], overrides: {batch_size: 64}}
      - {name: lr, grid: {policy_lr: [1.0e-4, 1.0e-3]}}
      - name: rand
        random: {samples: 4, seed: 0, space: {tau: {log_uniform: [1.0e-3, 1.0e-1]}}}

Everything is checked before anything runs: the YAML, the schema, the algorithm and task names
(with the closest valid names), and every override against its algorithm's typed config. A bad file
raises `SuiteError` listing each problem as `file: key.path: what was expected`.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, Field, ValidationError, field_validator

from algorithms.plugins import UnknownNameError
from algorithms.registry import get_algorithm
from benchmark.requirements import missing_note
from benchmark.tasks import get_task
from benchmark.variants import SchemaModel, Variant, variant_points


class SuiteError(ValueError):
    """A suite that cannot run. `problems` holds (key path, message) pairs; `sources` names,
    problem by problem, what to blame: the file, or the `--set KEY=VALUE` that set the key."""

    def __init__(
        self,
        source: str,
        problems: Sequence[tuple[str, str]],
        sources: Sequence[str] | None = None,
    ) -> None:
        self.source = source
        self.problems = list(problems)
        self.sources = list(sources) if sources is not None else [source] * len(self.problems)
        lines = [
            f"{where}: {path}: {message}" if path else f"{where}: {message}"
            for where, (path, message) in zip(self.sources, self.problems, strict=True)
        ]
        super().__init__("\n".join(lines))


class EvalSettings(SchemaModel):
    interval: Annotated[int, Field(gt=0)]
    """Evaluate every this many env steps (and at step 0 and at the end of the budget)."""
    episodes: Annotated[int, Field(gt=0)] = 10
    """Episodes of the deterministic policy per evaluation, on separately seeded eval envs."""


class CheckpointSettings(SchemaModel):
    interval: Annotated[int, Field(gt=0)] | None = None
    """Checkpoint at the first episode start at least this many env steps after the last one
    (default: the eval interval)."""
    keep: bool = False
    """Keep the last checkpoint after a run finishes (it holds the replay buffer: large)."""


MAX_SEED = 2**32 - 1
"""Seeds are 0..2**32-1 (numpy's legacy global seeding and SeedSequence take no negative seed)."""
MAX_SEEDS = 10_000
"""The largest seed count `seeds: N` may give (a typo like `seeds: 1000000` is not a plan)."""


class Suite(SchemaModel):
    name: Annotated[
        str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
    ]
    """Suite name; results go to results/<name>/ by default. Defaults to the file's stem.
    Letters, digits, '_', '.', '-', starting with a letter or digit (it names a folder: never
    '.' or '..')."""
    description: str = ""
    tasks: Annotated[list[str], Field(min_length=1)]
    """Registry names of the tasks (`python -m benchmark list`)."""
    algorithms: Annotated[dict[str, dict[str, Any]], Field(min_length=1)]
    """Registry name -> config overrides (an empty mapping for the published defaults)."""
    seeds: Annotated[list[Annotated[int, Field(ge=0, le=MAX_SEED)]], Field(min_length=1)]
    """Seeds of every cell, each in 0..2**32-1 (a count N in the file means 0..N-1)."""
    budget: Annotated[int, Field(gt=0)]
    """Env steps per run."""
    eval: EvalSettings
    checkpoint: CheckpointSettings = CheckpointSettings()
    variants: list[Variant] = Field(default_factory=list)
    include_base: bool = True
    """Also run each algorithm without any variant (the base of every ablation)."""
    device: Literal["cpu", "cuda", "auto"] = "cpu"
    """Torch device of the runs; 'auto' takes CUDA when available."""

    @field_validator("seeds", mode="before")
    @classmethod
    def _expand_seed_count(cls, value: Any) -> Any:
        if isinstance(value, int) and not isinstance(value, bool):
            if value <= 0:
                raise ValueError(f"a seed count must be positive (got {value})")
            if value > MAX_SEEDS:
                raise ValueError(f"a seed count is at most {MAX_SEEDS} (got {value})")
            return list(range(value))
        return value


# ----------------------------------------------------------------------------------------------
# Loading


Problem = tuple[str, str]
"""A problem of a suite: (key path, what was expected)."""
SetAssignment = tuple[list[str], Any, str]
"""A parsed `--set`: (key path, YAML-parsed value, the original `KEY=VALUE` text)."""


def _set_source(text: str, file: str = "") -> str:
    return f"--set {text}" + (f" (applied to {file})" if file else "")


def parse_set(assignments: Sequence[str]) -> list[SetAssignment]:
    """`KEY=VALUE` strings → (key path, YAML-parsed value, text). SuiteError lists every bad one."""
    parsed: list[SetAssignment] = []
    problems: list[tuple[str, str]] = []
    sources: list[str] = []
    for text in assignments:
        key, sep, value = text.partition("=")
        if not sep or not key or any(not part for part in key.split(".")):
            problems.append(("", "expected KEY=VALUE with a dotted KEY, e.g. budget=2000"))
            sources.append(_set_source(text))
            continue
        try:
            parsed.append((key.split("."), yaml.safe_load(value), text))
        except yaml.YAMLError as error:
            problems.append((key, f"value is not valid YAML: {_yaml_problem(error)}"))
            sources.append(_set_source(text))
    if problems:
        raise SuiteError("--set", problems, sources)
    return parsed


def apply_set(raw: dict[str, Any], assignments: Sequence[SetAssignment], source: str) -> None:
    """Set each key path in the raw suite mapping (creating mappings; numeric parts index lists).

    A path that cannot be set is blamed on its `--set` (`source` is the suite file)."""
    problems: list[tuple[str, str]] = []
    sources: list[str] = []
    for path, value, text in assignments:
        blame = _set_source(text, source)
        absent = _absent_algorithm(raw, path, text)
        if absent is not None:
            problems.append(absent)
            sources.append(blame)
            continue
        node: Any = raw
        for depth, part in enumerate(path):
            last = depth == len(path) - 1
            where = ".".join(path[: depth + 1])
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    problems.append((where, f"no list item {part!r} (the list has {len(node)})"))
                    sources.append(blame)
                    break
                if last:
                    node[int(part)] = value
                else:
                    node = node[int(part)]
            elif isinstance(node, dict):
                if last:
                    node[part] = value
                else:
                    if node.get(part) is None:
                        node[part] = {}
                    node = node[part]
            else:
                problems.append((where, f"cannot set a key inside a {_kind_of(node)}"))
                sources.append(blame)
                break
    if problems:
        raise SuiteError(source, problems, sources)


def _absent_algorithm(raw: Mapping[str, Any], path: Sequence[str], text: str) -> Problem | None:
    """A `--set` of a key inside an algorithm the suite does not run: refused (a typo or the
    wrong suite would otherwise add the algorithm with that one key). Adding an algorithm takes
    its whole mapping (`--set 'algorithms.dsr={}'`), which says so on purpose."""
    algorithms = raw.get("algorithms")
    if len(path) < 3 or path[0] != "algorithms" or not isinstance(algorithms, dict):
        return None
    name = path[1]
    if name in algorithms:
        return None
    names = [str(n) for n in algorithms]
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.6)
    value = text.partition("=")[2] if len(path) == 3 else "..."
    return (
        f"algorithms.{name}",
        f"{name!r} is not one of this suite's algorithms ({', '.join(names) or 'none'})"
        f"{did_you_mean(close)}; a --set inside an algorithm overrides one the suite runs. "
        f"To add {name}, give its whole config: --set 'algorithms.{name}={{{path[2]}: {value}}}' "
        f"('{{}}' for its defaults)",
    )


def _kind_of(value: Any) -> str:
    """A YAML reader's name for a parsed value's type."""
    if value is None:
        return "null"
    for kind, name in (
        (bool, "boolean"),
        (int, "number"),
        (float, "number"),
        (str, "string"),
        (list, "list"),
        (dict, "mapping"),
    ):
        if isinstance(value, kind):
            return name
    return type(value).__name__


def _yaml_problem(error: yaml.YAMLError) -> str:
    """A YAML error in one line, located by line and column (not by PyYAML's stream name)."""
    if isinstance(error, yaml.MarkedYAMLError):
        mark = error.problem_mark or error.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        what = "; ".join(str(p) for p in (error.context, error.problem) if p)
        return where + (what or type(error).__name__)
    return " ".join(str(error).split())


_REQUIRED_KEYS = "tasks, algorithms, seeds, budget, eval"


def read_suite_file(path: Path) -> dict[str, Any]:
    """The raw mapping of a suite file, or SuiteError naming what is wrong with the file."""
    source = str(path)
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        raise SuiteError(source, [("", "no such file")]) from None
    except IsADirectoryError:
        raise SuiteError(source, [("", "is a folder, not a suite file")]) from None
    except (OSError, UnicodeDecodeError) as error:
        raise SuiteError(source, [("", f"cannot read the file ({error})")]) from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise SuiteError(source, [("", f"not valid YAML: {_yaml_problem(error)}")]) from None
    except RecursionError:
        raise SuiteError(source, [("", "not valid YAML: nested too deeply")]) from None
    if raw is None:
        raise SuiteError(
            source, [("", "the file is empty; a suite needs at least: " + _REQUIRED_KEYS)]
        )
    if not isinstance(raw, dict):
        raise SuiteError(
            source,
            [("", f"expected a mapping of suite keys ({_REQUIRED_KEYS}), got a {_kind_of(raw)}")],
        )
    return raw


def load_suite(path: Path | str, set_values: Sequence[str] = ()) -> Suite:
    """Read, override, and fully validate a suite file. Raises SuiteError; never runs anything.

    Every problem is listed at once, each blamed on the file or on the `--set` that made it."""
    path = Path(path)
    raw = read_suite_file(path)
    named = "name" in raw
    raw.setdefault("name", path.stem)
    assignments = parse_set(set_values)
    apply_set(raw, assignments, str(path))
    try:
        return validate_suite(raw, str(path), assignments)
    except SuiteError as error:
        if named:
            raise
        problems = [
            (key, f"{message} (the default name is the file's stem: set `name:`)")
            if key == "name" and where == str(path)
            else (key, message)
            for where, (key, message) in zip(error.sources, error.problems, strict=True)
        ]
        raise SuiteError(error.source, problems, error.sources) from None


def validate_suite(
    raw: Mapping[str, Any], source: str, assignments: Sequence[SetAssignment] = ()
) -> Suite:
    """The validated suite, or SuiteError with every problem: schema errors and, for whatever
    parts of the file are well-formed, unknown names and bad overrides too."""
    try:
        suite = Suite.model_validate(raw)
    except ValidationError as error:
        problems = [_describe(e, Suite) for e in error.errors()]
        problems += [p for p in _check_raw_names(raw) if p not in problems]
        raise SuiteError(source, problems, _blame(problems, source, assignments)) from None
    problems = _check_names_and_overrides(suite)
    if problems:
        raise SuiteError(source, problems, _blame(problems, source, assignments))
    return suite


def _blame(
    problems: Sequence[tuple[str, str]], source: str, assignments: Sequence[SetAssignment]
) -> list[str]:
    """Per problem: the last `--set` whose key is the problem's key, inside it or around it."""

    def within(inner: str, outer: str) -> bool:
        return inner == outer or inner.startswith((outer + ".", outer + "["))

    out = []
    for path, _ in problems:
        blamed = source
        for keys, _, text in assignments:
            key = _loc([int(k) if k.isdigit() else k for k in keys])
            if path and (within(path, key) or within(key, path)):
                blamed = _set_source(text, source)
        out.append(blamed)
    return out


def _check_raw_names(raw: Mapping[str, Any]) -> list[tuple[str, str]]:
    """Unknown names and bad overrides in the well-formed parts of a suite that failed its schema
    (so that a schema error elsewhere does not hide them)."""
    problems: list[tuple[str, str]] = []
    tasks = raw.get("tasks")
    if isinstance(tasks, list):
        for i, task in enumerate(tasks):
            if isinstance(task, str):
                problems += _check_task(i, task)
    algorithms = raw.get("algorithms")
    if isinstance(algorithms, dict):
        for name, overrides in algorithms.items():
            if not isinstance(name, str):
                continue
            try:
                get_algorithm(name)
            except UnknownNameError as error:
                problems.append((f"algorithms.{name}", _unknown(error)))
                continue
            if isinstance(overrides, dict) and all(isinstance(k, str) for k in overrides):
                problems += check_overrides(name, overrides, f"algorithms.{name}")
    return problems


def _check_task(i: int, task: str) -> list[tuple[str, str]]:
    try:
        spec = get_task(task)
    except UnknownNameError as error:
        return [(f"tasks[{i}]", _unknown(error))]
    except Exception as error:  # a task family that cannot build this name says why
        return [(f"tasks[{i}]", f"task {task!r} cannot be used: {_one_line(error)}")]
    absent = missing_note(spec.requires)
    if absent:  # caught here, before a results folder or an artifact lock is written
        return [(f"tasks[{i}]", f"task {task!r} {absent}")]
    return []


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


def _loc(loc: Sequence[Any]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _describe(error: Mapping[str, Any], model: type[BaseModel] | None) -> tuple[str, str]:
    """A pydantic error as (key path, message), with did-you-mean for unknown keys."""
    loc = [p for p in error["loc"] if not _is_union_tag(p)]
    path = _loc(loc)
    if error["type"] == "extra_forbidden":
        fields = _fields_at(model, loc[:-1])
        close = difflib.get_close_matches(str(loc[-1]), fields, n=3, cutoff=0.5)
        hint = (
            f"; did you mean {', '.join(close)}?"
            if close
            else (f"; valid keys: {', '.join(fields)}" if fields else "")
        )
        return path, f"unknown key{hint}"
    if error["type"] == "missing":
        return path, "required key is missing"
    if error["type"] == "string_pattern_mismatch":
        return path, (
            "expected letters, digits, '_', '.' or '-'"
            + (", starting with a letter or digit" if "^[A-Za-z0-9][" in str(error["msg"]) else "")
            + f" (got {error.get('input')!r})"
        )
    message = str(error["msg"]).removeprefix("Value error, ")
    if error["type"] == "value_error":  # our own validators' messages say what they got
        return path, message
    got = error.get("input")
    text = repr(got)
    shown = text if len(text) < 60 else f"a {_kind_of(got)}"
    return path, f"{message} (got {shown})"


def _is_union_tag(part: Any) -> bool:
    # pydantic names union members in the location ('Choice', 'tuple[float, float]', ...)
    return isinstance(part, str) and (part[:1].isupper() or "[" in part)


def _fields_at(model: type[BaseModel] | None, loc: Sequence[Any]) -> list[str]:
    """Field names of the (nested) model at a location, for suggestions."""
    current: Any = model
    for part in loc:
        if isinstance(part, int) or current is None:
            continue
        field = getattr(current, "model_fields", {}).get(part)
        if field is None:
            return []
        annotation = field.annotation
        current = _model_in(annotation)
    return sorted(getattr(current, "model_fields", {})) if current is not None else []


def _model_in(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _check_names_and_overrides(suite: Suite) -> list[tuple[str, str]]:
    """Every problem of a schema-valid suite, in the order a reader meets them in the file."""
    problems = _check_tasks(suite)
    if len(set(suite.seeds)) != len(suite.seeds):
        problems.append(("seeds", "seeds must be distinct"))
    algorithm_problems, known = _check_algorithms(suite)
    problems += algorithm_problems
    for i, variant in enumerate(suite.variants):
        problems += _check_variant(suite, i, variant, known)
    if suite.device == "cuda":
        import torch

        if not torch.cuda.is_available():
            problems.append(("device", "'cuda' asked for, but torch sees no CUDA device here"))
    if not suite.include_base and not suite.variants:
        problems.append(("include_base", "false with no variants leaves nothing to run"))
    return problems


def _check_tasks(suite: Suite) -> list[tuple[str, str]]:
    """Unknown tasks, an eval interval past the budget, and skill users on tasks without data."""
    problems: list[tuple[str, str]] = []
    for i, task in enumerate(suite.tasks):
        problems += _check_task(i, task)
    if suite.eval.interval > suite.budget:
        problems.append(
            (
                "eval.interval",
                f"{suite.eval.interval} is larger than the budget ({suite.budget}): only steps 0 "
                f"and {suite.budget} would be evaluated; lower eval.interval (e.g. --set "
                f"eval.interval={max(1, suite.budget // 4)})",
            )
        )
    skill_users = [name for name in suite.algorithms if _needs_skills(name)]
    for i, task in enumerate(suite.tasks):
        family = _data_family(task)
        for name in skill_users if family is None else []:
            problems.append(
                (
                    f"tasks[{i}]",
                    f"{name!r} learns from skills, but task {task!r} has no demonstration-data "
                    "family to extract them from",
                )
            )
    return problems


def _check_algorithms(suite: Suite) -> tuple[list[tuple[str, str]], list[str]]:
    """Unknown algorithms and bad suite overrides; also the algorithms that are known."""
    problems: list[tuple[str, str]] = []
    known: list[str] = []
    for name, overrides in suite.algorithms.items():
        try:
            get_algorithm(name)
        except UnknownNameError as error:
            problems.append((f"algorithms.{name}", _unknown(error)))
            continue
        known.append(name)
        problems += check_overrides(name, overrides, f"algorithms.{name}")
    return problems, known


def _check_variant(
    suite: Suite, i: int, variant: Variant, known: Sequence[str]
) -> list[tuple[str, str]]:
    """A variant's problems: a reused name, algorithms not in the suite, bad overrides."""
    problems: list[tuple[str, str]] = []
    where = f"variants[{i}]"
    if [v.name for v in suite.variants].count(variant.name) > 1:
        problems.append((f"{where}.name", f"variant name {variant.name!r} is used twice"))
    targets = variant.algorithms if variant.algorithms is not None else list(suite.algorithms)
    if not targets:
        problems.append((f"{where}.algorithms", "an empty list applies the variant to nothing"))
    for j, algo in enumerate(targets):
        if algo not in suite.algorithms:
            close = difflib.get_close_matches(algo, list(suite.algorithms), n=3, cutoff=0.5)
            problems.append(
                (
                    f"{where}.algorithms[{j}]",
                    f"{algo!r} is not one of this suite's algorithms{did_you_mean(close)}",
                )
            )
    for algo in (t for t in targets if t in known):
        base = suite.algorithms[algo]
        for label, values in variant_points(variant):
            problems += check_overrides(
                algo, {**base, **values}, f"{where}.{variant.points_key}", label
            )
    return problems


def _needs_skills(algorithm: str) -> bool:
    try:
        return get_algorithm(algorithm).needs_skills  # the entry's: the class is not imported
    except UnknownNameError:
        return False  # reported as unknown elsewhere


def _data_family(task: str) -> str | None:
    try:
        return get_task(task).data_family
    except Exception:  # unknown or unusable: reported elsewhere
        return ""


def did_you_mean(options: Sequence[str]) -> str:
    return f"; did you mean {', '.join(repr(o) for o in options)}?" if options else ""


def _unknown(error: UnknownNameError) -> str:
    hint = did_you_mean([s for s in error.suggestions if _usable(error.kind, s)])
    what = {"task": " tasks", "algorithm": " algorithms"}.get(error.kind, "")
    listed = f" (see `python -m benchmark list{what}`)"
    return f"unknown {error.kind} {error.name!r}{hint}{listed}{error.plugin_note}"


def _usable(kind: str, name: str) -> bool:
    """Whether a suggested name can be used here (a gymnasium id may need jax, or be discrete)."""
    try:
        if kind == "task":
            get_task(name)
        else:
            get_algorithm(name)
    except Exception:
        return False
    return True


def check_overrides(
    algorithm: str, overrides: Mapping[str, Any], where: str, label: str = ""
) -> list[tuple[str, str]]:
    """Problems with an override set for `algorithm`, as (key path, message) pairs."""
    entry = get_algorithm(algorithm)
    suffix = f" (for {algorithm}{', ' + label if label else ''})"
    try:
        entry.make_config(overrides)
    except ValidationError as error:
        out = []
        for e in error.errors():
            path, message = _describe(e, entry.config_class)
            out.append((f"{where}.{path}", message + suffix))
        return out
    except ValueError as error:
        return [(where, f"{error}{suffix}")]
    return []
