"""The artifact subcommands: `dataset` (collect a family's demonstrations) and `skills` (train a
skill model on them), each building (or finding) its content-addressed artifact.

    python -m benchmark dataset FAMILY [--episodes N] [--seed S] [--workers N]
    python -m benchmark skills FAMILY [--preset NAME] [--set KEY=VALUE ...] [--episodes N]

`add_dataset_command(subparsers)` and `add_skills_command(subparsers)` add them to the CLI
(`benchmark/__main__.py`); their choices and help texts come from the registered data families
and the skill presets. `skills` collects the dataset first if it is missing.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import yaml
from pydantic import ValidationError

from algorithms.skills.config import preset_names, resolve_skill_config
from benchmark.artifacts.datasets import dataset_artifact
from benchmark.artifacts.store import ArtifactStore
from benchmark.datasets.families import DataFamily, data_family_names, get_data_family, spoken_list
from benchmark.requirements import missing_note

EXIT_OK, EXIT_BAD_INPUT = 0, 2


# ---- dataset ---------------------------------------------------------------------------------
def add_dataset_command(subparsers: Any) -> argparse.ArgumentParser:
    names = data_family_names()
    families = [get_data_family(name) for name in names]
    sources = " / ".join(dict.fromkeys(f.source for f in families))
    collectors = "; ".join(f"{f.name}: {f.collector}" for f in families)
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "dataset",
        help=f"collect a {sources} demonstration dataset (content-addressed artifact)",
        description=f"Collect a data family's demonstrations ({collectors}) and store them as "
        "an artifact.",
    )
    parser.add_argument("family", choices=names, help=spoken_list(names))
    parser.add_argument(
        "--episodes",
        type=int,
        default=None,
        help=f"episodes to run ({_default_episodes(families)})",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--workers", type=int, default=1, help="processes (results do not depend on it)"
    )
    parser.add_argument(
        "--root", default="artifacts", help="artifact store root (default artifacts/)"
    )
    parser.add_argument("--no-noise", action="store_true", help="noise-free demonstrations")
    parser.set_defaults(handler=run_dataset_command)
    return parser


def _default_episodes(families: list[DataFamily]) -> str:
    """'default N, NOTE' when the families agree, else each family's default."""
    defaults = {(f.default_episodes, f.default_episodes_note) for f in families}
    if len(defaults) == 1:
        [(episodes, note)] = defaults
        return f"default {episodes}, {note}" if note else f"default {episodes}"
    return "default per family: " + ", ".join(f"{f.name} {f.default_episodes}" for f in families)


def family_unavailable(family: str, command: str) -> bool:
    """Whether a family's optional packages are missing; if so, says which and how to install
    them (before anything is written: no artifact lock, no partial folder)."""
    absent = missing_note(get_data_family(family).requires)
    if absent:
        print(f"{command} {family}: the {family!r} data family {absent}", file=sys.stderr)
    return absent is not None


def run_dataset_command(args: argparse.Namespace) -> int:
    if family_unavailable(args.family, "dataset"):
        return EXIT_BAD_INPUT
    path = dataset_artifact(
        args.family,
        ArtifactStore(args.root),
        args.episodes,
        args.seed,
        workers=args.workers,
        noise=not args.no_noise,
    )
    print(path)
    return EXIT_OK


# ---- skills ----------------------------------------------------------------------------------
def add_skills_command(subparsers: Any) -> argparse.ArgumentParser:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "skills",
        help="train a skill model (VAE + prior) from a demonstration dataset (artifact)",
        description="Train the skill VAE and skill prior of a preset on a family's demonstration "
        "dataset (collected first if missing) and store them as a content-addressed artifact. "
        "Prints the artifact's folder.",
    )
    names = data_family_names()
    parser.add_argument("family", choices=names, help=f"demonstration family: {spoken_list(names)}")
    parser.add_argument(
        "--preset",
        default="reskill",
        choices=preset_names(),
        help="the paper settings to start from (default reskill)",
    )
    parser.add_argument(
        "--set",
        dest="set_values",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a SkillConfig field, e.g. --set epochs=20 --set beta=1.0e-3 "
        "(VALUE is YAML); repeatable",
    )
    parser.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="dataset episodes (shorthand for --set dataset_episodes=N; default 40000)",
    )
    parser.add_argument("--workers", type=int, default=1, help="processes for data collection")
    parser.add_argument(
        "--root", default="artifacts", help="artifact store root (default artifacts/)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.set_defaults(handler=run_skills_command)
    return parser


def parse_overrides(items: list[str], flag: str = "--set") -> dict[str, Any]:
    """`KEY=VALUE` strings (VALUE read as YAML) as a dict; ValueError naming `flag` on a
    malformed item."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"{flag} {item!r}: expected KEY=VALUE")
        out[key.strip()] = yaml.safe_load(value)
    return out


def run_skills_command(args: argparse.Namespace) -> int:
    from benchmark.artifacts.skills import skill_artifact  # here: it imports torch

    if family_unavailable(args.family, "skills"):
        return EXIT_BAD_INPUT
    try:
        overrides = parse_overrides(args.set_values)
        if args.episodes is not None:
            overrides["dataset_episodes"] = args.episodes
        config = resolve_skill_config(args.preset, overrides)
    except ValidationError as error:
        for problem in error.errors():
            where = ".".join(str(p) for p in problem["loc"]) or "config"
            print(f"skills --set {where}: {problem['msg']}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ValueError as error:
        print(f"skills: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    path = skill_artifact(
        args.family,
        config,
        ArtifactStore(args.root),
        workers=args.workers,
        progress=not args.quiet,
    )
    summary = json.loads((path / "summary.json").read_text())
    final = summary.get("final", {})
    mse, nll = final.get("val_recon_mse", math.nan), final.get("val_prior_nll", math.nan)
    recomputed = summary.get("final_after_batch_norm_recompute")
    if recomputed:  # what the saved model gives (its BatchNorm statistics were re-estimated)
        mse, nll = recomputed["recon_mse"], recomputed["prior_nll"]
    print(f"held-out reconstruction MSE {mse:.4g}, prior NLL {nll:.4g}", file=sys.stderr)
    print(path)
    return EXIT_OK
