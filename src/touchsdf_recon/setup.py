"""ament_python package touchsdf_recon; executables land in lib/<pkg>, where `ros2 run` looks."""

import glob
import os

from setuptools import find_packages, setup

PACKAGE = "touchsdf_recon"


def share_files(patterns: list[str]) -> list[tuple[str, list[str]]]:
    """data_files entries installing each matched file under share/<pkg>/, keeping its folder."""
    by_dir: dict[str, list[str]] = {}
    for pattern in patterns:
        for path in sorted(glob.glob(pattern)):
            if os.path.isfile(path):
                by_dir.setdefault(os.path.join("share", PACKAGE, os.path.dirname(path)), []).append(path)
    return sorted(by_dir.items())


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        *share_files(['config/*.yaml', 'models/*/*']),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="touchsdf-ros developers",
    maintainer_email="touchsdf-ros@example.com",
    description="DeepSDF prior, test-time latent fit, meshing, metrics, recon_node",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "recon_node = touchsdf_recon.executables:recon_node",
            "make_sdf_dataset = touchsdf_recon.executables:make_sdf_dataset",
            "train_deepsdf = touchsdf_recon.executables:train_deepsdf",
        ],
    },
)
