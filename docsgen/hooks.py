"""MkDocs hooks (``hooks:`` in ``mkdocs.yml``): the generated pages join the site's files.

They are added in memory when the build starts (``on_files``), never written into ``docs/``,
so that a page cannot go stale in the tree. ``HLS_BENCH_JSON`` names another ``bench.json``
for the benchmarks page.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

_REPO = Path(__file__).resolve().parent.parent
if str(_REPO) not in sys.path:  # the hook is loaded by path; its package sits at the root
    sys.path.insert(0, str(_REPO))

from mkdocs.structure.files import File, Files  # noqa: E402

from docsgen.benchmarks import render_benchmarks  # noqa: E402
from docsgen.messages import render_messages  # noqa: E402
from docsgen.nodes import introspect  # noqa: E402
from docsgen.reference import render_nodes  # noqa: E402


def _changelog() -> str:
    return (_REPO / "CHANGELOG.md").read_text()


def on_files(files: Files, config) -> Files:
    bench = os.environ.get("HLS_BENCH_JSON")
    pages = {
        "reference/nodes.md": render_nodes(introspect()),
        "reference/messages.md": render_messages(),
        "benchmarks.md": render_benchmarks(Path(bench) if bench else None),
        "changelog.md": _changelog(),
    }
    for uri, content in pages.items():
        files.append(File.generated(config, uri, content=content))
    return files
