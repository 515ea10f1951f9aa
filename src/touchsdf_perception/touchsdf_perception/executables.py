"""This package's executables, as setup.py's console_scripts name them: each imports its module
only when run, so that a stop signal during the import ends it quietly (cli.entry_point)."""

from touchsdf_common.cli import entry_point

perception_node = entry_point("touchsdf_perception.perception_node", "perception_node")
tactile_bridge = entry_point("touchsdf_perception.tactile_bridge_node", "tactile_bridge")
train_touch_cnn = entry_point("touchsdf_perception.train_touch_cnn", "train_touch_cnn")
evaluate_patches = entry_point("touchsdf_perception.evaluate_patches", "evaluate_patches")
