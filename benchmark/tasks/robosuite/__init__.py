"""robosuite's manipulation tasks on the Panda (`tasks`), and scripted controllers for them
(`controllers`). Importing the package registers the tasks; neither module imports robosuite
until an env is built."""

from benchmark.tasks.robosuite import tasks as tasks
