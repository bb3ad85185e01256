"""Packaging for sb3_irrl: Incremental Residual RL for social navigation on Stable-Baselines3."""

import os

from setuptools import find_packages, setup

with open(os.path.join("sb3_irrl", "version.txt")) as file_handler:
    __version__ = file_handler.read().strip()

with open("README.md", encoding="utf-8") as file_handler:
    long_description = file_handler.read()

# Kept apart so that the ROS 2 wheels (large, robot-only) stay optional.
extras = {
    "tests": [
        "pytest>=8",
        "pytest-timeout",
        "ruff==0.17.7",
        "mypy==2.4.1",
        # PyG's GATv2Conv is the reference our dense GATv2 layer must match (tests and benchmarks only).
        "torch-geometric==2.8.1",
        # the zoo entry point's end-to-end test (tests/test_zoo.py); [plots]: rl_zoo3.cli imports seaborn
        "rl-zoo3[plots]==2.9.2",
        "requests",
        # sb3-irrl benchmark --backend ray, run for real on a local Ray instance (tests/test_experiments.py)
        "ray>=2.9",
    ],
    # rl-zoo3 entry point sb3-irrl-zoo (rl_zoo3.cli needs requests, and seaborn via [plots] for all_plots/plot_train)
    "zoo": ["rl-zoo3[plots]==2.9.2", "requests"],
    "ray": ["ray>=2.9"],
    # The robot bridge: ROS 2 (Jazzy) wheels from PyPI (Python 3.11, x86_64); a ROS 2 robot has rclpy already.
    "robot": [
        "ros-rclpy==7.1.6",
        "ros-rmw-fastrtps-cpp==8.4.3",
        "ros-geometry-msgs==5.3.6",
        "ros-nav-msgs==5.3.6",
        "ros-visualization-msgs==5.3.6",
        "ros-std-msgs==5.3.6",
        # detections as PointCloud2 (a tracker's ids and velocities)
        "ros-sensor-msgs==5.3.6",
        "rosbags>=0.11",
        "pyyaml",
    ],
    # A robot with ROS 2 (Humble, Jazzy) from its distribution's packages: rclpy and the messages come from
    # /opt/ros/<distro> (source its setup.bash); only the pure-Python parts of the robot extra are needed.
    "robot-system": ["rosbags>=0.11", "pyyaml"],
}
# The ROS 2 tests (tests/test_robot_ros.py: real rclpy nodes in a private network namespace) run in CI too.
extras["tests"] += extras["robot"]
extras["all"] = sorted({pkg for group in ("zoo", "ray", "robot") for pkg in extras[group]})

setup(
    name="sb3_irrl",
    # the top-level zoo_configs/ folder is installed as the package sb3_irrl.zoo_configs (rl-zoo3 YAML files)
    packages=[package for package in find_packages() if package.startswith("sb3_irrl")] + ["sb3_irrl.zoo_configs"],
    package_dir={"sb3_irrl.zoo_configs": "zoo_configs"},
    package_data={"sb3_irrl": ["py.typed", "version.txt", "robot/*.yaml"], "sb3_irrl.zoo_configs": ["*.yml"]},
    install_requires=[
        "stable_baselines3>=2.9.2,<3.0",
        "gymnasium>=1.0,<2.0",
        "numpy>=1.24",
        "torch>=2.3",
        # RVO2 bindings: the ORCA pedestrians and robot, bit-identical to CrowdNav's Python-RVO2.
        "pyrvo>=0.4.3",
        "matplotlib>=3.7",
        "tensorboard>=2.14",
        "numba>=0.59",  # compiles the social force loop: 5 SFM pedestrians cost microseconds, not tens
        "tqdm",
        "rich",
        "pyyaml",  # zoo configs (sb3_irrl.zoo.load_hyperparams)
    ],
    extras_require=extras,
    entry_points={"console_scripts": ["sb3-irrl=sb3_irrl.cli:main", "sb3-irrl-zoo=sb3_irrl.zoo:main"]},
    description="Incremental Residual Reinforcement Learning (IRRL) for social navigation, as a Stable-Baselines3 plugin.",
    long_description=long_description,
    long_description_content_type="text/markdown",
    license="MIT",
    python_requires=">=3.10",
    version=__version__,
)
