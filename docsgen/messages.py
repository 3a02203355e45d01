"""The message reference: every interface of ``src/hls_interfaces``, parsed by rosidl.

The definitions are read with ``rosidl_adapter.parser`` (the parser the message build itself
uses), so that the page lists exactly the fields, constants, units and comments the
generated code has; each page also shows the file verbatim.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, List

from .nodes import REPO

__all__ = ["INTERFACES", "interface_files", "render_messages"]

#: The message package's sources.
INTERFACES = REPO / "src" / "hls_interfaces"
_KINDS = (("msg", "Messages"), ("srv", "Services"), ("action", "Actions"))


def interface_files(root: Path = INTERFACES) -> List[Path]:
    """Every ``msg/*.msg``, ``srv/*.srv`` and ``action/*.action`` file, sorted."""
    return sorted(p for kind, _title in _KINDS for p in (root / kind).glob(f"*.{kind}"))


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _comment(element) -> str:
    return _cell(" ".join(element.annotations.get("comment", [])))


def _unit(element) -> str:
    unit = element.annotations.get("unit")
    return _cell(unit) if unit else ""


def _table(spec) -> List[str]:
    lines = []
    if spec.constants:
        lines += ["| constant | type | value | meaning |", "|---|---|---|---|"]
        lines += [f"| `{c.name}` | `{c.type}` | `{c.value}` | {_comment(c)} |" for c in spec.constants]
        lines.append("")
    if spec.fields:
        lines += ["| field | type | unit | meaning |", "|---|---|---|---|"]
        lines += [f"| `{f.name}` | `{f.type}` | {_unit(f)} | {_comment(f)} |" for f in spec.fields]
        lines.append("")
    return lines


def _section(path: Path, package: str) -> List[str]:
    from rosidl_adapter import parser

    kind = path.suffix.lstrip(".")
    name = path.stem
    lines = [f"### {name}", "", f"`{package}/{kind}/{name}`", ""]
    if kind == "msg":
        spec = parser.parse_message_file(package, str(path))
        summary = _comment(spec)
        lines += ([summary, ""] if summary else []) + _table(spec)
    elif kind == "srv":
        spec = parser.parse_service_file(package, str(path))
        for part, message in (("Request", spec.request), ("Response", spec.response)):
            lines += [f"**{part}**", ""] + (_table(message) or ["(empty)", ""])
    else:
        spec = parser.parse_action_file(package, str(path))
        for part, message in (("Goal", spec.goal), ("Result", spec.result), ("Feedback", spec.feedback)):
            lines += [f"**{part}**", ""] + (_table(message) or ["(empty)", ""])
    lines += ['??? note "The definition"', "", "    ```text"]
    lines += [f"    {line}".rstrip() for line in path.read_text().splitlines()]
    lines += ["    ```", ""]
    return lines


def render_messages(files: Iterable[Path] = (), package: str = "hls_interfaces") -> str:
    """The Markdown of the message reference page."""
    files = list(files) or interface_files()
    lines = [
        "# Messages",
        "",
        f"Every interface of `{package}` (`src/{package}/`), generated from its definition "
        "files when the site is built: each field's type, the unit its comment gives in "
        "brackets, and its comment. Topics that carry them: [Nodes](nodes.md).",
        "",
    ]
    for kind, title in _KINDS:
        mine = [p for p in files if p.suffix == f".{kind}"]
        if mine:
            lines += [f"## {title}", ""]
            for path in mine:
                lines += _section(path, package)
    return "\n".join(lines) + "\n"
