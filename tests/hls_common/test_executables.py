"""The node executables import their node's module inside the call: Ctrl-C while a node is
still importing (0.3-3 s) is one line and exit 130, not a KeyboardInterrupt traceback."""

from __future__ import annotations

import importlib
import os
import re
import signal
import subprocess
import sys
from importlib.metadata import entry_points

import pytest

from hls_common import executables

#: The suite's packages with node executables (``hls``, the command line, is not a node).
NODE_PACKAGES = ("ballscrew_sim", "hls_controller", "hls_design", "hls_tools", "hls_bringup")


def _node_entry_points():
    return [
        ep
        for ep in entry_points(group="console_scripts")
        if ep.value.split(".")[0] in NODE_PACKAGES and ep.name != "hls"
    ]


@pytest.fixture(autouse=True)
def _keep_pytests_sigint_handler():
    """run_main_of installs its start-up handler in the calling process."""
    handler = signal.getsignal(signal.SIGINT)
    yield
    signal.signal(signal.SIGINT, handler)


def test_an_interrupt_while_the_module_imports_is_one_line_and_exit_130(tmp_path, monkeypatch, capsys):
    (tmp_path / "slow_node_module.py").write_text("raise KeyboardInterrupt\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert executables.run_main_of("slow_node_module", "slow_node") == 130
    assert capsys.readouterr().err == "slow_node: interrupted while starting\n"


def test_the_main_of_the_module_is_called_and_its_status_returned(tmp_path, monkeypatch):
    (tmp_path / "status_node_module.py").write_text("def main():\n    return 7\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert executables.run_main_of("status_node_module", "status_node") == 7


#: A node module whose import gets a SIGINT that a library then swallows (a broad except, a
#: finaliser) or turns into another error, as SciPy's import did once.
_SIGINT_IN_A_LIBRARY = """
import os, signal, time
try:
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(2.0)  # the handler runs here
except BaseException as exc:
    if {converts!r}:
        raise RuntimeError("Error calling __set_name__") from exc
def main():
    print("main ran", flush=True)
    return 0
"""


@pytest.mark.parametrize("converts", [False, True], ids=["swallowed", "turned into RuntimeError"])
def test_an_interrupt_a_library_swallows_or_converts_still_stops_the_start(tmp_path, converts):
    (tmp_path / "library_node_module.py").write_text(_SIGINT_IN_A_LIBRARY.format(converts=converts))
    run = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from hls_common.executables import run_main_of;"
            "sys.exit(run_main_of('library_node_module', 'library_node'))",
        ],
        env={**os.environ, "PYTHONPATH": str(tmp_path)},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 130, run.stdout + run.stderr
    assert "main ran" not in run.stdout
    assert run.stderr == "library_node: interrupted while starting\n"


def test_every_node_executable_goes_through_run_main_of_to_its_node_modules_main(monkeypatch):
    found = _node_entry_points()
    assert {ep.name for ep in found} >= {
        "sim_node",
        "controller_node",
        "reference_node",
        "design_node",
        "recorder",
        "foxglove_bridge",
        "supervisor",
    }
    calls = []
    monkeypatch.setattr(
        executables, "run_main_of", lambda module, executable: calls.append((module, executable)) or 0
    )
    for ep in found:
        assert ep.module.endswith(".executables"), ep
        calls.clear()
        assert ep.load()() == 0
        [(module, executable)] = calls
        assert executable == ep.name
        assert callable(importlib.import_module(module).main), module


#: The import-time report's line of a submodule of python-control: the design node's
#: module is then importing it (2-3 s here), after the entry point's imports, before rclpy
#: and the node start.
_INSIDE_THE_NODE_IMPORTS = re.compile(r"^import time:.*\|\s+control\.")


@pytest.mark.ros
def test_the_design_node_stopped_while_it_imports_exits_130_without_a_traceback():
    """SIGINT while the design node imports its module (python-control, SciPy: 1-3 s; it
    printed a traceback there before). The moment comes from the interpreter's own report
    of each finished import (``PYTHONPROFILEIMPORTTIME``), not from a time measured
    beforehand: on a loaded host an import takes a different time in every process."""
    from hls_bringup.ros2run import resolve_executable

    node = subprocess.Popen(
        [str(resolve_executable("hls_design", "design_node"))],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "PYTHONPROFILEIMPORTTIME": "1"},
    )
    try:
        lines = []
        for line in node.stdout:
            lines.append(line)
            if _INSIDE_THE_NODE_IMPORTS.match(line):
                node.send_signal(signal.SIGINT)
                break
        rest, _ = node.communicate(timeout=60)
    finally:
        if node.poll() is None:
            node.kill()
            node.wait()
    assert any(_INSIDE_THE_NODE_IMPORTS.match(line) for line in lines), "".join(lines[-20:])
    output = "".join(line for line in (*lines, *rest.splitlines(True)) if not line.startswith("import time:"))
    assert node.returncode == 130, output
    assert "Traceback" not in output
    assert output.strip().endswith("design_node: interrupted while starting"), output
