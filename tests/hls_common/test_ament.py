"""The one lookup of an installed package's files (ament index, then the source tree)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hls_common.ament import PackageNotFound, package_config, package_prefix

REPO = Path(__file__).resolve().parents[2]


def _install(prefix: Path, package: str, config: str = "") -> Path:
    marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / package
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text("")
    share = prefix / "share" / package / "config"
    share.mkdir(parents=True, exist_ok=True)
    if config:
        (share / config).write_text("x:\n  ros__parameters: {}\n")
    return share


def test_an_installed_share_directory_is_preferred(tmp_path, monkeypatch):
    share = _install(tmp_path / "install", "hls_design", "design_node.yaml")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "install"))
    assert package_prefix("hls_design") == tmp_path / "install"
    assert package_config("hls_design", "design_node.yaml") == share / "design_node.yaml"


def test_without_the_file_installed_the_source_tree_serves(tmp_path, monkeypatch):
    _install(tmp_path / "install", "hls_design")  # index entry, no config file
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "install"))
    found = package_config("hls_design", "design_node.yaml")
    assert found.samefile(REPO / "src" / "hls_design" / "config" / "design_node.yaml")


def test_an_unknown_package_or_file_is_named(tmp_path):
    with pytest.raises(PackageNotFound, match="'no_such_package'"):
        package_prefix("no_such_package")
    with pytest.raises(PackageNotFound, match="config/absent.yaml of package 'hls_design'"):
        package_config("hls_design", "absent.yaml")


def test_looking_up_a_config_file_does_not_import_the_package():
    import subprocess
    import sys

    code = (
        "import sys; from hls_common.ament import package_config; "
        "package_config('hls_design', 'design_node.yaml'); "
        "print('hls_design' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
