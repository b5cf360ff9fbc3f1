"""Hostile input (issue 10, cases 4, 5 and 7's YAML): every one a one-line error with exit code 2
before any work starts, or bounded; a sweep stops on Ctrl-C as the two-Ctrl-C rule says.

Each input here gave a traceback, a run that never ended, memory without bound or a record lost
after the mission on the code before; the tests run in-process (parsers, loaders, the sweep
driver with a duck-typed executor) but for one that needs real worker processes to show they
are stopped.
"""

from __future__ import annotations

import pytest

from guidance.argtypes import EXIT_BAD_INPUT
from guidance.config import ConfigError, load_config, read_yaml
from guidance.cue import CueError, Prior
from guidance.experiment.sweep import ExperimentError, load_sweep

pytestmark = pytest.mark.unit

LATIN1 = "scenario:\n  altitude_m: 200\n# caf\xe9\n".encode("latin-1")     # byte 0xe9, line 3
CUE = ("t_s: 0.0\ntargets:\n  - mean: [0, 0, 0, 0]\n"
       "    cov: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]\n")


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# ---- YAML: UTF-8 only, no key given twice, in every file the project loads ------------------

LOADERS = {
    "config": (load_config, ConfigError),
    "sweep": (load_sweep, ExperimentError),
    "cue": (Prior.from_file, CueError),
}


@pytest.mark.parametrize("kind", LOADERS)
def test_a_file_that_is_not_utf8_is_one_line_naming_file_and_line(tmp_path, kind):
    load, error = LOADERS[kind]
    path = tmp_path / f"{kind}.yaml"
    path.write_bytes(LATIN1)
    with pytest.raises(error) as exc:
        load(path)
    assert str(exc.value) == f"{path}: not UTF-8 text (byte 0xe9 on line 3)"


DUPLICATES = {      # kind: (text, the second key's line, the key, the first one's line)
    "config": ("scenario:\n  altitude_m: 200\nmode: paper\nscenario:\n  n_targets: 2\n",
               4, "scenario", 1),
    "sweep": ("base:\n  mode: paper\naxes:\n  planner.lambda2: [0, 1]\n"
              "  planner.lambda2: [5]\n", 5, "planner.lambda2", 4),
    "cue": (CUE + "t_s: 3.0\n", 5, "t_s", 1),
}


@pytest.mark.parametrize("kind", LOADERS)
def test_a_key_given_twice_is_refused_with_its_line(tmp_path, kind):
    """PyYAML keeps the last of two equal keys: a second ``scenario:`` block replaced the first
    (altitude 200 m flown at the default 500 m) without a word."""
    load, error = LOADERS[kind]
    text, line, key, first = DUPLICATES[kind]
    path = tmp_path / f"{kind}.yaml"
    path.write_text(text)
    with pytest.raises(error) as exc:
        load(path)
    assert str(exc.value) == f"{path}: line {line}: key {key!r} given twice (first on line {first})"


def test_nested_duplicates_and_merge_keys(tmp_path):
    path = tmp_path / "nested.yaml"
    path.write_text("scenario:\n  altitude_m: 200\n  n_targets: 1\n  altitude_m: 300\n")
    with pytest.raises(ConfigError, match=r"line 4: key 'altitude_m' given twice \(first on "
                                          r"line 2\)$"):
        read_yaml(path)
    # a merge key's keys may be overridden: that is what ``<<`` is for, not a repeat
    path.write_text("a: &base {x: 1, y: 2}\nb:\n  <<: *base\n  y: 3\n")
    assert read_yaml(path) == {"a": {"x": 1, "y": 2}, "b": {"x": 1, "y": 3}}
    path.write_text("- {x: 1}\n- {x: 1}\n")                  # equal mappings in a list: fine
    assert read_yaml(path) == [{"x": 1}, {"x": 1}]


def test_yaml_commands_refuse_bad_files_with_one_line_and_exit_2(tmp_path, capsys):
    from guidance import daemon_cli
    from guidance.cli import main

    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(LATIN1)
    assert main(["mission", "--config", str(bad)]) == EXIT_BAD_INPUT
    assert _one_line(capsys.readouterr().err) == \
        f"guidance mission: {bad}: not UTF-8 text (byte 0xe9 on line 3)"
    assert main(["experiment", str(bad), "--db", str(tmp_path / "x.sqlite")]) == EXIT_BAD_INPUT
    assert "not UTF-8 text" in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "x.sqlite").exists()
    # the daemon reads its cue before it opens a link or warms the planner up
    assert daemon_cli.main(["--mavlink", "udpin:127.0.0.1:9", "--cue", str(bad),
                            "--quiet"]) == EXIT_BAD_INPUT
    assert _one_line(capsys.readouterr().err) == \
        f"guidance: {bad}: not UTF-8 text (byte 0xe9 on line 3)"
