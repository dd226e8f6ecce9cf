"""Install dpm_ros with pip (`pip install .`) or colcon (`colcon build`).

All three (``pip install .``, ``pip install -e .`` / ``make install``, ``colcon build``) give the
same layout: console scripts in ``<prefix>/bin``, one shim per node in ``<prefix>/lib/dpm_ros/``
(what ``ros2 run dpm_ros <node>`` executes), the ament index marker and
``share/dpm_ros/{package.xml,config,launch,msg_docs}``.  In an editable install the shims run the
editable source (they exec the console scripts); the share/ files are copies made at install time.
"""

from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.editable_wheel import editable_wheel as _editable_wheel

PACKAGE = "dpm_ros"
HERE = Path(__file__).resolve().parent

# Nodes: executable name -> module with main().  One shim per name lives in shims/.
NODES = {
    "vehicle_simulator": "dpm_ros.nodes.vehicle_simulator",
    "pi_controller": "dpm_ros.nodes.pi_controller",
    "profile_driver": "dpm_ros.nodes.profile_driver",
    "maneuver_driver": "dpm_ros.nodes.maneuver_driver",
    "bag_recorder": "dpm_ros.nodes.bag_recorder",
    "bag_player": "dpm_ros.nodes.bag_player",
    "dpm_estimator": "dpm_ros.nodes.dpm_estimator",
    "smppi_controller": "dpm_ros.nodes.smppi_controller",
}


def tree(folder: str) -> list[tuple[str, list[str]]]:
    """data_files entries that install ``folder`` under ``share/dpm_ros/folder`` keeping its tree."""
    out = []
    root = HERE / folder
    if not root.is_dir():
        return out
    for d in sorted(p for p in [root, *root.rglob("*")] if p.is_dir()):
        files = sorted(str(f.relative_to(HERE)) for f in d.iterdir() if f.is_file())
        if files:
            out.append((f"share/{PACKAGE}/{d.relative_to(HERE)}", files))
    return out


class editable_wheel(_editable_wheel):  # noqa: N801 - the command's name
    """``pip install -e .`` (PEP 660) installs ``data_files`` too, as a normal install does.

    setuptools' editable wheel means to add them ("Installing data as non editable"), but asks the
    distribution for ``has_data()``, which it lacks (it has ``has_data_files()``), so the ament
    index marker, ``lib/dpm_ros/<node>`` and ``share/dpm_ros`` were missing and ``ros2 run`` /
    ``ros2 launch`` did not find the package (setuptools 64 … 84).  ``run_command`` runs a command
    once, so this is a no-op where setuptools already did it.
    """

    def _run_install(self, category: str) -> None:
        super()._run_install(category)
        if category == "data" and self.distribution.has_data_files():
            self.run_command("install_data")


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={PACKAGE: ["py.typed", "models/default/*.pt", "models/default/*.calibration.yaml", "mppi/*.cpp"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"lib/{PACKAGE}", [f"shims/{name}" for name in NODES]),
        *tree("config"),
        *tree("launch"),
        *tree("msg_docs"),
    ],
    python_requires=">=3.10",
    install_requires=[
        "numpy>=1.26",
        "numba>=0.60",
        "pyyaml>=6",
        "torch==2.13.0",
        "ros-jazzy-rclpy[fastrtps]==7.1.6",
        "ros-jazzy-common-interfaces==5.3.6",
        "mcap>=1.1",
        "mcap-ros2-support>=0.5",
        "matplotlib>=3.7",
        "tqdm>=4.60",
    ],
    # ruff and mypy are pinned: `make lint` (run by `make test`) must give the same verdict everywhere
    extras_require={"test": ["pytest>=7", "rosbags>=0.10", "hypothesis>=6", "colcon-core>=0.15",
                             "colcon-ros>=0.5", "colcon-python-setup-py>=0.2.8", "ruff==0.17.7", "mypy==2.4.1"],
                    "bench": ["pytorch-mppi==0.9.1"]},
    zip_safe=False,
    cmdclass={"editable_wheel": editable_wheel},
    maintainer="dpm_ros developers",
    maintainer_email="dpm_ros@example.com",
    description="Deep Pacejka Model and risk-aware SMPPI control as a ROS 2 node graph",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            *(f"{name} = {module}:main" for name, module in NODES.items()),
            "dpm-ros = dpm_ros.cli.main:main",
        ],
    },
)
