"""How hls_interfaces is built: the manifest and CMakeLists agree, the message wheels'
/opt/python paths are replaced inside the CMake run (the installed files stay as they are),
and `make venv` rebuilds on exactly the package's sources and is a no-op otherwise."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import sysconfig
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from tests.packaging.architecture import declared_keys, interface_references, required_keys

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "src" / "hls_interfaces"
VENV = Path(sys.prefix)


def _cmake_list(name: str) -> list:
    """The arguments of rosidl_generate_interfaces in CMakeLists.txt: (files, DEPENDENCIES)."""
    text = (PACKAGE / "CMakeLists.txt").read_text()
    body = re.search(r"rosidl_generate_interfaces\(\$\{PROJECT_NAME\}(.*?)\)", text, re.S).group(1)
    files, _, deps = body.partition("DEPENDENCIES")
    return {"files": re.findall(r'"([^"]+)"', files), "deps": deps.split()}[name]


def test_package_xml_is_a_format_3_rosidl_interface_package():
    root = ET.parse(PACKAGE / "package.xml").getroot()
    assert root.get("format") == "3" and root.findtext("name") == "hls_interfaces"
    assert root.findtext("export/build_type") == "ament_cmake"
    assert [e.text for e in root.iter("member_of_group")] == ["rosidl_interface_packages"]
    assert {e.text for e in root.iter("buildtool_depend")} == {"ament_cmake", "rosidl_default_generators"}
    # action_msgs: rosidl_generate_interfaces refuses an action without it (goal ids, status).
    assert {e.text for e in root.iter("depend")} == {
        "std_msgs",
        "rcl_interfaces",
        "builtin_interfaces",
        "action_msgs",
    }
    assert not (PACKAGE / "setup.py").exists()


def test_cmakelists_generates_every_interface_file_with_the_declared_dependencies():
    on_disk = sorted(
        f"{kind}/{p.name}" for kind in ("msg", "srv", "action") for p in (PACKAGE / kind).glob(f"*.{kind}")
    )
    assert sorted(_cmake_list("files")) == on_disk  # a new file must be listed to be built
    declared = {e.text for e in ET.parse(PACKAGE / "package.xml").getroot().iter("depend")}
    # rosidl adds action_msgs (and service_msgs) to an action's dependencies itself.
    assert set(_cmake_list("deps")) == declared - {"action_msgs"}


def test_the_dependency_check_sees_what_a_message_contains(tmp_path):
    """Control for the architecture test on hls_interfaces: a field of another package's type
    is a requirement, and so are the types inside it."""
    assert required_keys(PACKAGE).keys() == declared_keys(PACKAGE)
    fake = tmp_path / "fake_interfaces"
    (fake / "msg").mkdir(parents=True)
    (fake / "msg" / "Pose.msg").write_text("geometry_msgs/PoseStamped pose\nfloat64 x\n")
    found = interface_references(fake)
    assert set(found) == {"geometry_msgs", "std_msgs", "builtin_interfaces"}
    assert found["geometry_msgs"] == {"msg/Pose.msg"}
    # An action: each of its sections is a message; action_msgs is needed for any action.
    (fake / "action").mkdir()
    (fake / "action" / "Go.action").write_text(
        "float64 x\n---\nsensor_msgs/JointState last\n---\nPose feedback\n"
    )
    found = interface_references(fake)
    assert found["action_msgs"] == {"action/Go.action"}
    assert found["sensor_msgs"] == {"action/Go.action"}
    assert found["geometry_msgs"] == {"msg/Pose.msg", "action/Go.action"}
    (fake / "action" / "Bad.action").write_text("float64 x\n---\nfloat64 y\n")
    with pytest.raises(ValueError, match="2 sections"):
        interface_references(fake)


def _generator_py_exports():
    return sorted((VENV / "share").glob("*/cmake/*__rosidl_generator_pyExport.cmake"))


def test_the_wheels_generator_py_exports_are_left_untouched():
    """Nothing rewrites the installed files: the workaround lives in CMakeLists.txt."""
    exports = _generator_py_exports()
    stale = [p for p in exports if "/opt/python/" in p.read_text()]
    assert {p.parent.parent.name for p in stale} >= {"std_msgs", "rcl_interfaces", "builtin_interfaces"}


@pytest.mark.slow
def test_cmake_configure_replaces_the_missing_build_machine_include_paths(tmp_path):
    cmake = shutil.which("cmake")
    assert cmake, "cmake is not on PATH (make venv needs it too)"
    exports = {p.parent.parent.name: p.read_text() for p in _generator_py_exports()}
    opt = re.search(r'"(/opt/python/[^;"]*/include/python3\.\d+)', exports["std_msgs"]).group(1)
    run = subprocess.run(
        [
            cmake,
            "-S",
            str(PACKAGE),
            "-B",
            str(tmp_path),
            "-DBUILD_TESTING=OFF",
            f"-DPython3_EXECUTABLE={VENV / 'bin' / 'python3'}",
        ],
        env={"PATH": "/usr/bin:/bin", "AMENT_PREFIX_PATH": str(VENV)},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    replaced = re.findall(r"hls_interfaces: (\S+): build-machine include paths replaced by (\S+)", run.stdout)
    if Path(opt).is_dir():  # a machine that has the wheels' build Python: nothing to replace
        assert replaced == []
        return
    targets = {target for target, _ in replaced}
    assert {
        f"{p}::{p}__rosidl_generator_py" for p in ("std_msgs", "rcl_interfaces", "builtin_interfaces")
    } <= targets
    for _, dirs in replaced:
        assert dirs.split(";") and all(Path(d).is_dir() for d in dirs.split(";")), dirs
        assert not any(d.startswith("/opt/python/") for d in dirs.split(";"))
    # The generated Python C library compiles against this Python's headers, not the wheels'.
    flags = (tmp_path / "CMakeFiles" / "hls_interfaces__rosidl_generator_py.dir" / "flags.make").read_text()
    assert "/opt/python/" not in flags
    assert sysconfig.get_paths()["include"] in flags


def test_configure_without_any_ros_prefix_names_what_is_missing(tmp_path):
    run = subprocess.run(
        [shutil.which("cmake"), "-S", str(PACKAGE), "-B", str(tmp_path)],
        env={"PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode != 0
    assert "ament_cmake not found" in run.stderr and "AMENT_PREFIX_PATH" in run.stderr


def _make_question(*args: str) -> int:
    """`make -q venv`: 0 when the target is up to date; nothing is run either way."""
    assert VENV == ROOT / ".venv", f"the tests run in {VENV}, not the Makefile's {ROOT / '.venv'}"
    return subprocess.run(["make", "-q", *args, "venv"], cwd=ROOT, capture_output=True, timeout=60).returncode


def test_make_venv_is_up_to_date_after_it_ran():
    assert _make_question() == 0
    stamp = VENV / ".hls_interfaces-installed"
    assert stamp.is_file()
    assert (
        VENV / "lib/python3.11/site-packages/hls_interfaces/msg/__init__.py"
    ).stat().st_mtime <= stamp.stat().st_mtime


@pytest.mark.parametrize(
    "source",
    [
        "CMakeLists.txt",
        "package.xml",
        "msg/CurrentCommand.msg",
        "msg/DesignRecord.msg",
        "msg/StateSpace.msg",
        "action/MoveTo.action",
    ],
)
def test_make_venv_rebuilds_when_a_package_source_changes(source):
    # -W: "as if the file were just modified", without touching it.
    assert _make_question("-W", f"src/hls_interfaces/{source}") == 1


def test_make_venv_does_not_rebuild_for_other_files(tmp_path):
    assert _make_question("-W", "src/hls_interfaces/README.md") == 0
    assert _make_question("-W", "docs/architecture.md") == 0
