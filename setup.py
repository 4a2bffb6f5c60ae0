"""roloma: robust loco-manipulation planning (ROS 2 Jazzy, ament_python layout)."""
from glob import glob

from setuptools import find_packages, setup

package_name = "roloma"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=["roloma_planner*", "roloma_sim*", "roloma_msgs_py*", "bench*"]),
    package_data={"roloma_planner": ["system/native/*.c"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/roloma"]),
        ("share/roloma", ["package.xml"]),
        ("share/roloma/config", glob("config/*.yaml")),
        ("share/roloma/config/tasks", glob("config/tasks/*.yaml")),
        ("share/roloma/models/props", glob("models/props/*.xml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="roloma developers",
    maintainer_email="roloma@example.com",
    description="Robust loco-manipulation planning for quadruped robots with arms",
    license="BSD-3-Clause",
    python_requires=">=3.11,<3.12",
    entry_points={
        "console_scripts": [
            "roloma = roloma_planner.cli.main:main",
            # the nodes, for `ros2 run roloma <name>` in a colcon install (roloma launch starts them itself)
            "planner_node = roloma_planner.ros.nodes.planner:main",
            "simulator_node = roloma_planner.ros.nodes.simulator:main",
            "streamer_node = roloma_planner.ros.nodes.streamer:main",
            "recorder_node = roloma_planner.ros.nodes.recorder:main",
            "host_monitor_node = roloma_planner.ros.nodes.host_monitor:main",
        ],
    },
)
