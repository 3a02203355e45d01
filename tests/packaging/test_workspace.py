"""The colcon/ament contract: what a Jazzy user gets from `colcon build` and `ros2 run`.

ros2cli is not installable here, so the test does what `ros2 run` does: find the package
prefix through the ament index on AMENT_PREFIX_PATH (set by sourcing install/setup.bash),
then run <prefix>/lib/<pkg>/<exe>.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = [
    "hls_common",
    "hls_design",
    "ballscrew_sim",
    "hls_controller",
    "hls_canopen",
    "hls_tools",
    "hls_bringup",
]
#: Packages with node parameter files (hls_common holds no node).
CONFIGURED = [p for p in PACKAGES if p != "hls_common"]
#: The message package (ament_cmake, rosidl), built beside the ament_python ones.
INTERFACES = "hls_interfaces"
COLCON = Path(sys.executable).parent / "colcon"


def declared_console_scripts(package: str) -> list[str]:
    """Console script names from the package's setup.py (parsed, not executed)."""
    tree = ast.parse((ROOT / "src" / package / "setup.py").read_text())
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == "console_scripts":
                    names += [elt.value.split("=")[0].strip() for elt in value.elts]
    return names


@pytest.mark.parametrize("package", PACKAGES)
def test_package_xml_is_format_3_ament_python(package):
    root = ET.parse(ROOT / "src" / package / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == package
    assert root.find("export/build_type").text == "ament_python"
    assert (ROOT / "src" / package / "resource" / package).is_file()
    if package in CONFIGURED:
        assert list((ROOT / "src" / package / "config").glob("*.yaml")), "no parameter files"
    cfg = (ROOT / "src" / package / "setup.cfg").read_text()
    assert f"install_scripts=$base/lib/{package}" in cfg


def test_workspace_sources_are_the_src_packages_not_copies():
    src = ROOT / "ros2_ws" / "src"
    assert src.is_symlink() and src.resolve() == (ROOT / "src").resolve()


#: The colcon build of the whole workspace (the interfaces' C/C++ generation and eight Python
#: packages) takes minutes on two cores shared with the other test worker; the first test
#: that uses it pays for it, so each test here gets this long instead of the suite's 300 s.
pytestmark = pytest.mark.timeout(900)


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory):
    """`colcon build` of ros2_ws in a temporary directory; returns (install dir, environment)."""
    base = tmp_path_factory.mktemp("colcon")
    # The venv is the underlay, as /opt/ros/jazzy is on a Jazzy machine once sourced: the
    # message package's CMake build finds ament_cmake, the generators and their Python there.
    underlay = {**os.environ, "AMENT_PREFIX_PATH": sys.prefix}
    result = subprocess.run(
        [
            str(COLCON),
            "--log-base",
            str(base / "log"),
            "build",
            "--base-paths",
            str(ROOT / "ros2_ws" / "src"),
            "--build-base",
            str(base / "build"),
            "--install-base",
            str(base / "install"),
        ],
        cwd=base,
        env=underlay,
        capture_output=True,
        text=True,
        timeout=840,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    for package in [*PACKAGES, INTERFACES]:
        assert f"Finished <<< {package}" in result.stdout, result.stdout
    # The environment a user gets from `source install/setup.bash`.
    env_dump = subprocess.run(
        [
            "bash",
            "-c",
            f"source {base / 'install' / 'setup.bash'} && {sys.executable} -c "
            "'import json, os; print(json.dumps(dict(os.environ)))'",
        ],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    env = json.loads(env_dump.stdout.strip().splitlines()[-1])
    return base / "install", env


@pytest.mark.slow
def test_ament_index_and_share_files_are_installed(colcon_install):
    install, env = colcon_install
    prefixes = env["AMENT_PREFIX_PATH"].split(os.pathsep)
    for package in PACKAGES:
        assert str(install / package) in prefixes
        share = install / package / "share"
        assert (share / "ament_index" / "resource_index" / "packages" / package).is_file()
        assert (share / package / "package.xml").is_file()
        if package in CONFIGURED:
            assert list((share / package / "config").glob("*.yaml"))
    assert list((install / "hls_bringup" / "share" / "hls_bringup" / "launch").glob("*.launch.py"))


@pytest.mark.slow
def test_the_message_package_is_built_as_ament_cmake_and_its_install_is_the_one_imported(colcon_install):
    install, env = colcon_install
    prefix = install / INTERFACES
    assert str(prefix) in env["AMENT_PREFIX_PATH"].split(os.pathsep)
    share = prefix / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / INTERFACES).is_file()
    assert (share / "ament_index" / "resource_index" / "rosidl_interfaces" / INTERFACES).is_file()
    assert sorted(p.name for p in (share / INTERFACES / "msg").glob("*.msg")) == sorted(
        p.name for p in (ROOT / "src" / INTERFACES / "msg").glob("*.msg")
    )
    assert list((prefix / "lib").glob(f"lib{INTERFACES}__rosidl_typesupport_fastrtps_c.so"))
    # In the sourced environment the installed copy is imported (not the venv's), a message
    # goes through the C type support and back, and the recorder finds its definition there.
    code = (
        "import json, hls_interfaces.msg as m\n"
        "from rclpy.serialization import deserialize_message, serialize_message\n"
        "from hls_tools.bag.definitions import message_definition, _share_msg_file\n"
        "cmd = m.CurrentCommand(current_a=-1.25)\n"
        "back = deserialize_message(serialize_message(cmd), m.CurrentCommand)\n"
        "info = message_definition('hls_interfaces/msg/DesignRecord')\n"
        "print(json.dumps({'module': m.__file__, 'current_a': back.current_a,\n"
        "    'source': info.source, 'msg': str(_share_msg_file(info.msgtype, []))}))\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=install, capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 0, run.stderr
    found = json.loads(run.stdout.strip().splitlines()[-1])
    assert Path(found["module"]).is_relative_to(prefix), found
    assert found["current_a"] == -1.25
    assert found["source"] == "share"
    assert Path(found["msg"]) == share / INTERFACES / "msg" / "DesignRecord.msg"


@pytest.mark.slow
@pytest.mark.parametrize("package", PACKAGES)
def test_every_console_script_resolves_like_ros2_run_and_answers_help(colcon_install, package):
    install, env = colcon_install
    for exe in declared_console_scripts(package):
        resolve = subprocess.run(
            [
                sys.executable,
                "-c",
                "import sys; from hls_bringup.ros2run import resolve_executable, package_prefix;"
                f"print(resolve_executable({package!r}, {exe!r}))",
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert resolve.returncode == 0, f"{package}/{exe} not resolvable: {resolve.stderr}"
        path = Path(resolve.stdout.strip())
        assert path == install / package / "lib" / package / exe
        # The installed copy of the code must be the one that runs, not the sources.
        help_run = subprocess.run([str(path), "--help"], env=env, capture_output=True, text=True, timeout=120)
        assert help_run.returncode == 0, f"{package}/{exe} --help failed:\n{help_run.stderr}"
        assert "usage" in (help_run.stdout + help_run.stderr).lower(), f"{exe}: no usage text"


@pytest.mark.slow
def test_numeric_core_never_imports_rclpy():
    core = [
        "hls_design.plant",
        "hls_design.design",
        "ballscrew_sim.kernel",
        "ballscrew_sim.plant",
        "ballscrew_sim.cia402_slave",
        "hls_canopen.drive",
        "hls_controller.runtime",
        "hls_tools.closed_loop",
        "hls_tools.metrics",
        "hls_tools.bag",
        "hls_bringup.graph",
        "hls_common.params_file",
        "hls_common.friction",
    ]
    code = (
        "import importlib, sys\n"
        f"for name in {core!r}:\n    importlib.import_module(name)\n"
        "print('rclpy' in sys.modules)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "False"
