"""Expansion of a suite into cells: products, variants, grid and seeded random sweeps, run ids."""

from __future__ import annotations

from benchmark.plan import before_first_update, expand
from benchmark.spec import validate_suite
from benchmark.variants import BASE_VARIANT
from tests.helpers import small_suite


def cells_of(**changes):
    return expand(validate_suite(small_suite(**changes), "test.yaml"))


def test_product_of_tasks_algorithms_seeds():
    cells = cells_of(tasks=["gym/Pendulum-v1", "metaworld/reach-v3"], seeds=3)
    assert len(cells) == 2 * 1 * 3
    assert {(c.task, c.seed) for c in cells} == {
        (t, s) for t in ("gym/Pendulum-v1", "metaworld/reach-v3") for s in (0, 1, 2)
    }
    assert all(c.variant == BASE_VARIANT for c in cells)


def test_overrides_layer_defaults_suite_and_variant():
    cells = cells_of(variants=[{"name": "big", "overrides": {"batch_size": 512}}])
    by_variant = {c.variant: c.algorithm_config for c in cells}
    assert by_variant["base"]["batch_size"] == 32  # suite override
    assert by_variant["big"]["batch_size"] == 512  # variant override on top
    assert by_variant["big"]["learning_starts"] == 200  # suite override kept
    assert by_variant["big"]["gamma"] == 0.99  # published default


def test_grid_sweep_is_the_full_product():
    cells = cells_of(
        variants=[{"name": "g", "grid": {"tau": [0.01, 0.02], "batch_size": [8, 16, 32]}}]
    )
    sweep = [c for c in cells if c.variant.startswith("g[")]
    assert len(sweep) == 6
    assert {(c.algorithm_config["tau"], c.algorithm_config["batch_size"]) for c in sweep} == {
        (t, b) for t in (0.01, 0.02) for b in (8, 16, 32)
    }
    assert "g[tau=0.01,batch_size=8]" in {c.variant for c in sweep}


def test_random_sweep_is_seeded_and_within_bounds():
    variant = {
        "name": "r",
        "random": {
            "samples": 5,
            "seed": 3,
            "space": {
                "tau": {"log_uniform": [1e-3, 1e-1]},
                "batch_size": {"choice": [16, 32]},
                "learning_starts": {"int_uniform": [10, 20]},
            },
        },
    }
    first = [c.algorithm_config for c in cells_of(variants=[variant], include_base=False)]
    again = [c.algorithm_config for c in cells_of(variants=[variant], include_base=False)]
    assert first == again and len(first) == 5
    assert all(
        1e-3 <= c["tau"] <= 1e-1
        and c["batch_size"] in (16, 32)
        and 10 <= c["learning_starts"] <= 20
        for c in first
    )
    other = dict(variant, random={**variant["random"], "seed": 4})
    assert [c.algorithm_config for c in cells_of(variants=[other], include_base=False)] != first


def test_variant_restricted_to_some_algorithms():
    cells = cells_of(
        variants=[{"name": "v", "algorithms": ["sac"], "overrides": {"tau": 0.01}}],
        include_base=False,
    )
    assert [c.variant for c in cells] == ["v"]


def test_run_id_changes_with_config_and_only_with_config():
    [a] = cells_of()
    [b] = cells_of()
    [c] = cells_of(budget=700)
    [d] = cells_of(seeds=[1])
    assert a.run_id == b.run_id
    assert len({a.run_id, c.run_id, d.run_id}) == 3
    assert a.folder_name.startswith("sac-gym_Pendulum-v1-s0-") and a.folder_name.endswith(a.run_id)


def test_cells_whose_budget_ends_before_the_first_update_are_named():
    # SMALL_SAC starts learning after 200 steps; PPO-based DSR after its first epoch of acting
    # (3,000 skills of 10 steps), so a 20,000-step budget leaves it untrained.
    sac = cells_of(budget=200, seeds=2)
    [line] = before_first_update(sac)
    assert line.startswith("sac on gym/Pendulum-v1 (2 cells): the budget of 200 env steps")
    assert "after 200 env steps" in line
    assert before_first_update(cells_of(budget=201)) == []
    dsr = cells_of(algorithms={"dsr": {}}, tasks=["reskill/table_cleanup"], budget=20_000)
    [line] = before_first_update(dsr)
    assert "dsr on reskill/table_cleanup" in line and "after 30,000 env steps" in line
