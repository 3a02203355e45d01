"""Every command block of the docs pages runs in a test, or says why not and is checked.

A ``sh`` block on a page under ``docs/`` carries a marker on the line above it,
``<!-- block: KIND -->``:

``run``
    run here, with bash, in a directory of its own that links the clone's ``.venv``,
    ``src``, ``docs`` and ``examples`` (what the block writes under ``runs/`` lands there);
``run-realtime``
    the same, in the serial phase: a run in real time that other work would starve;
``same-as-readme``
    the same commands as a block of the README's tour, which ``test_readme_tour.py`` runs;
``long``
    minutes of computation (a sweep, a tuning study, a commissioning run, a friction box):
    the verbs and options it uses exist and the files it reads load with the suite's own
    readers, here; the computation itself is tested on small cases elsewhere;
``terminals``
    nodes that run until Ctrl-C, one terminal each: every executable and file it names
    exists, and every option of an ``hls`` verb it uses;
``needs-ros2``
    a ROS 2 installation (ros2cli, colcon, launch), which the venv has not: each
    ``ros2 run`` names an executable its package installs, each ``ros2 launch`` a launch
    file it ships;
``needs-machines``
    several machines (a Dask cluster);
``needs-hardware``
    a real drive on a real bus, or a host that carries its period (the CANopen recipe at
    1 kHz): its ``hls`` options are checked;
``make``
    a target of the Makefile, the commands ``.ci/run`` and a stop run: ``make -n`` knows it.

Pages with a runner of their own list it in :data:`PAGE_RUNNERS` and carry no markers.
In every block, each option of an ``hls`` verb must appear in that verb's ``--help``.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Dict, List

import pytest

from tests.docs.test_readme_tour import REPO, _STOP_JOBS, tour_blocks

DOCS = REPO / "docs"
#: Pages run block by block by a test of their own, and that test.
PAGE_RUNNERS = {"regression.md": REPO / "tests" / "system" / "test_regression_workflow.py"}
KINDS = (
    "run",
    "run-realtime",
    "same-as-readme",
    "long",
    "terminals",
    "needs-ros2",
    "needs-machines",
    "needs-hardware",
    "make",
)
_BLOCK = re.compile(r"(?:<!-- block: ([a-z0-9-]+) -->\n)?```sh\n(.*?)```", re.S)


@dataclass(frozen=True)
class Block:
    page: str
    number: int
    kind: str
    text: str

    @property
    def commands(self) -> List[str]:
        """The block's command lines, comments and continuations joined."""
        joined = self.text.replace("\\\n", " ")
        return [
            line.split(" #")[0].strip()
            for line in joined.splitlines()
            if line.strip() and not line.lstrip().startswith("#")
        ]

    def __str__(self) -> str:
        return f"docs/{self.page}, block {self.number} ({self.kind})"


def page_blocks() -> List[Block]:
    blocks = []
    for page in sorted(DOCS.glob("*.md")):
        if page.name in PAGE_RUNNERS:
            continue
        for number, match in enumerate(_BLOCK.finditer(page.read_text()), start=1):
            blocks.append(Block(page.name, number, match.group(1) or "", match.group(2)))
    return blocks


def _of_kind(*kinds: str) -> List[Block]:
    return [block for block in page_blocks() if block.kind in kinds]


def _words(command: str) -> List[str]:
    return shlex.split(command.rstrip("&").strip())


@lru_cache(maxsize=None)
def _help(verb: str) -> str:
    done = subprocess.run(
        [str(REPO / ".venv" / "bin" / "hls"), *verb.split(), "--help"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, f"hls {verb} --help: {done.stderr}"
    return done.stdout


def _hls_options(command: str) -> Dict[str, List[str]]:
    """``{verb: [--options]}`` of an ``.venv/bin/hls`` command line; a command with verbs of
    its own (``hls param describe``) has its options in either parser's help."""
    words = _words(command)
    if not words or not words[0].endswith("bin/hls"):
        return {}
    verbs = [words[1]]
    if words[1] in ("topic", "param", "lifecycle"):
        verbs += [f"{words[1]} {word}" for word in words[2:] if word.isalpha()][:1]
    return {" | ".join(verbs): [word.split("=")[0] for word in words[2:] if word.startswith("--")]}


def test_every_block_says_how_it_is_checked():
    blocks = page_blocks()
    assert len(blocks) >= 15
    unmarked = [str(block) for block in blocks if block.kind not in KINDS]
    assert not unmarked, f"a block without a known marker ({', '.join(KINDS)}): {unmarked}"


def test_the_pages_with_a_runner_of_their_own_are_run_by_it():
    for page, runner in PAGE_RUNNERS.items():
        assert (DOCS / page).is_file() and f'"docs" / "{page}"' in runner.read_text(), runner


def test_every_hls_option_on_the_pages_is_one_the_verb_takes():
    unknown = []
    for block in page_blocks():
        for command in block.commands:
            for verb, options in _hls_options(command).items():
                helps = " ".join(_help(one) for one in verb.split(" | "))
                unknown += [
                    f"{block}: hls {verb} {option}"
                    for option in options
                    if not re.search(rf"(?<![\w-]){re.escape(option)}(?![\w-])", helps)
                ]
    assert not unknown, unknown


def test_a_block_like_the_readme_tour_is_the_tour_block():
    tour = [
        " ".join(Block("README.md", 0, "", text).commands)
        for text in tour_blocks((REPO / "README.md").read_text())
    ]
    for block in _of_kind("same-as-readme"):
        assert " ".join(block.commands) in tour, block


def test_the_long_runs_read_files_that_load():
    from hls_bringup.sweep import base_parameters_for
    from hls_commission.settings import load_commission_file
    from hls_tools.sweep.friction_box import load_box
    from hls_tools.sweep.spec import load_spec
    from hls_tools.tune.spec import load_tune_spec

    checked = 0
    for block in _of_kind("long"):
        for command in block.commands:
            words = _words(command)
            verb = words[1]
            files = [REPO / word for word in words if word.endswith(".yaml") and (REPO / word).exists()]
            box = [REPO / words[i + 1] for i, word in enumerate(words) if word == "--friction-box"]
            for path in box:
                load_box(path)
                checked += 1
            for path in set(files) - set(box):
                if verb == "sweep":
                    load_spec(path)
                elif verb == "tune":
                    load_tune_spec(path, base_parameters_for)
                elif verb == "commission":
                    load_commission_file(path)
                else:
                    continue
                checked += 1
    assert checked >= 6


def test_the_terminal_recipes_name_what_exists():
    for block in _of_kind("terminals"):
        for command in block.commands:
            words = _words(command)
            if "=" in words[0] and not words[0].startswith("-"):
                name, value = words[0].split("=", 1)
                assert (REPO / value).is_file(), f"{block}: {value}"
                continue
            assert (REPO / words[0]).is_file(), f"{block}: {words[0]}"
            if "--params-file" in words:
                assert words[words.index("--params-file") + 1].startswith("$"), block


def _console_scripts(package: str) -> List[str]:
    setup = (REPO / "src" / package / "setup.py").read_text()
    return re.findall(r'"(\w+) = ', setup)


def test_the_ros2_recipes_name_executables_and_launch_files_that_exist():
    checked = 0
    for block in _of_kind("needs-ros2", "run-realtime"):
        for command in block.commands:
            words = _words(command)
            if words[:2] == ["ros2", "run"]:
                assert words[3] in _console_scripts(words[2]), f"{block}: {command}"
                checked += 1
            elif words[:2] == ["ros2", "launch"]:
                assert (REPO / "src" / words[2] / "launch" / words[3]).is_file(), f"{block}: {command}"
                checked += 1
    assert checked >= 10


def test_the_make_targets_exist():
    for block in _of_kind("make"):
        for command in block.commands:
            target = _words(command)[1]
            done = subprocess.run(
                ["make", "-n", target], cwd=REPO, capture_output=True, text=True, timeout=60
            )
            assert done.returncode == 0, f"{block}: make -n {target}: {done.stderr}"


def _run(block: Block, tmp_path: Path) -> None:
    for name in (".venv", "src", "docs", "examples"):
        (tmp_path / name).symlink_to(REPO / name)
    started = time.monotonic()
    done = subprocess.run(
        ["bash", "-c", "set -e\n" + _STOP_JOBS + block.text],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, f"{block}:\n{block.text}\n{done.stdout}\n{done.stderr}"
    print(f"{block}: {time.monotonic() - started:.1f} s")


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("block", _of_kind("run"), ids=str)
def test_the_block_runs(block, tmp_path):
    _run(block, tmp_path)


@pytest.mark.ros
@pytest.mark.serial
@pytest.mark.parametrize("block", _of_kind("run-realtime"), ids=str)
def test_the_real_time_block_runs(block, tmp_path):
    _run(block, tmp_path)
