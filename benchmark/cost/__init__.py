"""The cost model of a suite: how long each cell and each artifact build takes on this machine.

    estimate = estimate_suite(cells, results, ArtifactStore("artifacts"), workers=2)
    print(describe(estimate))        # what `benchmark run --dry-run` prints

A cell's time is its setup, its training and its evaluations:

    setup_s + warm-up steps / warm-up rate + other steps / steady rate + eval steps / eval rate

The rates are env steps per CPU second of the probing process on one torch thread, i.e. per
second of one core of its own (so a probe on a busy machine measures what it would on an idle one),
from one of two sources:
- finished runs of this machine in the results folder (and its sibling suite folders) with the
  same resolved config but the seed: their measured wall time (done.json) is the cell's estimate
  (as measured, under the load of then);
- otherwise a short probe: the algorithm's own `train` on the task's env for
  `warmup_env_steps(probe config) + probe_steps` env steps (the registry's `CostHint`: config
  overrides that reach the steady state quickly), with an untrained stand-in skill model of the
  cell's `SkillConfig` where the algorithm needs skills (the same networks, so the same compute;
  no artifact is built). The probe also times one evaluation episode, the setup (envs, algorithm,
  provenance, TensorBoard writer) and the env alone with random actions.

Artifact builds: a dataset costs its episodes at the collection rate of a 20-episode probe of its
family; a skill model costs its iterations (epochs × epoch_cycles × training windows // batch,
as `algorithms.skills.training` counts them) at the rate of a few iterations of its config
on synthetic data, plus its per-epoch validation.

Probe results are cached in the artifact store (`<store>/cost/<hash>/rates.json`, keyed by
what was probed, the probe's settings, this host's name, the torch thread count and the code
that ran: `code_version`'s hash of the packages' sources and the libraries' versions), so a
second estimate is instant and an edit of the code re-probes; nothing is written anywhere else.

Wall time for N workers: the builds first (each dataset with the skill models trained on it is
one chain; chains greedily over the workers), then the cells in suite order, each on the worker
that frees up first, plus the start of the worker processes; every job's core seconds divided by
the share of a core each worker gets: min(1, cores / N) on an idle machine, and at the present
load what N processes spinning together for a moment get (`measure_core_share`; the load average
is no guide: processes waiting on I/O count in it). The live display
of a launch uses the same model (`planned_work`, `remaining_seconds`), corrected by the rates it
measures.

The modules, lowest first (each imports only those above it):
- `rates`: what the probes measure and a cell's rates (`TrainingRates`);
- `probes`: the timed probes themselves;
- `code_version`: what code a probe timed (part of its cache key);
- `probe_cache`: the probes' cache keys, the cached results, running the missing probes;
- `finished`: finished runs as the cost of their cells;
- `builds`: the artifact builds a suite needs and their cost;
- `schedule`: jobs spread over the workers, and a worker's share of a core;
- `estimate`: the suite's estimate (`estimate_suite`);
- `describe`: its dry-run report;
- `live`: the live display's model.
"""

from __future__ import annotations

from benchmark.cost.builds import Build, build_seconds, required_builds
from benchmark.cost.describe import counted, describe, format_duration
from benchmark.cost.estimate import (
    PROBE_BUDGET_S,
    BuildEstimate,
    CellEstimate,
    SuiteEstimate,
    cell_seconds,
    estimate_suite,
    evaluation_count,
)
from benchmark.cost.finished import NON_RESULT_KEYS, cost_key, finished_run_seconds, results_folders
from benchmark.cost.live import (
    PlannedCell,
    RunningCell,
    planned_work,
    remaining_seconds,
    speed_factor,
)
from benchmark.cost.probe_cache import (
    COST_KIND,
    PARALLEL_PROBES_FROM,
    PROBE_VERSION,
    RATES_FILE,
    ProbeJob,
    ProbeOutcome,
    Report,
    algorithm_key,
    cached,
    dataset_rate_key,
    env_rate_key,
    env_shape,
    measure_cached,
    process_start_key,
    run_probe_job,
    run_probes,
    skill_rate_key,
)
from benchmark.cost.probes import (
    DATASET_PROBE_EPISODES,
    ENV_ALONE_STEPS,
    SKILL_PROBE_BATCHES,
    SKILL_PROBE_VALIDATION_SEGMENTS,
    EnvClock,
    env_alone_rate,
    probe_algorithm,
    probe_dataset,
    probe_env,
    probe_skill_training,
    process_start_seconds,
    skill_iterations,
    stand_in_skill_model,
)
from benchmark.cost.rates import (
    AlgorithmCost,
    DatasetRate,
    SkillTrainingRate,
    TrainingRates,
    host_name,
    one_torch_thread,
)
from benchmark.cost.schedule import measure_core_share, schedule_makespan

__all__ = [
    "COST_KIND",
    "DATASET_PROBE_EPISODES",
    "ENV_ALONE_STEPS",
    "NON_RESULT_KEYS",
    "PARALLEL_PROBES_FROM",
    "PROBE_BUDGET_S",
    "PROBE_VERSION",
    "RATES_FILE",
    "SKILL_PROBE_BATCHES",
    "SKILL_PROBE_VALIDATION_SEGMENTS",
    "AlgorithmCost",
    "Build",
    "BuildEstimate",
    "CellEstimate",
    "DatasetRate",
    "EnvClock",
    "PlannedCell",
    "ProbeJob",
    "ProbeOutcome",
    "Report",
    "RunningCell",
    "SkillTrainingRate",
    "SuiteEstimate",
    "TrainingRates",
    "algorithm_key",
    "build_seconds",
    "cached",
    "cell_seconds",
    "cost_key",
    "counted",
    "dataset_rate_key",
    "describe",
    "env_alone_rate",
    "env_rate_key",
    "env_shape",
    "estimate_suite",
    "evaluation_count",
    "finished_run_seconds",
    "format_duration",
    "host_name",
    "measure_cached",
    "measure_core_share",
    "one_torch_thread",
    "planned_work",
    "probe_algorithm",
    "probe_dataset",
    "probe_env",
    "probe_skill_training",
    "process_start_key",
    "process_start_seconds",
    "remaining_seconds",
    "required_builds",
    "results_folders",
    "run_probe_job",
    "run_probes",
    "schedule_makespan",
    "skill_iterations",
    "skill_rate_key",
    "speed_factor",
    "stand_in_skill_model",
]
