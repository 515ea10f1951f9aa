"""This package's executables, as setup.py's console_scripts name them: each imports its module
only when run, so that a stop signal during the import ends it quietly (cli.entry_point)."""

from touchsdf_common.cli import entry_point

recon_node = entry_point("touchsdf_recon.recon_node", "recon_node")
make_sdf_dataset = entry_point("touchsdf_recon.sdf_data", "make_sdf_dataset")
train_deepsdf = entry_point("touchsdf_recon.train_deepsdf", "train_deepsdf")
