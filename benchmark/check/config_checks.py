"""The config checks: every field documented, unknown keys rejected, the defaults and the
entry's preset valid."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ValidationError

from algorithms.registry import AlgorithmEntry
from benchmark.check.results import CheckResult, result


def check_config_documented(entry: AlgorithmEntry) -> CheckResult:
    """Every config field (and every field of a nested config model) has a description.

    Args:
        entry: the algorithm's registry entry.

    Returns:
        The result, naming each undocumented field.
    """
    missing = [f"{path} has no description" for path in _undocumented(entry.config_class, "")]
    hint = ["write its one-line doc as a string literal under the field"] if missing else []
    return result("config/documented", "every config field has a description", missing + hint)


def _undocumented(model: type[BaseModel], prefix: str) -> list[str]:
    out = []
    for name, info in model.model_fields.items():
        path = f"{prefix}{name}"
        if not (info.description or "").strip():
            out.append(path)
        nested = _model_of(info.annotation)
        if nested is not None:
            out += _undocumented(nested, f"{path}.")
    return out


def _model_of(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()):
        found = _model_of(arg)
        if found is not None:
            return found
    return None


UNKNOWN_KEY = "not_a_config_field"


def check_config_forbids_extra(entry: AlgorithmEntry) -> CheckResult:
    """The config rejects unknown keys (`extra="forbid"`, as `AlgorithmConfig` sets it).

    Args:
        entry: the algorithm's registry entry.

    Returns:
        The result.
    """
    problems = []
    if entry.config_class.model_config.get("extra") != "forbid":
        problems.append(
            f"{entry.config_class.__name__}.model_config has extra="
            f"{entry.config_class.model_config.get('extra')!r}: derive it from AlgorithmConfig"
        )
    try:
        entry.make_config({UNKNOWN_KEY: 1})
    except ValidationError:
        pass
    else:
        problems.append(f"an unknown key {UNKNOWN_KEY!r} was accepted (a typo would be ignored)")
    return result("config/extra-forbidden", "unknown config keys are rejected", problems)


def check_config_defaults_valid(entry: AlgorithmEntry, task: str) -> CheckResult:
    """The defaults (and each per-task default) validate, and round-trip through JSON (as a
    run's config.yaml stores them).

    Args:
        entry: the algorithm's registry entry.
        task: the check's task.

    Returns:
        The result.
    """
    problems = []
    for where in [None, task, *entry.task_defaults]:
        label = "the defaults" if where is None else f"the defaults on {where}"
        try:
            config = entry.make_config({}, where)
            again = entry.config_class.model_validate(config.model_dump(mode="json"))
        except (ValidationError, ValueError) as error:
            problems.append(f"{label} do not validate: {' '.join(str(error).split())}")
            continue
        if again != config:
            problems.append(f"{label} change in a JSON round trip: {config!r} vs {again!r}")
    return result(
        "config/defaults-valid", "the defaults validate and round-trip through JSON", problems
    )


def check_preset_valid(entry: AlgorithmEntry) -> CheckResult:
    """The entry's preset (`entry.preset`) names config fields and validates against the config.

    Args:
        entry: the algorithm's registry entry.

    Returns:
        The result.
    """
    fields = entry.config_class.model_fields
    problems = [
        f"preset key {key!r} is not a config field" for key in entry.preset if key not in fields
    ]
    if not problems:
        try:
            entry.config_class.model_validate(dict(entry.preset))
        except ValidationError as error:
            problems.append(f"the preset does not validate: {' '.join(str(error).split())}")
    return result(
        "config/preset-valid", "the entry's preset validates against the config", problems
    )
