"""bench.octave_ncfsyn: what it asks Octave, how it reads the answers, and its errors (with a
stand-in ``octave-cli``: Octave itself is installed by ``make bench-deps``, not by
``make test``)."""

from __future__ import annotations

import stat
import sys

import numpy as np
import pytest

from bench.octave_ncfsyn import READY, NcfsynProblem, OctaveError, OctaveSession, octave_matrix, setup_program


def _problem():
    plant = (
        np.array([[0.0, 1.0], [0.0, -2.5]]),
        np.array([[0.0], [3.0]]),
        np.array([[1.0, 0.0], [0.0, 1.0]]),
        np.zeros((2, 1)),
    )
    weight = (np.array([[-1e-3]]), np.array([[1.0]]), np.array([[40.0]]), np.array([[2.0]]))
    return NcfsynProblem(plant, weight, np.diag([1000.0, 12.5]), 1.1)


def test_matrices_are_written_at_full_precision_and_empty_ones_keep_their_shape():
    assert octave_matrix(np.array([[0.1, -2.0], [1e-17, 3.0]])) == "[0.1 -2.0; 1e-17 3.0]"
    assert octave_matrix(np.zeros((0, 2))) == "zeros(0, 2)"
    assert octave_matrix(np.array(2.5)) == "[2.5]"
    value = 1 / 3
    assert float(octave_matrix(np.array([[value]]))[1:-1]) == value


def test_the_setup_defines_each_problem_and_calls_ncfsyn_once_before_it_is_ready():
    lines = setup_program({"case2": _problem()}).splitlines()
    assert lines[0] == "pkg load control"
    assert "P_case2 = ss([0.0 1.0; 0.0 -2.5], [0.0; 3.0], [1.0 0.0; 0.0 1.0], [0.0; 0.0]);" in lines
    assert "Q_case2 = [1000.0 0.0; 0.0 12.5];" in lines and "f_case2 = 1.1;" in lines
    warm = lines.index("K = ncfsyn(P_case2, W_case2, Q_case2, f_case2);")
    assert warm == len(lines) - 2 and READY in lines[-1]


FAKE_OCTAVE = f'''#!{sys.executable}
# A stand-in for octave-cli: answers the statements bench.octave_ncfsyn sends, logs them.
import sys
log = open(sys.argv[0] + ".log", "a")
for line in sys.stdin:
    log.write(line)
    log.flush()
    if "P_broken" in line and "tic" in line:
        print("error: ncfsyn: SB10ID failed")
    elif "printf('version" in line:
        print("version 7.3.0 control 3.4.0")
    elif "{READY}" in line:
        print("{READY}")
    elif "toc(t0)" in line:
        print("ms 5.5")
    elif "printf('norm" in line:
        print("norm 1.75")
    elif line.strip() == "exit":
        break
    sys.stdout.flush()
'''


def _fake_octave(tmp_path, text: str = FAKE_OCTAVE) -> str:
    path = tmp_path / "octave-cli"
    path.write_text(text)
    path.chmod(path.stat().st_mode | stat.S_IEXEC)
    return str(path)


def test_a_session_times_one_call_per_request_and_reads_the_closed_loop_norm(tmp_path):
    octave = _fake_octave(tmp_path)
    with OctaveSession({"eq9": _problem()}, octave=octave, timeout_s=20) as session:
        assert session.version == "7.3.0 control 3.4.0"
        assert [session.time_ms("eq9"), session.time_ms("eq9")] == [5.5, 5.5]
        assert session.closed_loop_norm("eq9") == 1.75
    sent = (tmp_path / "octave-cli.log").read_text().splitlines()
    timed = [line for line in sent if "tic" in line]
    assert len(timed) == 2 and timed[0].startswith(
        "t0 = tic; K = ncfsyn(P_eq9, W_eq9, Q_eq9, f_eq9); printf('ms"
    )
    # The norm comes from the three-output call, never timed.
    assert any(line.startswith("[K, N, gamma] = ncfsyn(P_eq9,") and "tic" not in line for line in sent)
    assert sent[-1] == "exit"


def test_an_octave_error_or_silence_or_exit_is_an_error_that_quotes_octave(tmp_path):
    octave = _fake_octave(tmp_path)
    with OctaveSession({"broken": _problem()}, octave=octave, timeout_s=20) as session:
        with pytest.raises(OctaveError, match="Octave: error: ncfsyn: SB10ID failed"):
            session.time_ms("broken")
    silent = _fake_octave(tmp_path, f"#!{sys.executable}\nimport sys, time\ntime.sleep(30)\n")
    with pytest.raises(OctaveError, match="no answer from octave-cli within 0.5 s"):
        OctaveSession({"eq9": _problem()}, octave=silent, timeout_s=0.5)
    gone = _fake_octave(tmp_path, "#!/bin/sh\necho 'error: package control is not installed' >&2\nexit 1\n")
    with pytest.raises(OctaveError, match="package control is not installed"):
        OctaveSession({"eq9": _problem()}, octave=gone, timeout_s=20)
