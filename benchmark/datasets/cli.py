"""`python -m benchmark dataset FAMILY [--episodes N] [--seed S] [--workers N]`.

`add_dataset_command(subparsers)` adds the subcommand to the CLI (`benchmark/__main__.py`); its
choices and help texts come from the registered data families.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from benchmark.artifacts import ArtifactStore
from benchmark.datasets.artifact import dataset_artifact
from benchmark.datasets.families import DataFamily, data_family_names, get_data_family, spoken_list
from benchmark.requirements import missing_note

EXIT_OK, EXIT_BAD_INPUT = 0, 2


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
