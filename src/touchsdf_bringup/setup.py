"""ament_python package touchsdf_bringup; executables land in lib/<pkg>, where `ros2 run` looks."""

import glob
import os

from setuptools import find_packages, setup

PACKAGE = "touchsdf_bringup"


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
        *share_files(['config/*.yaml', 'launch/*']),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="touchsdf-ros developers",
    maintainer_email="touchsdf-ros@example.com",
    description="Launch, parameters, demo, bag record/play, reconstruction and evaluation tools",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "bag_record = touchsdf_bringup.executables:bag_record",
            "bag_play = touchsdf_bringup.executables:bag_play",
            "bringup = touchsdf_bringup.executables:bringup",
            "reconstruct_object = touchsdf_bringup.executables:reconstruct_object",
            "evaluate = touchsdf_bringup.executables:evaluate",
            "latent_projection = touchsdf_bringup.executables:latent_projection",
            "load_test = touchsdf_bringup.executables:load_test",
            "real_objects = touchsdf_bringup.executables:real_objects",
        ],
    },
)
