"""`python -m benchmark skills FAMILY [--preset NAME] [--set KEY=VALUE ...] [--episodes N]`.

Builds (or finds) the skill-model artifact of a demonstration family: collects the dataset if it is
missing, then trains the skill VAE and prior. `add_skills_command(subparsers)` adds the subcommand
to the CLI (`benchmark/__main__.py`).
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
from benchmark.artifacts import ArtifactStore
from benchmark.datasets.families import data_family_names, spoken_list

EXIT_OK, EXIT_BAD_INPUT = 0, 2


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
    from benchmark.datasets.cli import family_unavailable
    from benchmark.skills import skill_artifact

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
