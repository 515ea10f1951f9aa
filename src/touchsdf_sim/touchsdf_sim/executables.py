"""This package's executables, as setup.py's console_scripts name them: each imports its module
only when run, so that a stop signal during the import ends it quietly (cli.entry_point)."""

from touchsdf_common.cli import entry_point

sim_node = entry_point("touchsdf_sim.sim_node", "sim_node")
collect_touch_dataset = entry_point("touchsdf_sim.collect_touch_dataset", "collect_touch_dataset")
