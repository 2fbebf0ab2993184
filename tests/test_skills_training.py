"""Training the skill model on a synthetic segment dataset: the VAE reaches a low held-out
reconstruction error, the prior's NLL falls, and the saved model loads back to the same outputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from algorithms.skills.config import resolve_skill_config
from algorithms.skills.model import SkillModel
from algorithms.skills.segments import SegmentData
from benchmark.artifacts.skill_curves import read_curves
from benchmark.artifacts.skill_training import open_segments
from benchmark.artifacts.skills import build_skills
from benchmark.artifacts.store import ArtifactStore
from tests.synthetic_datasets import synthetic_dataset, write_synthetic_dataset

# Every window each epoch: the fit needs a few hundred iterations, which one window per episode
# of 300 episodes would take ~150 epochs (and as many validation passes) to reach.
FAST = {"lr": 1e-3, "flow_hidden": 64, "epochs": 8, "epoch_samples": "all_windows"}


@pytest.fixture(scope="module")
def fitted(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    store = ArtifactStore(tmp_path_factory.mktemp("skills"))
    dataset = synthetic_dataset(store, episodes=300)
    config = resolve_skill_config("reskill", FAST)
    return dataset, build_skills(dataset, config, store, progress=False)


def test_vae_fits_held_out_segments(fitted: tuple[Path, Path]) -> None:
    dataset, path = fitted
    data = open_segments(dataset)
    _, val_eps = data.split(0.1, 0)
    _, actions = data.gather(data.segment_starts(val_eps, 10), 10)
    variance = float(np.var(actions))
    curves = read_curves(path / "curves.csv")
    assert len(curves) == FAST["epochs"]
    assert curves[-1]["val_recon_mse"] < 0.05 * variance, (curves[-1], variance)
    assert curves[-1]["val_recon_mse"] < 0.2 * curves[0]["val_recon_mse"]
    assert (path / "curves.png").stat().st_size > 0


def test_prior_nll_falls(fitted: tuple[Path, Path]) -> None:
    curves = read_curves(fitted[1] / "curves.csv")
    assert curves[-1]["train_prior_nll"] < curves[0]["train_prior_nll"] - 1.0
    assert curves[-1]["val_prior_nll"] < curves[0]["val_prior_nll"] - 1.0


def test_model_roundtrip_and_interface(fitted: tuple[Path, Path], tmp_path: Path) -> None:
    dataset, path = fitted
    model = SkillModel.load(path)
    data = open_segments(dataset)
    states, actions = data.gather(np.arange(5), 10)
    with torch.no_grad():
        mean, _ = model.encode(states, actions)
        recon = model.decode_sequence(mean, states)
        step = model.decode(states[:, 0], mean)
        torch.testing.assert_close(step, recon[:, 0])
        n = torch.randn(5, model.latent_dim, generator=torch.Generator().manual_seed(0))
        z = model.prior_inverse(n, states[:, 0])
        back, _ = model.prior_forward(z, states[:, 0])
        torch.testing.assert_close(back, n, atol=1e-4, rtol=1e-4)
        assert model.prior_sample(states[:, 0]).shape == (5, 4)
        model.save(tmp_path / "copy")
        again = SkillModel.load(tmp_path / "copy")
        torch.testing.assert_close(again.decode(states[:, 0], mean), step)
    assert float(np.abs(recon.numpy() - actions).mean()) < 0.2


def _bounds_only(bounds: list[list[int]]) -> SegmentData:
    """Segments of episodes with the given bounds (one-entry steps)."""
    steps = np.zeros((bounds[-1][1], 1), np.float32)
    return SegmentData(steps, steps, np.array(bounds))


def test_one_random_window_per_episode() -> None:
    """The papers' epoch: each training episode gives one window, drawn uniformly from its
    windows, reproducibly from the seed; episodes shorter than H give none."""
    data = _bounds_only([[0, 12], [12, 15], [15, 40], [40, 50]])
    episodes = np.array([0, 1, 2, 3])

    def draw(seed: int) -> np.ndarray:
        return data.random_window_per_episode(episodes, 10, 1, np.random.default_rng(seed))

    draws = np.stack([draw(seed) for seed in range(400)])
    assert draws.shape == (400, 3)  # episode 1 (3 steps) has no 10-step window
    for column, (first, last) in enumerate([(0, 2), (15, 30), (40, 40)]):
        assert set(draws[:, column]) == set(range(first, last + 1))  # every window, no other
    np.testing.assert_array_equal(draw(7), draw(7))


def test_default_epoch_is_one_window_per_episode(tmp_path: Path) -> None:
    from benchmark.artifacts.skill_training import train_skill_model

    write_synthetic_dataset(tmp_path / "data", episodes=60)
    config = resolve_skill_config("reskill", {"epochs": 3, "batch_size": 16, "flow_hidden": 32})
    assert config.epoch_samples == "window_per_episode"
    summary = train_skill_model(
        tmp_path / "data", config, tmp_path / "out", progress=False, plot=False
    )
    train_episodes = summary["episodes"]["train"]  # all synthetic episodes exceed H steps
    assert summary["segments"]["per_epoch"] == train_episodes // 16 * 16
    assert summary["iterations"] == 3 * (train_episodes // 16)
    assert summary["segments"]["train"] > 2 * train_episodes  # all_windows would be far longer


@pytest.mark.parametrize("preset", ["spirl", "spirl_open_loop"])
def test_other_presets_train(preset: str, tmp_path: Path) -> None:
    write_synthetic_dataset(tmp_path / "data", episodes=60)
    from benchmark.artifacts.skill_training import train_skill_model

    config = resolve_skill_config(
        preset,
        {
            "epochs": 2,
            "decoder_hidden": [32] * (1 if preset == "spirl_open_loop" else 2),
            "prior_layers": 2,
        },
    )
    summary = train_skill_model(
        tmp_path / "data", config, tmp_path / "out", progress=False, plot=False
    )
    assert np.isfinite(summary["final"]["val_recon_mse"])
    model = SkillModel.load(tmp_path / "out")
    z = torch.zeros(3, 10)
    if preset == "spirl_open_loop":
        assert model.decode_sequence(z).shape == (3, 10, 4)
        with pytest.raises(ValueError):
            model.decode(torch.zeros(3, 8), z)
    else:
        assert model.decode(torch.zeros(3, 8), z).shape == (3, 4)


def test_cosine_schedule_takes_the_vae_lr_to_zero_and_constant_keeps_it(tmp_path: Path) -> None:
    from benchmark.artifacts.skill_training import train_skill_model

    write_synthetic_dataset(tmp_path / "data", episodes=60)
    lrs = {}
    for schedule in ("constant", "cosine"):
        config = resolve_skill_config(
            "reskill",
            {"epochs": 4, "batch_size": 16, "flow_hidden": 32, "lr_schedule": schedule},
        )
        train_skill_model(
            tmp_path / "data", config, tmp_path / schedule, progress=False, plot=False
        )
        lrs[schedule] = [row["lr"] for row in read_curves(tmp_path / schedule / "curves.csv")]
    assert lrs["constant"] == [1e-4] * 4
    cosine = lrs["cosine"]  # after epochs 1..4 of 4: 1e-4 · ½(1 + cos(π·e/4))
    assert cosine == pytest.approx([1e-4 * 0.5 * (1 + np.cos(np.pi * e / 4)) for e in (1, 2, 3, 4)])
    assert cosine[-1] == pytest.approx(0.0, abs=1e-12)


def test_skill_key_leaves_out_later_fields_at_their_default(tmp_path: Path) -> None:
    from benchmark.artifacts.skills import skill_key

    plain = skill_key(tmp_path, resolve_skill_config("reskill"))
    assert "lr_schedule" not in plain["config"]  # artifacts built before it keep their address
    cosine = skill_key(tmp_path, resolve_skill_config("reskill", {"lr_schedule": "cosine"}))
    assert cosine["config"]["lr_schedule"] == "cosine" and cosine != plain


def test_reskill_crop_never_starts_in_the_last_two_windows() -> None:
    """ReSkill's crop draws a start from randint(0, len - H - 1): the windows starting at
    len - H - 1 and len - H are never trained on; `crop_excluded_windows: 2` does the same."""
    data = _bounds_only([[0, 15], [15, 40], [40, 51]])
    episodes = np.array([0, 1, 2])
    draws = np.stack(
        [
            data.random_window_per_episode(episodes, 10, 1, np.random.default_rng(seed), 2)
            for seed in range(400)
        ]
    )
    # windows start at 0..5, 15..30, 40..41: the last two of each are left out
    for column, (first, last) in enumerate([(0, 3), (15, 28), (40, 40)]):
        assert set(draws[:, column]) == set(range(first, last + 1))


def test_reskill_epoch_draws_episodes_with_replacement(tmp_path: Path) -> None:
    """ReSkill's dataset item ignores its index and draws a random episode: an epoch repeats
    some episodes and skips others; the default gives each training episode once."""
    from algorithms.skills.training import epoch_windows

    write_synthetic_dataset(tmp_path / "data", episodes=200)
    data = open_segments(tmp_path / "data")
    train = np.arange(data.episodes)
    starts = data.segment_starts(train, 10)
    episode_of = np.searchsorted(data.bounds[:, 0], np.arange(len(data.observations)), "right") - 1

    def episodes_drawn(**overrides: object) -> np.ndarray:
        config = resolve_skill_config("reskill", overrides)
        windows = epoch_windows(data, train, starts, config, np.random.default_rng(0))
        return episode_of[windows]

    once = episodes_drawn(episode_draw="each_once")
    assert sorted(once) == list(train)
    drawn = episodes_drawn()  # the preset: with replacement
    assert len(drawn) == len(train) and len(set(drawn)) < 0.8 * len(train)


def test_kl_summed_over_the_batch_weighs_batch_size_times_the_mean() -> None:
    """`kl_reduction: batch_sum` (ReSkill's `vae_loss`) puts β·Σ_batch KL in the loss."""
    from algorithms.skills.vae import SkillVAE

    losses = {}
    for reduction in ("batch_mean", "batch_sum"):
        cfg = resolve_skill_config("reskill", {"beta": 0.5, "kl_reduction": reduction})
        torch.manual_seed(0)
        vae = SkillVAE(6, 3, cfg).eval()
        g = torch.Generator().manual_seed(1)
        states, actions = torch.randn(32, 10, 6, generator=g), torch.randn(32, 10, 3, generator=g)
        losses[reduction], _ = vae.loss(states, actions, torch.Generator().manual_seed(2))
    mean, total = losses["batch_mean"], losses["batch_sum"]
    torch.testing.assert_close(mean.kl, total.kl)  # the logged KL stays per segment
    torch.testing.assert_close(mean.total, mean.reconstruction + 0.5 * mean.kl)
    torch.testing.assert_close(total.total, total.reconstruction + 0.5 * 32 * total.kl)


def test_prior_lr_decays_by_batch_index_as_reskill(tmp_path: Path) -> None:
    """ReSkill steps its prior's ExponentialLR after batch i when i % 500 == 0, i restarting every
    epoch: with fewer than 500 batches per epoch, once per epoch. The default counts the run's
    iterations instead; epoch cycles multiply an epoch's batches."""
    from benchmark.artifacts.skill_training import train_skill_model

    write_synthetic_dataset(tmp_path / "data", episodes=60)
    base = {"epochs": 3, "batch_size": 16, "flow_hidden": 32, "prior_lr_decay": 0.5}
    for clock, cycles, every in (("batch_index", 1, 500), ("iterations", 2, 5)):
        overrides = {**base, "prior_lr_decay_clock": clock, "epoch_cycles": cycles}
        config = resolve_skill_config("reskill", {**overrides, "prior_lr_decay_every": every})
        out = tmp_path / clock
        summary = train_skill_model(tmp_path / "data", config, out, progress=False, plot=False)
        per_epoch = cycles * summary["episodes"]["train"] // 16  # the cycles' windows, batched
        assert summary["iterations"] == 3 * per_epoch
        lrs = [row["prior_lr"] for row in read_curves(out / "curves.csv")]
        if clock == "batch_index":  # after batch 0 of each epoch
            assert lrs == pytest.approx([1e-3 * 0.5**epoch for epoch in (1, 2, 3)])
        else:
            ends = (per_epoch, 2 * per_epoch, 3 * per_epoch)
            assert lrs == pytest.approx([1e-3 * 0.5 ** (it // 5) for it in ends])


def test_recomputed_batch_norm_statistics_leave_the_weights_and_replace_the_running_averages(
    tmp_path: Path,
) -> None:
    """`batch_norm_stats: recomputed` (SPiRL's preset) re-estimates every BatchNorm layer's
    statistics after training from the final weights; the weights are those of `running`, and
    the summary reports the held-out metrics measured with the new statistics."""
    from benchmark.artifacts.skill_training import train_skill_model

    write_synthetic_dataset(tmp_path / "data", episodes=60)
    models, summaries = {}, {}
    for stats in ("running", "recomputed"):
        config = resolve_skill_config(
            "spirl", {"epochs": 2, "epoch_cycles": 1, "batch_size": 16, "batch_norm_stats": stats}
        )
        out = tmp_path / stats
        summaries[stats] = train_skill_model(tmp_path / "data", config, out, progress=False)
        models[stats] = SkillModel.load(out)
    running, recomputed = (models[k].state_dict() for k in ("running", "recomputed"))
    stats_keys = {k for k in running if "running_" in k or "num_batches_tracked" in k}
    weights = running.keys() - stats_keys
    assert stats_keys and all(torch.equal(running[k], recomputed[k]) for k in weights)
    assert any(not torch.equal(running[k], recomputed[k]) for k in stats_keys if "running_" in k)
    assert "final_after_batch_norm_recompute" in summaries["recomputed"]
    assert "final_after_batch_norm_recompute" not in summaries["running"]


def test_min_iterations_raises_the_passes_per_epoch_to_the_fewest_that_reach_it(
    tmp_path: Path,
) -> None:
    """A small dataset trains as long as a large one: `min_iterations` raises `epoch_cycles`
    (never lowers it), and the cost model counts the iterations the training runs."""
    from algorithms.skills.config import passes_per_epoch
    from benchmark.artifacts.skill_training import train_skill_model
    from benchmark.cost.probes import skill_iterations

    config = resolve_skill_config("reskill", {"epochs": 3, "batch_size": 16})
    assert passes_per_epoch(config, 54) == 1
    at_least = config.model_copy(update={"min_iterations": 40})
    # 3 epochs of p passes over 54 windows in batches of 16: 3 * (54p // 16) >= 40 first at p = 5
    assert passes_per_epoch(at_least, 54) == 5
    assert passes_per_epoch(at_least.model_copy(update={"epoch_cycles": 7}), 54) == 7

    write_synthetic_dataset(tmp_path / "data", episodes=60)
    overrides = {"epochs": 3, "batch_size": 16, "flow_hidden": 32, "min_iterations": 40}
    config = resolve_skill_config("reskill", overrides)
    summary = train_skill_model(
        tmp_path / "data", config, tmp_path / "out", progress=False, plot=False
    )
    windows = summary["episodes"]["train"]
    passes = passes_per_epoch(config, windows)
    assert passes > 1 and summary["segments"]["passes_per_epoch"] == passes
    assert summary["iterations"] == 3 * (passes * windows // 16) >= 40
    assert skill_iterations(config, [20] * windows, 100)[0] == summary["iterations"]
