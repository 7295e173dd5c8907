"""ament_python package definition for rlslm_ros (also installable with plain pip)."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE_NAME = "rlslm_ros"
HERE = Path(__file__).resolve().parent


def tree_data_files(folder: str) -> list[tuple[str, list[str]]]:
    """data_files entries installing ``folder`` recursively under share/<package>/."""
    entries = []
    for directory in sorted(p for p in (HERE / folder).rglob("*") if p.is_dir()) + [HERE / folder]:
        files = sorted(str(f.relative_to(HERE)) for f in directory.iterdir() if f.is_file())
        if files:
            entries.append((f"share/{PACKAGE_NAME}/{directory.relative_to(HERE)}", files))
    return entries


CONSOLE_SCRIPTS = [
    # ROS 2 nodes (ros2 run rlslm_ros <node>)
    "perception_stub_node = rlslm_ros.nodes.perception_stub_node:entry",
    "policy_node = rlslm_ros.nodes.policy_node:entry",
    "comfort_field_node = rlslm_ros.nodes.comfort_field_node:entry",
    # command-line tools
    "rlslm-field = rlslm_ros.cli.field:entry",
    "rlslm-train = rlslm_ros.cli.train:entry",
    "rlslm-rollout = rlslm_ros.cli.rollout:entry",
    "rlslm-bag = rlslm_ros.cli.bag:entry",
    "rlslm-demo = rlslm_ros.cli.demo:entry",
    "rlslm-bench = rlslm_ros.cli.bench:entry",
]

setup(
    name=PACKAGE_NAME,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "benchmarks"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE_NAME}"]),
        (f"share/{PACKAGE_NAME}", ["package.xml"]),
        *tree_data_files("config"),
        *tree_data_files("models"),
    ],
    install_requires=["setuptools"],
    # rlslm-bench --ray-address runs its jobs on a Ray cluster (rlslm_ros.bench.runner.RAY_REQUIREMENT).
    extras_require={"ray": ["ray[default]==2.60.0"]},
    zip_safe=True,
    maintainer="rlslm_ros maintainers",
    maintainer_email="maintainers@rlslm-ros.org",
    description="Socially-aware navigation with the RLSLM social locomotion model for ROS 2",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
