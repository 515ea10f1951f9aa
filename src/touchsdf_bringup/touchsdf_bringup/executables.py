"""This package's executables, as setup.py's console_scripts name them: each imports its module
only when run, so that a stop signal during the import ends it quietly (cli.entry_point)."""

from touchsdf_common.cli import entry_point

bag_record = entry_point("touchsdf_bringup.bag_record", "bag_record")
bag_play = entry_point("touchsdf_bringup.bag_play", "bag_play")
bringup = entry_point("touchsdf_bringup.bringup", "bringup")
reconstruct_object = entry_point("touchsdf_bringup.reconstruct_object", "reconstruct_object")
evaluate = entry_point("touchsdf_bringup.evaluate", "evaluate")
latent_projection = entry_point("touchsdf_bringup.latent_projection", "latent_projection")
load_test = entry_point("touchsdf_bringup.load_test", "load_test")
real_objects = entry_point("touchsdf_bringup.real_objects", "real_objects")
