"""What the packages under ``src/`` import, and what their ``package.xml`` files declare.

Used by ``test_architecture.py``, in the way ``rosdep check`` compares a package's code with
its manifest: every module a package imports (at any depth, lazy imports included) must be
declared as a dependency, and every declared run dependency must be imported.
"""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Dict, Iterator, Set

import yaml

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "src"

#: Python import name -> rosdep key, for the modules that are not ROS packages.
ROSDEP_KEYS: Dict[str, str] = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "numba": "python3-numba",
    "llvmlite": "python3-llvmlite",
    "control": "python3-control",
    "slycot": "python3-slycot",
    "rosbags": "python3-rosbags",
    "dask": "python3-dask",
    "distributed": "python3-distributed",
    "pyarrow": "python3-pyarrow",
    "optuna": "python3-optuna",
    "pytest": "python3-pytest",
    # PyPI only (foxglove-sdk): rosdep's convention for a pip package
    "foxglove": "python3-foxglove-sdk-pip",
    "can": "python3-can",
    "canopen": "python3-canopen-pip",
    "can_remote": "python3-can-remote-pip",
}

#: Dependency tags that a package needs at run time.
RUN_TAGS = ("depend", "exec_depend")


def packages() -> Dict[str, Path]:
    """``{name: directory}`` of every package under ``src/`` (a directory with a package.xml)."""
    return {path.parent.name: path.parent for path in sorted(SRC.glob("*/package.xml"))}


def build_type(package_dir: Path) -> str:
    """``<export><build_type>`` of the package (``ament_python``, ``ament_cmake``)."""
    return ET.parse(package_dir / "package.xml").getroot().findtext("export/build_type", "").strip()


def python_packages() -> Dict[str, Path]:
    """The ament_python packages (the ones with a setup.py and Python modules)."""
    return {name: d for name, d in packages().items() if build_type(d) == "ament_python"}


def is_interface_package(package_dir: Path) -> bool:
    """A rosidl message package: a member of the ``rosidl_interface_packages`` group."""
    root = ET.parse(package_dir / "package.xml").getroot()
    return any(
        (element.text or "").strip() == "rosidl_interface_packages"
        for element in root.iter("member_of_group")
    )


#: Sections of an interface file, in order (rosidl's ``---`` separators).
INTERFACE_SECTIONS = {
    "msg": ("",),
    "srv": ("_Request", "_Response"),
    "action": ("_Goal", "_Result", "_Feedback"),
}
#: Packages that rosidl_generate_interfaces needs for a kind of interface file beyond the
#: types its fields name, as the ROS 2 tutorials declare them: an action's goal ids, status
#: and services come from action_msgs (which brings unique_identifier_msgs and
#: service_msgs); a service's event type comes with rosidl_default_runtime.
IMPLICIT_INTERFACE_DEPENDENCIES = {"msg": (), "srv": (), "action": ("action_msgs",)}


def interface_sections(path: Path) -> Dict[str, str]:
    """``{type suffix: .msg text}`` of an interface file: one section for a ``.msg``, the
    request and response of a ``.srv``, the goal, result and feedback of an ``.action``."""
    kind = path.suffix[1:]
    parts = [""]
    for line in path.read_text().splitlines():
        if line.strip() == "---":
            parts.append("")
        else:
            parts[-1] += line + "\n"
    suffixes = INTERFACE_SECTIONS[kind]
    if len(parts) != len(suffixes):
        raise ValueError(f"{path}: {len(parts)} sections separated by '---', a .{kind} has {len(suffixes)}")
    return dict(zip(suffixes, parts))


def interface_references(package_dir: Path) -> Dict[str, Set[str]]:
    """``{package: interface files}`` of the packages whose types the package's messages,
    services and actions contain, at any depth (``std_msgs/Header`` brings
    ``builtin_interfaces``), and of the packages rosidl needs for services and actions
    (:data:`IMPLICIT_INTERFACE_DEPENDENCIES`): rosidl's generated type descriptions and headers
    name every one of them. The closure is the one rosbags writes into a bag connection (the
    ``MSG:`` sections of the full definition), with the types of other packages taken from its
    Jazzy typestore; each section of a service or an action is one message to it."""
    import re

    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    own = package_dir.name
    store = get_typestore(Stores.ROS2_JAZZY)
    files: Dict[str, Path] = {}
    found: Dict[str, Set[str]] = {}
    for kind in INTERFACE_SECTIONS:
        for path in sorted((package_dir / kind).glob(f"*.{kind}")):
            source = str(path.relative_to(package_dir))
            for package in IMPLICIT_INTERFACE_DEPENDENCIES[kind]:
                found.setdefault(package, set()).add(source)
            for suffix, text in interface_sections(path).items():
                # A section names its package's own messages without a package prefix.
                name = f"{own}/msg/{path.stem}" if kind == "msg" else f"{own}/msg/{path.stem}{suffix}"
                files[name] = path
                store.register(get_types_from_msg(text, name))
    for name, path in files.items():
        text, _ = store.generate_msgdef(name, ros_version=2)
        for package in set(re.findall(r"^MSG: ([^/\s]+)/", text, re.MULTILINE)) - {own}:
            found.setdefault(package, set()).add(str(path.relative_to(package_dir)))
    return found


def python_files(package_dir: Path) -> Iterator[Path]:
    """The package's module files and its launch files (not setup.py)."""
    yield from (package_dir / package_dir.name).rglob("*.py")
    yield from (package_dir / "launch").glob("*.py")


def imported_top_levels(path: Path) -> Set[str]:
    """Top-level names of every absolute import in ``path`` (inside functions too)."""
    names: Set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def launched_packages(package_dir: Path) -> Dict[str, Set[str]]:
    """``{package: config files}`` of the packages whose nodes the package's config files start
    (``package:`` entries of a graph description such as ``config/scenarios.yaml``)."""
    found: Dict[str, Set[str]] = {}

    def visit(value, source: str) -> None:
        if isinstance(value, dict):
            if isinstance(value.get("package"), str) and "executable" in value:
                found.setdefault(value["package"], set()).add(source)
            for item in value.values():
                visit(item, source)
        elif isinstance(value, list):
            for item in value:
                visit(item, source)

    for path in sorted((package_dir / "config").glob("*.yaml")):
        visit(yaml.safe_load(path.read_text()), str(path.relative_to(package_dir)))
    return found


def required_keys(package_dir: Path) -> Dict[str, Set[str]]:
    """``{rosdep key: files needing it}``: every import outside the standard library, and the
    packages whose nodes the package starts; for a message package, the packages of the types
    its messages contain and ``rosidl_default_runtime`` (the generated code's run time, which
    every member of ``rosidl_interface_packages`` declares)."""
    keys: Dict[str, Set[str]] = {}
    if is_interface_package(package_dir):
        keys.update(interface_references(package_dir))
        keys["rosidl_default_runtime"] = {"package.xml (member_of_group rosidl_interface_packages)"}
    for path in python_files(package_dir):
        for name in imported_top_levels(path):
            if name in sys.stdlib_module_names or name == "__future__" or name == package_dir.name:
                continue
            keys.setdefault(ROSDEP_KEYS.get(name, name), set()).add(str(path.relative_to(package_dir)))
    for name, sources in launched_packages(package_dir).items():
        if name != package_dir.name:
            keys.setdefault(name, set()).update(sources)
    return keys


def declared_keys(package_dir: Path) -> Set[str]:
    """Run dependencies declared in the package's ``package.xml``."""
    root = ET.parse(package_dir / "package.xml").getroot()
    return {element.text.strip() for tag in RUN_TAGS for element in root.iter(tag)}
