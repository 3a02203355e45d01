"""Package boundaries: what each package loads, declares and defines.

* A controller deploys without the simulator: ``import hls_controller.controller_node``
  loads nothing of the simulator, the synthesis stack, matplotlib, the tools or the bring-up,
  and the simulator node nothing of the controller or the design.
* The functional core of every package imports no ``rclpy``; only the ROS shells do.
* Every ``package.xml`` declares what its code imports (and the packages whose nodes it
  starts), and declares nothing it does not need, as ``rosdep check`` would see it.
* One implementation of each shared concept: the friction law, the params-file loader, the
  bag reader, the start-readiness check, the plant constants' names, the error classes; and
  one root for the errors, ``HlsError``.
* ``duplicates`` (the workplace's duplicate finder) reports at most 3 pairs in ``src/`` and
  ``bench/`` beyond boilerplate and the ``setup.py`` files.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Dict, List

import pytest

from tests.packaging.architecture import (
    REPO,
    SRC,
    declared_keys,
    packages,
    python_files,
    python_packages,
    required_keys,
)

#: Top-level modules a controller node must not load (issue 11).
CONTROLLER_FORBIDDEN = (
    "control",
    "slycot",
    "matplotlib",
    "ballscrew_sim",
    "hls_design",
    "hls_tools",
    "hls_bringup",
)
SIM_FORBIDDEN = ("hls_controller", "hls_design", "control", "slycot", "hls_tools", "hls_bringup")

#: Modules that are ROS shells (nodes and ROS plumbing); every other module is functional core.
ROS_SHELLS = {
    "hls_common": {"qos", "executors", "node_main", "managed_node"},
    "hls_design": {"design_node"},
    "ballscrew_sim": {"sim_node"},
    "hls_controller": {"controller_node", "reference_node", "move_to_server", "set_point_subscription"},
    "hls_tools": {"recorder_node", "bridge_node"},
    "hls_commission": set(),
    # demo_preload: hls demo's fork server imports the nodes (rclpy) once for its children.
    "hls_bringup": {
        "supervisor",
        "composed",
        "demo_preload",
        "drive_watcher",
        "topic_cli",
        "param_cli",
        "lifecycle_cli",
        "cli_node",
    },
    "hls_canopen": set(),
}

#: Which project packages each package may depend on (the layout of docs/architecture.md).
#: The message package hls_interfaces is below all of them: any package may use its messages,
#: and it depends on no project package.
ALLOWED_PROJECT_DEPENDENCIES = {
    "hls_interfaces": set(),
    "hls_common": {"hls_interfaces"},
    "hls_design": {"hls_common", "hls_interfaces"},
    "ballscrew_sim": {"hls_common", "hls_interfaces"},
    "hls_controller": {"hls_common", "hls_interfaces"},
    "hls_tools": {"hls_common", "hls_design", "hls_controller", "ballscrew_sim", "hls_interfaces"},
    # Commissioning runs on a user's machine, which has no simulator: never ballscrew_sim.
    "hls_commission": {"hls_common", "hls_design", "hls_controller", "hls_interfaces"},
    "hls_bringup": {
        "hls_common",
        "hls_design",
        "ballscrew_sim",
        "hls_controller",
        "hls_tools",
        "hls_canopen",
        "hls_commission",
        "hls_interfaces",
    },
    "hls_canopen": {"hls_common"},
}


def _loaded_by(module: str) -> Dict[str, object]:
    """Import ``module`` in a fresh interpreter: its import time [s] and the modules loaded."""
    code = (
        "import json, sys, time\n"
        "start = time.perf_counter()\n"
        f"import {module}\n"
        "elapsed = time.perf_counter() - start\n"
        "print(json.dumps({'seconds': elapsed, 'modules': sorted(sys.modules)}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _top_levels(modules: List[str]) -> set:
    return {name.split(".")[0] for name in modules}


def test_the_controller_node_loads_nothing_of_the_simulator_or_the_synthesis_stack():
    loaded = _loaded_by("hls_controller.controller_node")
    forbidden = sorted(_top_levels(loaded["modules"]) & set(CONTROLLER_FORBIDDEN))
    assert forbidden == [], f"import hls_controller.controller_node loads {forbidden}"
    # The check sees what it looks for: rclpy and the controller's own kernel are loaded.
    assert {"rclpy", "numba", "hls_common"} <= _top_levels(loaded["modules"])
    print(
        f"\nimport hls_controller.controller_node: {loaded['seconds']:.3f} s, "
        f"{len(loaded['modules'])} modules"
    )


def test_the_simulator_node_loads_nothing_of_the_controller_or_the_design():
    loaded = _loaded_by("ballscrew_sim.sim_node")
    forbidden = sorted(_top_levels(loaded["modules"]) & set(SIM_FORBIDDEN))
    assert forbidden == [], f"import ballscrew_sim.sim_node loads {forbidden}"
    assert "rclpy" in _top_levels(loaded["modules"])


@pytest.mark.slow
def test_the_forbidden_list_would_catch_a_violation():
    """Control for the two tests above: the bring-up does load the synthesis stack."""
    loaded = _loaded_by("hls_bringup.composed")
    assert "hls_design" not in _top_levels(loaded["modules"])  # loaded lazily, at construction
    loaded = _loaded_by("hls_design.design")
    assert {"control", "slycot"} <= _top_levels(loaded["modules"])


def _core_modules() -> List[str]:
    names = []
    for package, directory in python_packages().items():
        for path in sorted((directory / package).rglob("*.py")):
            parts = path.relative_to(directory).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            if parts[-1] in ROS_SHELLS[package] or parts[-1] == "__main__":
                continue
            names.append(".".join(parts))
    return names


@pytest.mark.slow
def test_the_functional_core_of_every_package_never_imports_rclpy():
    core = _core_modules()
    assert "hls_controller.runtime" in core and "hls_tools.bag.reader" in core
    code = (
        "import importlib, sys\n"
        f"for name in {core!r}:\n    importlib.import_module(name)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", f"the functional core loads {out.stdout.strip()}"


@pytest.mark.parametrize("package", sorted(packages()))
def test_package_xml_declares_every_import_and_nothing_else(package):
    directory = packages()[package]
    required = required_keys(directory)
    declared = declared_keys(directory)
    missing = {key: sorted(files) for key, files in required.items() if key not in declared}
    assert not missing, f"{package}/package.xml lacks run dependencies that its code needs: {missing}"
    unused = sorted(declared - set(required))
    assert not unused, f"{package}/package.xml declares dependencies nothing uses: {unused}"


@pytest.mark.parametrize("package", sorted(packages()))
def test_dependencies_between_the_packages_point_one_way(package):
    project = set(packages())
    depends_on = declared_keys(packages()[package]) & project
    assert depends_on <= ALLOWED_PROJECT_DEPENDENCIES[package], (
        f"{package} depends on {sorted(depends_on - ALLOWED_PROJECT_DEPENDENCIES[package])}"
    )


def _source_files():
    for directory in python_packages().values():
        yield from python_files(directory)


def _files_matching(pattern: str) -> List[str]:
    regex = re.compile(pattern)
    return sorted(str(path.relative_to(SRC)) for path in _source_files() if regex.search(path.read_text()))


def test_the_friction_law_is_written_once():
    # exp(-|v|/ws): the Stribeck shape, wherever a Stribeck velocity is divided into a speed.
    found = _files_matching(r"exp\([^)\n]*/[^)\n]*stribeck")
    assert found == ["hls_common/hls_common/friction.py"], found


def test_the_friction_law_is_the_one_used_by_the_simulator_the_feedforward_and_the_identification():
    import numpy as np

    from ballscrew_sim import kernel
    from ballscrew_sim.plant import PlantParameters
    from hls_common.friction import stribeck_level, stribeck_levels, tustin_friction
    from hls_controller.feedforward import FrictionFeedforward

    params = PlantParameters()
    speeds = np.array([1e-5, 3e-4, 1e-3, 5e-3])
    levels = stribeck_levels(
        speeds, params.static_friction_n, params.coulomb_friction_n, params.stribeck_velocity_m_s
    )
    for speed, level in zip(speeds, levels):
        assert level == stribeck_level(
            speed, params.static_friction_n, params.coulomb_friction_n, params.stribeck_velocity_m_s
        )
        expected = tustin_friction(
            speed,
            params.static_friction_n,
            params.coulomb_friction_n,
            params.stribeck_velocity_m_s,
            params.viscous_friction_n_s_per_m,
        )
        assert expected == level + params.viscous_friction_n_s_per_m * speed
        # The simulator's friction on a table that slides through one period.
        state = np.zeros(kernel.STATE_SIZE)
        state[kernel.S_POSITION], state[kernel.S_VELOCITY] = 0.05, speed
        applied = (expected + 1.0) / params.force_per_ampere_n_per_a  # keeps it sliding
        kernel.advance_period(state, applied, params.to_array())
        velocity = state[kernel.S_VELOCITY]
        assert velocity > 0.0
        assert state[kernel.S_FRICTION] == tustin_friction(
            velocity,
            params.static_friction_n,
            params.coulomb_friction_n,
            params.stribeck_velocity_m_s,
            params.viscous_friction_n_s_per_m,
        )
        feedforward = FrictionFeedforward(enabled=True)
        assert feedforward.current_a(speed, 0.0) == level / feedforward.force_per_ampere_n_per_a


def test_params_files_are_parsed_in_one_place():
    assert _files_matching(r"ros__parameters[\"']") == ["hls_common/hls_common/params_file.py"]
    # No module reads YAML with PyYAML's own rules except for files that are not params files
    # (scenario descriptions, bag metadata).
    readers = _files_matching(r"yaml\.(safe_)?load\(")
    assert readers == [
        "hls_bringup/hls_bringup/graph.py",
        "hls_common/hls_common/params_file.py",
        "hls_tools/hls_tools/bag/reader.py",
    ], readers


def test_bags_are_read_in_one_place():
    assert _files_matching(r"AnyReader\(") == ["hls_tools/hls_tools/bag/reader.py"]


def test_one_definition_of_each_shared_name():
    definitions = {
        r"^class ParameterFileError\b": ["hls_common/hls_common/errors.py"],
        r"^class PlantParameters\b": ["ballscrew_sim/ballscrew_sim/plant.py"],
        r"^RECORDED_TOPICS = ": ["hls_bringup/hls_bringup/readiness.py"],
        r"^START_ORDER = ": ["hls_bringup/hls_bringup/graph.py"],
        r"^def stamp_to_s\(": ["hls_common/hls_common/stamps.py"],
        r"^JOINT_NAME = ": ["hls_common/hls_common/topics.py"],
        r"^def (config_dir|package_config|default_params_path)\(": [
            "ballscrew_sim/ballscrew_sim/params.py",
            "hls_bringup/hls_bringup/graph.py",
            "hls_common/hls_common/ament.py",
            "hls_controller/hls_controller/controller_config.py",
            "hls_design/hls_design/params.py",
            "hls_tools/hls_tools/live/config.py",
            "hls_tools/hls_tools/recorder_node.py",
        ],
    }
    for pattern, expected in definitions.items():
        assert _files_matching(f"(?m){pattern}") == expected, pattern
    # Topic names are written once, in hls_common.topics (as string values, docs aside).
    assert _files_with_topic_literals() == ["hls_common/hls_common/topics.py"]


def _files_with_topic_literals() -> List[str]:
    import ast

    topic = re.compile(r"/(ballscrew|hls)/[a-z_]+")
    found = set()
    for path in _source_files():
        tree = ast.parse(path.read_text())
        docstrings = {
            id(node.body[0].value)
            for node in ast.walk(tree)
            if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef))
            and node.body
            and isinstance(node.body[0], ast.Expr)
        }
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Constant)
                and isinstance(node.value, str)
                and id(node) not in docstrings
                and topic.fullmatch(node.value)
            ):
                found.add(str(path.relative_to(SRC)))
    return sorted(found)


def test_the_supervisor_and_the_composed_graph_share_one_readiness_check():
    from hls_bringup import composed, readiness, supervisor

    for module in (composed, supervisor):
        source = Path(module.__file__).read_text()
        assert "start_blockers(" in source and "wait_until_ready(" in source, module.__name__
        assert not hasattr(module, "LOOP_LINKS")
    assert supervisor.RECORDED_TOPICS is readiness.RECORDED_TOPICS


def test_each_plant_constant_has_one_name_in_every_params_file():
    import yaml

    from hls_common import plant_constants
    from hls_common.params_file import flatten_parameters

    names = {name.split(".")[-1] for name in plant_constants.NAMES}
    # What each constant is called somewhere, by a fragment of its name.
    fragments = {
        "mass": "mass_kg",
        "torque_constant": "torque_constant_n_m_per_a",
        "screw": "screw_constant_m_per_rad",
        "lead": "screw_constant_m_per_rad",
        "viscous_friction": "viscous_friction_n_s_per_m",
    }
    seen = {}
    for path in sorted(SRC.glob("*/config/*.yaml")):
        document = yaml.safe_load(path.read_text())
        for section in document.values():
            if not isinstance(section, dict) or "ros__parameters" not in section:
                continue
            for name in flatten_parameters(section["ros__parameters"], str(path)):
                leaf = name.split(".")[-1]
                for fragment, expected in fragments.items():
                    if fragment in leaf:
                        assert leaf == expected, f"{path.name}: {name} (the name is {expected})"
                        seen.setdefault(leaf, set()).add(path.name)
    # The axis file writes each constant once (hls_common/config/axis.yaml); the design
    # node, the simulator and the feed-forward take them from it, so no node's params file
    # writes one down again.
    axis = yaml.safe_load((SRC / "hls_common" / "config" / "axis.yaml").read_text())
    in_axis = {leaf for leaf in axis["axis"]["plant"]}
    assert names <= in_axis
    assert not set(seen) & names, {leaf: sorted(files) for leaf, files in seen.items()}
    from hls_common.axis import NODE_PARAMETERS

    for node in ("design_node", "ballscrew_sim", "hls_controller"):
        taken = {field.split(".")[-1] for field in NODE_PARAMETERS[node].values()}
        assert "screw_constant_m_per_rad" in taken, node


#: How the duplicate count reads the code: each statement joined onto one line (ruff format
#: at this width, magic trailing commas ignored), so that six lines are six statements.
STATEMENT_PER_LINE = [
    "--isolated",
    "--line-length",
    "320",
    "--config",
    "format.skip-magic-trailing-comma = true",
]


def _duplicate_pairs() -> List[str]:
    """``duplicates`` on a copy of the tracked tree with one statement per line.

    The tree is laid out by ruff format, which puts a long call's arguments one per line: on
    that layout ``duplicates`` counts every pair of calls with alike argument lists as six
    shared lines. The copy joins each statement back onto one line first, so what counts is
    repeated statements, whatever the layout. The line numbers in a row are the copy's.
    """
    tracked = (
        subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True, timeout=60)
        .stdout.decode()
        .split("\0")
    )
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp)
        for name in filter(None, tracked):
            source = REPO / name
            if source.is_file() and not source.is_symlink():
                (copy / name).parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(source, copy / name)
        subprocess.run(
            [sys.executable, "-m", "ruff", "format", *STATEMENT_PER_LINE, "--quiet", "."],
            cwd=copy,
            check=True,
            timeout=120,
        )
        out = subprocess.run(
            ["duplicates", "--repo", str(copy), "--most", "200", "--seconds", "120"],
            cwd=copy,
            capture_output=True,
            text=True,
            timeout=180,
        )
    lines = out.stdout.splitlines()
    assert lines and not any(line.startswith("incomplete") for line in lines), out.stdout
    return [line for line in lines if re.match(r"D\d+ ", line)]


@pytest.mark.skipif(
    shutil.which("duplicates") is None, reason="the workplace's `duplicates` command is not on this machine"
)
@pytest.mark.slow
def test_at_most_three_duplicate_pairs_in_src_and_bench():
    counted = []
    for row in _duplicate_pairs():
        places = re.findall(r"(\S+\.py):\d+-\d+", row)
        if "boilerplate" in row or any(p.endswith("setup.py") for p in places):
            continue
        if any(p.startswith(("src/", "bench/")) for p in places):
            counted.append(row)
    assert len(counted) <= 3, "\n".join(counted)


@pytest.mark.parametrize("package", sorted(python_packages()))
def test_setup_py_finds_every_module_directory_of_the_package(package):
    """``find_packages`` (what ``setup.py`` and so ``colcon build`` install) skips a folder
    without ``__init__.py``: its modules would work from a source checkout and be missing
    from an install."""
    from setuptools import find_packages

    directory = packages()[package]
    found = set(find_packages(str(directory), exclude=["test"]))
    module_dirs = {
        str(path.parent.relative_to(directory)).replace("/", ".")
        for path in (directory / package).rglob("*.py")
        if "__pycache__" not in path.parts
    }
    assert package in found
    assert module_dirs <= found, f"not installed: {sorted(module_dirs - found)}"


#: The built-in exception classes a project error may name beside :class:`HlsError`.
BUILTIN_EXCEPTIONS = {
    "Exception",
    "BaseException",
    "ValueError",
    "RuntimeError",
    "LookupError",
    "KeyError",
    "TypeError",
    "OSError",
    "IOError",
    "IndexError",
}


def builtin_based_errors(source: str) -> List[str]:
    """Classes in ``source`` whose bases are built-in exceptions only.

    A class with one of the project's errors among its bases is under ``HlsError`` through
    it; this finds the roots, which must name ``HlsError`` itself."""
    import ast

    offenders = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.ClassDef) or node.name == "HlsError":
            continue
        bases = {
            base.id if isinstance(base, ast.Name) else base.attr if isinstance(base, ast.Attribute) else ""
            for base in node.bases
        }
        if bases & BUILTIN_EXCEPTIONS and not bases - BUILTIN_EXCEPTIONS:
            offenders.append(node.name)
    return offenders


def test_every_error_of_the_suite_is_an_hls_error():
    """One root for the suite's errors: a command or node that catches ``HlsError`` catches
    every error the suite raises on purpose (each may also be a built-in kind)."""
    assert builtin_based_errors(
        "class A(RuntimeError): pass\nclass B(HlsError, RuntimeError):"
        " pass\nclass C(A): pass\nclass D(errors.HlsError, KeyError): pass"
    ) == ["A"]
    offenders = {
        str(path.relative_to(SRC)): names
        for path in _source_files()
        if (names := builtin_based_errors(path.read_text()))
    }
    assert offenders == {}, offenders
