"""ReSkill's Fetch manipulation tasks (krishanrana/reskill), ported to the `mujoco` bindings.

Importing this package registers `reskill/table_cleanup`, `reskill/slippery_push`,
`reskill/pyramid_stack`, `reskill/complex_hook` and the data-collection tasks
`reskill/place_multigoal`
(block family) and `reskill/hook` (hook family). The Fetch robot model comes from
gymnasium-robotics'
shipped assets (included by path from this package's own scene files).
"""

from benchmark.tasks.reskill import tasks as _tasks  # noqa: F401  (registers the tasks)
from benchmark.tasks.reskill.envs import (
    ComplexHookEnv,
    HookEnv,
    PlaceMultiGoalEnv,
    PyramidStackEnv,
    SlipperyPushEnv,
    TableCleanupEnv,
)

__all__ = [
    "ComplexHookEnv",
    "HookEnv",
    "PlaceMultiGoalEnv",
    "PyramidStackEnv",
    "SlipperyPushEnv",
    "TableCleanupEnv",
]
