"""A skill model's training curves: `curves.csv` (a row per epoch) and `curves.png`.

The columns (`CURVE_COLUMNS`): the epoch, its iterations, the training loss and its parts
(reconstruction MSE, KL, prior NLL), the held-out reconstruction MSE, KL and prior NLL, and the
prior's and the model's learning rates. Floats are written with 9 significant digits, so the
same training gives the same bytes.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path

from benchmark.files import atomic_write_text

CURVE_COLUMNS = (
    "epoch",
    "iterations",
    "train_loss",
    "train_recon_mse",
    "train_kl",
    "train_prior_nll",
    "val_recon_mse",
    "val_kl",
    "val_prior_nll",
    "prior_lr",
    "lr",
)


def write_curves(path: Path, rows: Sequence[Mapping[str, float]]) -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CURVE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: f"{v:.9g}" if isinstance(v, float) else v for k, v in row.items()})
    atomic_write_text(path, buffer.getvalue())


def read_curves(path: Path | str) -> list[dict[str, float]]:
    with Path(path).open() as handle:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(handle)]


def plot_curves(path: Path, rows: Sequence[Mapping[str, float]]) -> None:
    """Reconstruction MSE and prior NLL per epoch (train and held-out), as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [r["epoch"] for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    for ax, name, label in (
        (axes[0], "recon_mse", "reconstruction MSE"),
        (axes[1], "prior_nll", "prior NLL (nats / segment)"),
    ):
        ax.plot(epochs, [r[f"train_{name}"] for r in rows], label="train")
        ax.plot(epochs, [r[f"val_{name}"] for r in rows], label="held out")
        ax.set_xlabel("epoch")
        ax.set_title(label)
        ax.legend()
    axes[0].set_yscale("log")
    fig.tight_layout()
    fig.savefig(path, dpi=80, metadata={"Software": None})
    plt.close(fig)
