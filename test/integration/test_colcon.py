"""A full ROS 2 install: colcon discovers the packages with the README's explicit paths, builds the Python
package into an install space, and `ros2 run roloma <node>` would find the nodes there (<prefix>/lib/roloma),
which read their config from <prefix>/share/roloma through the ament index."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from roloma_planner.config import repo_root

ROOT = repo_root()
COLCON = ROOT / ".venv" / "colcon" / "bin" / "colcon"
NODES = ("planner_node", "simulator_node", "streamer_node", "recorder_node", "host_monitor_node")
# The README's paths (the interface packages sit inside the repo's own package, where colcon stops descending).
PATHS = (str(ROOT), str(ROOT / "roloma_msgs_py" / "roloma_msgs"), str(ROOT / "roloma_msgs_py" / "tf2_msgs"))


def colcon(*args: str, cwd: Path) -> str:
    assert COLCON.is_file(), f"{COLCON} missing: run make install"
    out = subprocess.run([str(COLCON), "--log-base", str(cwd / "log"), *args], cwd=cwd, capture_output=True,
                         text=True, timeout=240)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    return out.stdout


def test_discovery_with_the_readme_paths(tmp_path):
    found = {line.split("\t")[0]: line.split("\t")[2] for line in colcon("list", "--paths", *PATHS,
                                                                          cwd=tmp_path).splitlines()}
    assert found == {"roloma": "(ros.ament_python)", "roloma_msgs": "(ros.ament_cmake)",
                     "tf2_msgs": "(ros.ament_cmake)"}
    # build order: the interfaces before the package that uses them
    order = colcon("list", "--topological-order", "--names-only", "--paths", *PATHS, cwd=tmp_path).split()
    assert order.index("roloma_msgs") < order.index("roloma") and order.index("tf2_msgs") < order.index("roloma")
    # without the paths colcon sees only the top package (why the README gives them)
    bare = colcon("list", "--names-only", "--base-paths", str(ROOT), cwd=tmp_path).split()
    assert bare == ["roloma"]


@pytest.fixture(scope="module")
def install_space(tmp_path_factory) -> Path:
    """`colcon build` of roloma and roloma_msgs as the README gives it, against the ROS 2 found in this venv (the pip
    wheels stand in for /opt/ros/jazzy: AMENT_PREFIX_PATH and CMAKE_PREFIX_PATH point at it, as its setup.bash
    would). tf2_msgs is left out: a ROS install has it."""
    ws = tmp_path_factory.mktemp("colcon_ws")
    env_keys = {"AMENT_PREFIX_PATH": sys.prefix, "CMAKE_PREFIX_PATH": sys.prefix,
                "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    old = {k: os.environ.get(k) for k in env_keys}
    os.environ.update(env_keys)
    try:
        colcon("build", "--paths", *PATHS[:2], "--build-base", str(ws / "build"), "--install-base",
               str(ws / "install"), "--cmake-args", "-G", "Ninja", f"-DPython3_EXECUTABLE={sys.executable}",
               "-DBUILD_TESTING=OFF", cwd=ws)
    finally:
        for k, v in old.items():
            os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)
    return ws / "install"


def test_build_installs_the_nodes_where_ros2_run_looks(install_space):
    install_space = install_space / "roloma"
    lib = install_space / "lib" / "roloma"
    for name in NODES:
        assert (lib / name).is_file() and os.access(lib / name, os.X_OK), name
    assert (install_space / "share" / "ament_index" / "resource_index" / "packages" / "roloma").is_file()
    for name in ("system.yaml", "controller.yaml", "solver.yaml", "sim.yaml", "robot.yaml"):
        assert (install_space / "share" / "roloma" / "config" / name).is_file()
    assert list((install_space / "share" / "roloma" / "models" / "props").glob("*.xml"))


def installed_env(install_space: Path) -> dict:
    """The environment `source install/setup.bash` gives: both packages' site-packages and prefixes first."""
    sites = [str(next((install_space / p / "lib").glob("python3.*/site-packages"))) for p in ("roloma", "roloma_msgs")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sites),
           "AMENT_PREFIX_PATH": os.pathsep.join([str(install_space / "roloma"), str(install_space / "roloma_msgs"),
                                                 sys.prefix])}
    for k in ("ROLOMA_CONFIG_DIR", "ROLOMA_MODELS_DIR"):
        env.pop(k, None)
    return env


def test_installed_package_reads_its_share_directory(install_space):
    """The installed copy (not the checkout) finds config and models under the prefix named by the ament index, and
    the interfaces come from the install space."""
    prefix = install_space / "roloma"
    code = ("import roloma_planner, roloma_planner.config as c, roloma_planner.tasks as t, roloma_msgs.action as a;"
            "print(roloma_planner.__file__); print(c.config_dir()); print(c.models_dir()); print(a.__file__);"
            "print(len(t.get_task('turn_wheel').defaults()))")
    out = subprocess.run([sys.executable, "-c", code], env=installed_env(install_space), capture_output=True,
                         text=True, timeout=120, cwd=install_space)
    assert out.returncode == 0, out.stderr[-2000:]
    module, config, models, msgs, n_params = out.stdout.split()
    assert Path(module).is_relative_to(prefix)
    assert Path(config) == prefix / "share" / "roloma" / "config"
    assert Path(models) == prefix / "share" / "roloma" / "models"
    assert Path(msgs).is_relative_to(install_space / "roloma_msgs")
    assert int(n_params) > 0   # the task's defaults, read from share/roloma/config/tasks/turn_wheel.yaml


def test_installed_node_executable_runs(install_space):
    """What `ros2 run roloma planner_node --ros-args -p config:=...` executes: the installed script reaches the
    node, which answers a bad config path with one line and exit code 2."""
    script = install_space / "roloma" / "lib" / "roloma" / "planner_node"
    env = {**installed_env(install_space), "ROS_DOMAIN_ID": "93", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    out = subprocess.run([sys.executable, str(script), "--ros-args", "-p", "config:=/nonexistent/system.yaml"],
                         env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr[-2000:]
    assert "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines()[-1] == "planner_node: error: roloma config not found: /nonexistent/system.yaml"
