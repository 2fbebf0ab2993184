"""DSR's reconstruction choices (`algorithms/dsr.py`, points 2, 4, 6 and 7 of its docstring): the
TA-MDP reward, the RND's input statistics, its one-off error calibration, the decoder reading of
DirectRefinement, and that a resumed run with these defaults equals an uninterrupted one.

The helpers (a tiny untrained skill model, the toy env) are in `tests/helpers.py`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from algorithms.common.rnd import RND, NumpyRND, refinement_weight
from algorithms.dsr import DSR, DecoderRefinementPolicy, DSRConfig
from algorithms.registry import get_algorithm
from benchmark.plan import expand
from benchmark.runner import RunOptions, run_cell
from benchmark.spec import load_suite
from benchmark.store import RunFolder
from tests.helpers import (
    ACT_DIM,
    OBS_DIM,
    TINY_HIERARCHICAL,
    eval_table,
    hierarchical_suite,
    make_hierarchical,
    train_on_toy,
)

REPO = Path(__file__).resolve().parent.parent


def make_dsr(name: str = "dsr", **changes: Any) -> DSR:
    algo = make_hierarchical(name, **changes)
    assert isinstance(algo, DSR)
    return algo


def rnd_of(algo: DSR) -> RND:
    rnd = algo.modules["rnd"]
    assert isinstance(rnd, RND)
    return rnd


def epoch_pairs(algo: DSR, data: dict[str, np.ndarray]) -> np.ndarray:
    """The RND inputs of an epoch's rollout (every step's s and the skill's z)."""
    s = data["residual_input"][:, :OBS_DIM]
    return algo.rnd_input(s, np.repeat(data["z"], data["length"], axis=0))


def record_updates(algo: DSR) -> list[dict[str, Any]]:
    """Wrap `algo.update`: per update, the epoch's RND pairs, and after it the predictor's mean
    error on them, the RND's error scale and calibration flag."""
    records: list[dict[str, Any]] = []
    update = algo.update

    def recording_update(ctx: Any) -> None:
        pairs = epoch_pairs(algo, algo.rollout.arrays())
        update(ctx)
        rnd = rnd_of(algo)
        with torch.no_grad():
            mean_error = float(rnd.error(algo.tensor(pairs)).mean())
        records.append(
            {
                "pairs": pairs,
                "mean_error": mean_error,
                "scale": float(rnd.error_scale),
                "calibrated": bool(rnd.calibrated),
            }
        )

    algo.update = recording_update  # type: ignore[method-assign]
    return records


# ---- defaults ------------------------------------------------------------------------------


def test_dsr_defaults_are_the_first_epoch_scale_running_input_statistics_and_the_summed_reward():
    config = get_algorithm("dsr").make_config({})
    assert isinstance(config, DSRConfig)
    assert (config.rnd_error_scale, config.rnd_input_norm, config.rnd_input_clip) == (
        "first_epoch",
        "running",
        5.0,
    )
    assert (config.ta_reward, config.ta_discount) == ("sum", "gamma_h")
    decoder = get_algorithm("direct_refinement_decoder")
    decoder_config = decoder.make_config({})
    assert decoder.cls is DSR and isinstance(decoder_config, DSRConfig)
    assert decoder_config.refinement == "decoder"
    # `benchmark list` says which reading of DirectRefinement each entry is.
    assert decoder.description.startswith("DirectRefinement (decoder reading)")
    residual = get_algorithm("direct_refinement").description
    assert residual.startswith("DirectRefinement (residual reading)")


# ---- the TA-MDP reward (point 2) -------------------------------------------------------------


def test_ta_reward_is_the_undiscounted_skill_sum_and_the_option_discounts_it():
    """Three skills of one episode (10, 10 and 4 steps), rewards by hand."""
    gamma = 0.9
    rewards = np.zeros(24)
    rewards[[0, 9, 12, 23]] = [1.0, 2.0, 3.0, 4.0]
    data = {"reward": rewards, "start": np.array([0, 10, 20]), "length": np.array([10, 10, 4])}

    returns, discounts = make_dsr(gamma=gamma).ta_transitions(data)
    assert returns == pytest.approx([1.0 + 2.0, 3.0, 4.0])  # Σ_{j<h} r_{t+j}
    assert discounts == pytest.approx([0.9**10, 0.9**10, 0.9**4])

    returns, _ = make_dsr(gamma=gamma, ta_reward="discounted").ta_transitions(data)
    assert returns == pytest.approx([1.0 + 2.0 * 0.9**9, 3.0 * 0.9**2, 4.0 * 0.9**3])

    # The `ta_discount: gamma` ablation with the default reward is the prior works' TA-MDP: the
    # undiscounted sum with γ per skill (ReSkill's high level).
    returns, discounts = make_dsr(gamma=gamma, ta_discount="gamma").ta_transitions(data)
    assert returns == pytest.approx([3.0, 3.0, 4.0]) and discounts == pytest.approx([0.9] * 3)


def test_ta_reward_of_a_toy_episode_sums_its_rewards():
    """The toy env pays 1 per step: a skill's summed reward is its length h, the discounted one
    (1 − γ^h)/(1 − γ)."""
    algo = make_dsr(hl_steps_per_epoch=1000, gamma=0.9)  # no update: the rollout keeps it all
    train_on_toy(algo, 60)
    data = algo.rollout.arrays()
    lengths = data["length"].astype(np.float64)
    assert set(data["reward"].tolist()) == {1.0} and len(set(lengths.tolist())) > 1
    returns, discounts = algo.ta_transitions(data)
    assert returns == pytest.approx(lengths)
    assert discounts == pytest.approx(0.9**lengths)
    discounted = make_dsr(gamma=0.9, ta_reward="discounted").ta_transitions(data)[0]
    assert discounted == pytest.approx((1 - 0.9**lengths) / (1 - 0.9))


# ---- the RND's input statistics (point 4) ----------------------------------------------------


def test_rnd_input_statistics_are_updated_at_updates_kept_in_the_state_and_restored():
    algo = make_dsr(hl_steps_per_epoch=6)
    rnd = rnd_of(algo)
    assert algo.rnd_copy is not None and rnd.norm_dim == OBS_DIM
    assert np.array_equal(algo.rnd_copy.input_mean, np.zeros(OBS_DIM))  # before any update
    records = record_updates(algo)
    train_on_toy(algo, 200)
    assert len(records) >= 2
    # The running mean and variance are those of every s the updates saw (and the 1e-4 prior).
    seen = np.concatenate([r["pairs"][:, :OBS_DIM] for r in records]).astype(np.float64)
    assert float(rnd.input_count) == pytest.approx(len(seen) + 1e-4)
    assert rnd.input_mean.numpy() == pytest.approx(seen.mean(0), abs=1e-6)
    assert rnd.input_var.numpy() == pytest.approx(seen.var(0), rel=1e-3)
    # Acting uses a snapshot of them, rebuilt at the update.
    assert algo.rnd_copy.input_mean == pytest.approx(seen.mean(0), abs=1e-6)

    state = algo.state_dict()
    for key in ("input_mean", "input_var", "input_count", "calibrated", "error_scale"):
        assert key in state["modules"]["rnd"], key
    fresh = make_dsr(hl_steps_per_epoch=6)
    probe_s = np.random.default_rng(1).normal(2.0, 3.0, (20, OBS_DIM)).astype(np.float32)
    probe_z = np.random.default_rng(2).normal(size=(20, algo.n_z)).astype(np.float32)

    def weights(a: DSR) -> list[float]:
        return [a._weight(a.rnd_copy, s, z) for s, z in zip(probe_s, probe_z, strict=True)]

    def errors(a: DSR) -> list[float]:
        assert a.rnd_copy is not None
        return [a.rnd_copy.error(a.rnd_input(s, z)) for s, z in zip(probe_s, probe_z, strict=True)]

    assert errors(fresh) != pytest.approx(errors(algo))
    fresh.load_state_dict(state)
    fresh_rnd = rnd_of(fresh)
    for key in ("input_mean", "input_var", "input_count"):
        assert torch.equal(getattr(fresh_rnd, key), getattr(rnd, key)), key
    assert fresh.rnd_copy is not None
    assert np.array_equal(fresh.rnd_copy.input_std, algo.rnd_copy.input_std)
    assert errors(fresh) == errors(algo) and weights(fresh) == weights(algo)


def test_rnd_normalises_the_observation_entries_only_and_clips_them():
    torch.manual_seed(0)
    rnd = RND(5, (16,), 4, target_scale=10.0, norm_dim=3, clip=5.0)
    rnd.update_input_stats(torch.randn(400, 3, dtype=torch.float64) * 2.0 + 10.0)
    x = torch.tensor([[10.0, 60.0, -40.0, 7.0, -7.0]])
    normalised = rnd.normalize_input(x)[0]
    std = float(rnd.input_std()[0])
    assert float(normalised[0]) == pytest.approx((10.0 - float(rnd.input_mean[0])) / std, abs=1e-5)
    assert normalised[1:3].tolist() == [5.0, -5.0]  # clipped to ±5
    assert normalised[3:].tolist() == [7.0, -7.0]  # the skill's entries as they are
    copy = NumpyRND(rnd)  # the numpy copy normalises the same way
    assert copy.normalize_input(x[0].numpy()) == pytest.approx(normalised.numpy(), abs=1e-6)
    assert copy.error(x[0].numpy()) == pytest.approx(float(rnd.error(x).detach()), rel=1e-4)


def test_skill_model_input_norm_keeps_the_old_input():
    algo = make_dsr(rnd_input_norm="skill_model")
    assert rnd_of(algo).norm_dim == 0
    s, z = np.full(OBS_DIM, 9.0, np.float32), np.zeros(algo.n_z, np.float32)
    assert np.array_equal(algo.rnd_input(s, z), np.concatenate([algo.low.normalize(s), z]))


# ---- the error calibration (point 6) ---------------------------------------------------------


def test_first_epoch_calibration_happens_once_and_then_stays_frozen():
    algo = make_dsr(hl_steps_per_epoch=6, rnd_k=-1.0)  # a gentle map: unsaturated weights
    assert algo.rnd_copy is not None and algo.rnd_copy.error_scale == 1.0  # before calibration
    assert not bool(rnd_of(algo).calibrated)
    records = record_updates(algo)
    train_on_toy(algo, 200)
    assert len(records) >= 2
    first, second = records[0], records[1]
    # After epoch 1: the scale is the predictor's mean error on epoch 1's pairs (after its update).
    assert first["calibrated"] and first["scale"] == pytest.approx(first["mean_error"], rel=1e-6)
    assert first["scale"] != 1.0
    # After epoch 2 (and later): unchanged, although the mean error of the moment differs.
    assert [r["scale"] for r in records[1:]] == [first["scale"]] * (len(records) - 1)
    assert second["mean_error"] != pytest.approx(first["scale"], rel=1e-3)
    # Acting since then divides by that scale.
    assert algo.rnd_copy.error_scale == pytest.approx(first["scale"])
    x = np.stack(algo.rollout.steps["residual_input"])
    s, z = x[:, :OBS_DIM], x[:, OBS_DIM : OBS_DIM + algo.n_z]
    errors = [algo.rnd_copy.error(algo.rnd_input(a, b)) for a, b in zip(s, z, strict=True)]
    expected = [refinement_weight(e / first["scale"], 0.4, -1.0) for e in errors]
    assert algo.rollout.steps["weight"] == pytest.approx(expected)

    # `epoch_mean`, for contrast, recalibrates at every update.
    recalibrating = make_dsr(hl_steps_per_epoch=6, rnd_error_scale="epoch_mean")
    records = record_updates(recalibrating)
    train_on_toy(recalibrating, 200)
    assert [r["scale"] for r in records] == pytest.approx([r["mean_error"] for r in records])
    assert records[1]["scale"] != pytest.approx(records[0]["scale"], rel=1e-3)


def test_the_other_reading_is_the_ablation_suites_named_variant():
    """The preset reads the error against the first epoch's (`docs/fidelity.md`, DSR's
    sensitivity); the per-epoch reading stays runnable by name in the DSR ablation suite."""
    runs = expand(load_suite(REPO / "suites" / "ablation_dsr.yaml"))
    scale = {r.variant: r.algorithm_config["rnd_error_scale"] for r in runs}
    assert scale["base"] == "first_epoch"
    assert scale["rnd_epoch_mean"] == "epoch_mean" and scale["rnd_raw_error"] == "fixed"


def test_resumed_dsr_run_with_the_new_defaults_gives_the_same_evaluation_rows(
    write_suite, tmp_path, artifacts, stop_after_resets
):
    raw = hierarchical_suite(["dsr"], ["reskill/place_multigoal"], 400, 100)
    # Unsaturated weights: the scale matters.
    raw["algorithms"]["dsr"] = {**TINY_HIERARCHICAL, "rnd_k": -1.0}
    suite = load_suite(write_suite(raw))
    [cell] = expand(suite)
    options = RunOptions(artifacts=artifacts)
    full = run_cell(cell, tmp_path / "full" / cell.folder_name, options=options)
    assert full.status == "done", full.reason

    folder = tmp_path / "resumed" / cell.folder_name
    first = run_cell(cell, folder, should_stop=stop_after_resets(5), options=options)
    assert first.status == "interrupted" and first.steps == 250
    checkpoint = RunFolder(folder).load_checkpoint()
    assert checkpoint is not None
    rnd_state = checkpoint["algorithm"]["modules"]["rnd"]
    # Calibrated after the first epoch and frozen since: the flag and the scale are in the state,
    # with the input statistics.
    assert bool(rnd_state["calibrated"]) and float(rnd_state["error_scale"]) != 1.0
    assert float(rnd_state["input_count"]) > 1.0
    second = run_cell(cell, folder, options=options)
    assert second.status == "done", second.reason
    assert eval_table(folder) == eval_table(full.folder)
    assert len(eval_table(folder)) == 1 + 5
    assert (
        RunFolder(folder).diagnostics.read_text() == RunFolder(full.folder).diagnostics.read_text()
    )


# ---- DirectRefinement, the decoder reading (point 7) ----------------------------------------


def test_decoder_refinement_starts_at_the_decoders_actions_then_learns_with_the_skills_frozen():
    algo = make_dsr("direct_refinement_decoder", hl_steps_per_epoch=6)
    policy = algo.residual
    assert isinstance(policy, DecoderRefinementPolicy) and "rnd" not in algo.modules
    increment = policy.mean_net
    # The decoder's BatchNorm is there, in eval mode, and stays so when the policy trains.
    policy.train()
    assert any(isinstance(m, torch.nn.BatchNorm1d) for m in increment.modules())
    assert not any(m.training for m in increment.modules() if isinstance(m, torch.nn.BatchNorm1d))

    # At the start: the deterministic policy's actions are exactly the frozen decoder's.
    rng = np.random.default_rng(0)
    states = rng.normal(size=(8, OBS_DIM)).astype(np.float32)
    evaluation = algo.eval_policy()
    for s in states:
        evaluation.reset()
        action = evaluation.act(s)
        assert evaluation.z is not None
        assert np.array_equal(action, np.clip(algo.low.decode(s, evaluation.z), -1.0, 1.0))
    z = rng.normal(size=(8, algo.n_z)).astype(np.float32)
    a_dec = np.stack([algo.low.decode(s, zz) for s, zz in zip(states, z, strict=True)])
    x = np.concatenate([states, z, a_dec], 1)
    assert algo.low.residual is not None
    # Row by row, as acting calls it (a batched matmul may round differently from one row's).
    increments = np.stack([algo.low.residual.mean(row) for row in x])
    assert np.array_equal(increments, np.zeros((8, ACT_DIM), np.float32))
    assert torch.equal(policy.deterministic(algo.tensor(x)), torch.zeros(8, ACT_DIM))

    skills_before = {k: v.clone() for k, v in algo.skill_model.state_dict().items()}
    trainable_before = {k: v.clone() for k, v in increment.trainable.state_dict().items()}
    frozen_before = {k: v.clone() for k, v in increment.frozen.state_dict().items()}
    train_on_toy(algo, 200)
    assert algo.epochs_done >= 2

    changed = [
        k
        for k, v in increment.trainable.state_dict().items()
        if not torch.equal(v, trainable_before[k])
    ]
    assert any(k.endswith("weight") for k in changed)  # the decoder copy learned
    assert all("running" not in k and "num_batches" not in k for k in changed)  # BN stats frozen
    for key, value in increment.frozen.state_dict().items():
        assert torch.equal(value, frozen_before[key]), key
    for key, value in algo.skill_model.state_dict().items():
        assert torch.equal(value, skills_before[key]), key  # the skill model is untouched

    # Acting follows the learned copy: a_dec + increment = decoder'(s, z), in numpy as in torch.
    a_dec = np.stack([algo.low.decode(s, zz) for s, zz in zip(states, z, strict=True)])
    x = np.concatenate([states, z, a_dec], 1)
    torch_mean = policy.deterministic(algo.tensor(x)).numpy()
    numpy_mean = algo.low.residual.mean(x)
    assert np.allclose(numpy_mean, torch_mean, atol=1e-5) and np.abs(numpy_mean).max() > 1e-4
    s_bar = algo.skill_model.normalize(states)
    copied = increment.trainable(torch.cat([s_bar, algo.tensor(z)], 1)).detach().numpy()
    assert np.allclose(a_dec + numpy_mean, copied, atol=1e-5)


def test_decoder_refinement_samples_carry_the_torch_policys_log_density():
    algo = make_dsr("direct_refinement_decoder", hl_steps_per_epoch=1000)  # no update
    train_on_toy(algo, 45)
    data = algo.rollout.arrays()
    assert set(data["weight"].tolist()) == {1.0}
    policy = algo.residual
    assert policy is not None
    log_prob = policy.log_prob(
        algo.tensor(data["residual_input"]), algo.tensor(data["residual_action"])
    )
    assert log_prob.detach().numpy() == pytest.approx(data["residual_log_prob"], abs=1e-4)
