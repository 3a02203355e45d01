"""The suite's one params-file loader: rcl's section rules, ROS value rules, names checked."""

from __future__ import annotations

from pathlib import Path

import pytest

from hls_common.errors import ParameterError, ParameterFileError
from hls_common.params_file import (
    check_known,
    dump_params_file,
    load_node_params,
    load_ros_params,
    parse_ros_value,
    section_applies,
)


def write(tmp_path: Path, text: str, name: str = "params.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_nested_and_dotted_keys_flatten_and_exponent_floats_parse(tmp_path):
    path = write(
        tmp_path,
        """
design_node:
  ros__parameters:
    plant:
      mass_kg: 0.5
    weight.preset: eq9
    sample_time: 1e-4
    viscous: 5.0e3
    q_sqrt: [4000, 50]
""",
    )
    params = load_ros_params(path, "design_node")
    assert params == {
        "plant.mass_kg": 0.5,
        "weight.preset": "eq9",
        "sample_time": 1e-4,
        "viscous": 5000.0,
        "q_sqrt": [4000, 50],
    }
    # PyYAML's YAML 1.1 rules alone would give the strings '1e-4' and '5.0e3'.
    assert isinstance(params["sample_time"], float) and isinstance(params["viscous"], float)


@pytest.mark.parametrize(
    "text, value",
    [
        ("1e-4", 1e-4),
        ("5.0e3", 5000.0),
        ("-2E+2", -200.0),
        (".5e1", 5.0),
        ("3", 3),
        ("true", True),
        ("[1, 2.5]", [1, 2.5]),
        ("abc", "abc"),
        ("'1e-4'", "1e-4"),
    ],
)
def test_values_read_as_ros_reads_them(text, value):
    assert parse_ros_value(text) == value
    assert type(parse_ros_value(text)) is type(value)


def test_wildcard_sections_apply_first_and_the_node_section_wins(tmp_path):
    path = write(
        tmp_path,
        """
/**:
  ros__parameters:
    gamma_factor: 1.3
    reduced_order: 3
/design_node:
  ros__parameters:
    gamma_factor: 1.2
other_node:
  ros__parameters:
    gamma_factor: 9.0
""",
    )
    assert load_ros_params(path, "design_node") == {"gamma_factor": 1.2, "reduced_order": 3}


@pytest.mark.parametrize(
    "section, fqn, applies",
    [
        ("ballscrew_sim", "/ballscrew_sim", True),
        ("/ballscrew_sim", "/ballscrew_sim", True),
        ("ballscrew_sim", "/x/ballscrew_sim", False),  # rcl: a bare key is taken from the root
        ("/x/ballscrew_sim", "/x/ballscrew_sim", True),
        ("/x/ballscrew_sim", "/y/ballscrew_sim", False),
        ("/**", "/x/ballscrew_sim", True),
        ("/**/ballscrew_sim", "/x/ballscrew_sim", True),
        ("/**/ballscrew_sim", "/ballscrew_sim", True),
        ("/*/ballscrew_sim", "/x/ballscrew_sim", True),
        ("/*/ballscrew_sim", "/ballscrew_sim", False),
        ("/x/*", "/x/ballscrew_sim", True),
        ("/x/*", "/x/y/ballscrew_sim", False),
        ("/ballscrew_sim*", "/ballscrew_sim2", False),  # no partial matches
    ],
)
def test_sections_match_fully_qualified_names_like_rcl(section, fqn, applies):
    assert section_applies(section, fqn) is applies


def test_namespaces_may_be_nested_keys_and_name_a_node_by_namespace(tmp_path):
    path = write(
        tmp_path,
        """
x:
  ballscrew_sim:
    ros__parameters: {plant: {mass_kg: 0.6}}
/y/ballscrew_sim:
  ros__parameters: {plant: {mass_kg: 0.7}}
""",
    )
    assert load_ros_params(path, "ballscrew_sim", "/x") == {"plant.mass_kg": 0.6}
    assert load_ros_params(path, "/y/ballscrew_sim") == {"plant.mass_kg": 0.7}
    assert load_ros_params(path, "ballscrew_sim", "/z", required=False) == {}
    with pytest.raises(ParameterFileError, match="no section for node '/z/ballscrew_sim'"):
        load_ros_params(path, "ballscrew_sim", "/z")


def test_a_missing_key_names_the_file_and_the_key(tmp_path):
    path = write(tmp_path, "design_node:\n  ros__parameters:\n    gamma_factor: 1.2\n")
    params = load_ros_params(path, "design_node")
    with pytest.raises(ParameterFileError) as info:
        params["plant.mass_kg"]
    assert str(path) in str(info.value) and "plant.mass_kg" in str(info.value)
    assert isinstance(info.value, KeyError) and isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("node: [1, 2\n", "not valid YAML"),
        ("- a\n- b\n", "must be a mapping"),
        ("someone_else:\n  ros__parameters: {a: 1}\n", "no section for node '/node'"),
        ("node:\n  parameters: 1\n", "ros__parameters"),
        ("node:\n  ros__parameters: [1]\n", "must be a mapping"),
        ("node:\n  ros__parameters: {a: 1}\n  extra: 2\n", "beside 'ros__parameters'"),
        ("node:\n  ros__parameters:\n    q_sqrt: [[1, 2], [3, 4]]\n", "nested lists"),
        ("node:\n  ros__parameters:\n    gamma_factor:\n", "no value"),
        ("node:\n  ros__parameters:\n    plant: {}\n", "empty mapping"),
        ("node:\n  ros__parameters:\n    plant:\n      mass_kg: .nan\n", "must be finite"),
        ("node:\n  ros__parameters:\n    q: [1.0, .inf]\n", "non-finite"),
    ],
)
def test_malformed_files_are_refused_naming_the_file_and_key(tmp_path, text, fragment):
    path = write(tmp_path, text)
    with pytest.raises(ParameterFileError) as info:
        load_ros_params(path, "node")
    assert fragment in str(info.value)
    assert str(path) in str(info.value)


def test_a_missing_file_is_a_parameter_file_error(tmp_path):
    with pytest.raises(ParameterFileError, match="cannot read"):
        load_ros_params(tmp_path / "absent.yaml", "node")


def test_unknown_names_are_refused_with_the_closest_known_name():
    with pytest.raises(ParameterError) as info:
        check_known(
            {"plant.mas_kg": 1.0},
            ["plant.mass_kg", "gamma_factor"],
            what="design parameter",
            source="bad.yaml",
        )
    assert info.value.parameter == "bad.yaml:plant.mas_kg"
    assert str(info.value) == (
        "bad.yaml:plant.mas_kg: is not a design parameter (did you mean 'plant.mass_kg'?)"
    )
    check_known({"gamma_factor": 1.2}, ["plant.mass_kg", "gamma_factor"])  # known: no error


def test_node_params_overlay_the_defaults_and_refuse_unknown_names(tmp_path):
    defaults = write(tmp_path, "node:\n  ros__parameters: {a: 1, b: {c: 2.0}}\n", "defaults.yaml")
    mine = write(
        tmp_path, "node:\n  ros__parameters: {b: {c: 3.0}}\nother:\n  ros__parameters: {z: 1}\n", "mine.yaml"
    )
    later = write(tmp_path, "/**:\n  ros__parameters: {a: 5, gain: 7}\n", "later.yaml")
    params = load_node_params(defaults, "node", [mine, later], extra_names=["gain"])
    assert params == {"a": 5, "b.c": 3.0, "gain": 7}
    typo = write(tmp_path, "node:\n  ros__parameters: {b: {cc: 3.0}}\n", "typo.yaml")
    with pytest.raises(ParameterError, match=r"typo.yaml:b.cc: is not a parameter \(did you mean 'b.c'\?\)"):
        load_node_params(defaults, "node", [typo])


def test_dumped_files_read_back_with_the_same_values_and_types(tmp_path):
    values = {
        "sample_time": 1e-4,
        "tiny": 1e-9,
        "big": 5.0e3,
        "n": 3,
        "flag": False,
        "plant.mass_kg": 0.49,
        "q_sqrt": [4000.0, 50.0],
        "name": "case2",
    }
    path = dump_params_file({"design_node": values}, tmp_path / "out" / "p.yaml")
    back = load_ros_params(path, "design_node")
    assert back == values
    assert all(type(back[k]) is type(v) for k, v in values.items())


def test_an_oversized_params_file_is_refused_before_it_is_parsed(tmp_path):
    import subprocess
    import sys
    import time

    from hls_common.params_file import MAX_PARAMS_FILE_BYTES, load_ros_params

    big = tmp_path / "big.yaml"
    rows = "\n".join(f"    p{i}: {float(i)}" for i in range(700_000))
    big.write_text("/**/design_node:\n  ros__parameters:\n" + rows + "\n")
    assert big.stat().st_size > 10 * MAX_PARAMS_FILE_BYTES
    start = time.perf_counter()
    with pytest.raises(
        ParameterFileError,
        match=r"big.yaml: is 1\d\.\d MiB; a parameters file may "
        r"have at most 1 MiB",
    ):
        load_ros_params(big, "design_node")
    assert time.perf_counter() - start < 1.0
    # hls run names it at once (it read the user's files before starting a node), and a
    # node executable given it refuses it before rcl parses it.
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "hls_bringup.cli",
            "run",
            "--case",
            "case2",
            "--scenario",
            "step",
            "--params",
            str(big),
            "--out",
            str(tmp_path / "r"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 1 and "a parameters file may have at most 1 MiB" in run.stderr
    assert "graph not ready" not in run.stderr and not (tmp_path / "r" / "bag").exists()
    node = subprocess.run(
        [str(Path(sys.executable).parent / "design_node"), "--ros-args", "--params-file", str(big)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert node.returncode == 1 and "at most 1 MiB" in node.stderr
