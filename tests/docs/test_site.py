"""The docs site: it builds with ``--strict``, its links resolve, its generated pages say
what the code says, and its pages render in headless Chromium without console errors.

The screenshots are kept in ``runs/docs/screenshots/`` (``HLS_DOCS_ARTEFACTS`` names
another folder) for a person to look at.
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import subprocess
import sys
import threading
from html.parser import HTMLParser
from pathlib import Path
from typing import Dict, List, Set, Tuple
from urllib.parse import unquote, urlsplit

import pytest

from docsgen.benchmarks import render_benchmarks
from docsgen.messages import interface_files, render_messages
from docsgen.reference import format_range
from hls_common.params_file import load_ros_params
from tests.docs.chromium import Chromium

REPO = Path(__file__).resolve().parents[2]
ARTEFACTS = Path(os.environ.get("HLS_DOCS_ARTEFACTS", REPO / "runs" / "docs"))


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The site, built as ``make docs`` builds it (``--strict``: a warning fails)."""
    out = tmp_path_factory.mktemp("site")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, f"mkdocs build --strict failed:\n{done.stdout}\n{done.stderr}"
    return out


class _Links(HTMLParser):
    """The ``href``/``src`` of a page and the ``id`` of its elements."""

    def __init__(self) -> None:
        super().__init__()
        self.links: List[str] = []
        self.ids: Set[str] = set()

    def handle_starttag(self, tag: str, attrs) -> None:
        for name, value in attrs:
            if name == "id" and value:
                self.ids.add(value)
            elif name in ("href", "src") and value:
                self.links.append(value)


def _parse(path: Path) -> _Links:
    parser = _Links()
    parser.feed(path.read_text(encoding="utf-8"))
    return parser


def internal_link_problems(site: Path) -> Tuple[int, List[str]]:
    """``(links checked, problems)``: every relative link of every page, with its anchor."""
    pages: Dict[Path, _Links] = {p: _parse(p) for p in site.rglob("*.html")}
    checked, problems = 0, []
    for page, parsed in pages.items():
        for link in parsed.links:
            parts = urlsplit(link)
            if parts.scheme or parts.netloc or link.startswith(("mailto:", "data:", "javascript:")):
                continue
            checked += 1
            # Root-absolute links (the 404 page's) are relative to the site served at "/".
            base = site if parts.path.startswith("/") else page.parent
            target = (base / unquote(parts.path).lstrip("/")).resolve() if parts.path else page
            if target.is_dir():
                target = target / "index.html"
            where = f"{page.relative_to(site)}: {link}"
            if not target.is_file():
                problems.append(f"{where}: no {target}")
            elif parts.fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else _parse(target).ids
                if unquote(parts.fragment) not in ids:
                    problems.append(f"{where}: no id {parts.fragment!r} in {target.name}")
    return checked, problems


@pytest.mark.ros
@pytest.mark.slow
def test_the_site_builds_strict_and_every_internal_link_resolves(site):
    for page in (
        "index.html",
        "getting-started.html",
        "friction.html",
        "canopen.html",
        "architecture.html",
        "paper.html",
        "reference/nodes.html",
        "reference/messages.html",
        "benchmarks.html",
        "changelog.html",
    ):
        assert (site / page).is_file(), page
    checked, problems = internal_link_problems(site)
    assert checked > 100 and not problems, "\n".join(problems)


def test_the_link_check_catches_a_missing_page_and_a_missing_anchor(tmp_path):
    (tmp_path / "a.html").write_text(
        '<p id="here"><a href="b.html">b</a> <a href="#here">.</a>'
        '<a href="a.html#gone">x</a> <img src="f.png">'
        '<a href="/a.html#here">ok</a> <a href="/c/">c</a>'
        '<a href="https://example.org/x">out</a></p>'
    )
    checked, problems = internal_link_problems(tmp_path)
    assert checked == 6
    assert [p.split(": ")[1] for p in problems] == ["b.html", "a.html#gone", "f.png", "/c/"]


@pytest.mark.ros
@pytest.mark.slow
def test_the_node_reference_lists_every_parameter_of_every_params_file(site):
    text = (site / "reference" / "nodes.html").read_text(encoding="utf-8")
    for config, node in (
        ("src/ballscrew_sim/config/sim_node.yaml", "/ballscrew/ballscrew_sim"),
        ("src/hls_controller/config/controller_node.yaml", "/ballscrew/hls_controller"),
        ("src/hls_controller/config/reference_node.yaml", "/ballscrew/reference_node"),
        ("src/hls_design/config/design_node.yaml", "/ballscrew/design_node"),
        ("src/hls_tools/config/recorder.yaml", "/recorder"),
        ("src/hls_tools/config/foxglove_bridge.yaml", "/foxglove_bridge"),
    ):
        assert f"<code>{node}</code>" in text, node
        for name in load_ros_params(REPO / config, node):
            assert f"<code>{name}</code>" in text, f"{config}: {name} not on the page"
    # Descriptors as the nodes declare them: a range, a read-only flag, a unit from the name.
    assert "table mass M [kg]" in text and format_range([0.0, 1.8e308]) == "[0, ∞]"
    assert "<code>/ballscrew/current_command</code>" in text and "hls_interfaces/msg/CurrentCommand" in text
    assert "read-only" in text and "transient_local" in text


@pytest.mark.ros
@pytest.mark.slow
def test_the_message_reference_has_every_field_of_every_interface(site):
    from rosidl_adapter import parser

    text = (site / "reference" / "messages.html").read_text(encoding="utf-8")
    files = interface_files()
    assert len(files) >= 8
    for path in files:
        if path.suffix == ".action":
            action = parser.parse_action_file("hls_interfaces", str(path))
            fields = [f for part in (action.goal, action.result, action.feedback) for f in part.fields]
        elif path.suffix == ".srv":
            service = parser.parse_service_file("hls_interfaces", str(path))
            fields = [*service.request.fields, *service.response.fields]
        else:
            fields = parser.parse_message_file("hls_interfaces", str(path)).fields
        assert f'id="{path.stem.lower()}"' in text, path.name
        for f in fields:
            assert f"<code>{f.name}</code>" in text, f"{path.name}: {f.name}"


def test_a_message_page_shows_type_unit_and_comment(tmp_path):
    (tmp_path / "msg").mkdir()
    path = tmp_path / "msg" / "Probe.msg"
    path.write_text(
        "# A probe.\n\nuint8 IDLE=0   # nothing yet\n"
        "float64 speed_m_s   # table speed [m/s]\nstring[] labels\n"
    )
    page = render_messages([path])
    assert "### Probe" in page and "A probe." in page
    assert "| `speed_m_s` | `float64` | m/s | table speed |" in page
    assert "| `IDLE` | `uint8` | `0` | nothing yet |" in page and "| `labels` | `string[]` |" in page


def test_the_benchmarks_page_names_host_date_and_each_figure_against_its_floor(tmp_path):
    report = {
        "quick": True,
        "benchmarks": ["lockstep"],
        "load_after": {"lockstep": "load 1.0"},
        "failed": {},
        "elapsed_s": 12.5,
        "date": "2030-01-02T03:04:05+00:00",
        "host": {
            "name": "rig-7",
            "cpu": "Some CPU",
            "cpu_count": 2,
            "platform": "Linux-6",
            "python": "3.11.7",
        },
        "figures": [
            {
                "benchmark": "lockstep",
                "name": "steps/s composed",
                "value": 2500.0,
                "unit": "steps/s",
                "target": ">= 0.5",
                "met": True,
                "baseline": "",
                "ratio": float("nan"),
                "extra": {"fraction_of_floor": 0.625, "floor_steps_per_s": 4000.0},
            }
        ],
    }
    path = tmp_path / "bench.json"
    path.write_text(json.dumps(report))
    page = render_benchmarks(path)
    assert "rig-7, Some CPU, 2 CPUs, Linux-6, 3.11.7" in page
    assert "2030-01-02T03:04:05+00:00" in page
    assert "**0.625** of floor" in page and "ping-pong floor: 4,000 steps/s" in page
    assert "1 of 1 goals met." in page
    missing = render_benchmarks(tmp_path / "none.json")
    assert "No benchmark run in this checkout" in missing and "|" not in missing


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:
        pass


@pytest.fixture(scope="module")
def served(site):
    """The site over HTTP on 127.0.0.1 (the search index's worker is refused on file://)."""
    server = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(_QuietHandler, directory=str(site))
    )
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


@pytest.mark.ros
@pytest.mark.slow
def test_the_home_page_and_a_page_with_figures_render_without_console_errors(served, tmp_path):
    shots = ARTEFACTS / "screenshots"
    with Chromium(tmp_path / "profile") as browser:
        home = browser.load(f"{served}/index.html", shots / "home.png")
        friction = browser.load(f"{served}/friction.html", shots / "friction.png", scroll_to="img")
        missing = browser.load(f"{served}/no-such-page.html", tmp_path / "missing.png")
    assert home.title.startswith("H∞ loop-shaping") and not home.errors, home.errors
    assert friction.images >= 2 and not friction.broken_images, friction.broken_images
    assert not friction.errors, friction.errors
    # The check sees an error when there is one: a page the server does not have.
    assert missing.errors, "a 404 should show as a console error"
    for shot in ("home.png", "friction.png"):
        data = (shots / shot).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, shot
