"""Every bad scene input makes `namo-bt plan` exit with code 2 and one clear line naming the file and the
entry, never a traceback (run through the real CLI entry point)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from namo_bt.cli.main import main

VALID = """\
name: ok
bounds: [0, 0, 10, 6]
robot:
  footprint: [0.9, 0.6]
  start: [1.0, 3.0, 0]
  goal: [9.0, 3.0, 0]
fixed:
  - {id: pillar, center: [5.0, 1.0], size: [0.5, 0.5], yaw: 0}
movable:
  - {id: o1, center: [5.0, 4.5], size: [0.8, 0.6, 0.5], yaw: 0}
"""

# (case id, text replacement applied to VALID, words the message must contain)
CASES = [
    ("unknown_top_key", ("name: ok\n", "name: ok\ncolour: red\n"), ["unknown key", "colour"]),
    ("unknown_movable_key", ("0.6, 0.5], yaw: 0}", "0.6, 0.5], yaw: 0, weight: 3}"), ["movable[0] 'o1'", "weight"]),
    ("wrong_type", ("size: [0.8, 0.6, 0.5]", "size: big"), ["movable[0] 'o1'.size", "expected a list"]),
    ("wrong_number_type", ("start: [1.0, 3.0, 0]", "start: [1.0, three, 0]"), ["robot.start[1]", "number"]),
    ("missing_field", ("  goal: [9.0, 3.0, 0]\n", ""), ["robot", "missing required field 'goal'"]),
    ("missing_center", ("{id: o1, center: [5.0, 4.5], ", "{id: o1, "), ["movable[0] 'o1'", "center"]),
    ("duplicate_id", ("{id: o1,", "{id: pillar,"), ["duplicate id 'pillar'"]),
    ("overlapping_obstacles", ("center: [5.0, 4.5]", "center: [5.1, 1.2]"), ["'o1'", "overlaps", "pillar"]),
    ("start_in_collision", ("start: [1.0, 3.0, 0]", "start: [5.0, 1.2, 0]"), ["robot.start", "pillar"]),
    ("goal_in_collision", ("goal: [9.0, 3.0, 0]", "goal: [5.0, 1.2, 0]"), ["robot.goal", "pillar", "cm deep"]),
    ("goal_out_of_bounds", ("goal: [9.0, 3.0, 0]", "goal: [12.0, 3.0, 0]"), ["robot.goal", "outside the bounds"]),
    ("box_out_of_bounds", ("center: [5.0, 4.5]", "center: [9.8, 4.5]"), ["'o1'", "outside the bounds"]),
    ("zero_size", ("size: [0.8, 0.6, 0.5]", "size: [0.8, 0.0, 0.5]"), ["size[1]", "must be positive"]),
    ("negative_footprint", ("footprint: [0.9, 0.6]", "footprint: [-0.9, 0.6]"), ["robot.footprint[0]", "positive"]),
    ("bad_bounds", ("bounds: [0, 0, 10, 6]", "bounds: [10, 0, 0, 6]"), ["bounds", "xmax > xmin"]),
    ("invalid_yaml", ("name: ok\n", "name: [ok\n"), ["invalid YAML", "line"]),
]


def run_cli(path, capsys) -> tuple[int, str]:
    rc = main(["plan", str(path), "--quiet"])
    captured = capsys.readouterr()
    return rc, captured.err


@pytest.mark.parametrize("case, edit, words", CASES, ids=[c[0] for c in CASES])
def test_bad_scene_gives_exit_2_and_one_line(tmp_path, capsys, case, edit, words):
    old, new = edit
    assert old in VALID, f"test case {case} does not apply"
    path = tmp_path / f"{case}.yaml"
    path.write_text(VALID.replace(old, new, 1))
    rc, err = run_cli(path, capsys)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(path) in lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert "Traceback" not in err


def test_valid_scene_is_accepted(tmp_path, capsys):
    path = tmp_path / "ok.yaml"
    path.write_text(VALID)
    rc, err = run_cli(path, capsys)
    assert rc == 0, err


def test_missing_file(tmp_path, capsys):
    path = tmp_path / "nope.yaml"
    rc, err = run_cli(path, capsys)
    assert rc == 2 and str(path) in err and "cannot read" in err and len(err.strip().splitlines()) == 1


def test_unreadable_file_bytes(tmp_path, capsys):
    path = tmp_path / "binary.yaml"
    path.write_bytes(b"\xff\xfe\x00name: x\x00\x81")
    rc, err = run_cli(path, capsys)
    assert rc == 2 and str(path) in err and len(err.strip().splitlines()) == 1


def test_unknown_builtin_name(capsys):
    rc, err = run_cli("paper-scene-99", capsys)
    assert rc == 2 and "paper-scene-99" in err and "built-in" in err


def test_empty_file(tmp_path, capsys):
    path = tmp_path / "empty.yaml"
    path.write_text("")
    rc, err = run_cli(path, capsys)
    assert rc == 2 and "empty" in err


def test_console_script_prints_no_traceback(tmp_path):
    path = tmp_path / "dup.yaml"
    path.write_text(VALID.replace("{id: o1,", "{id: pillar,"))
    proc = subprocess.run([sys.executable, "-m", "namo_bt.cli.main", "plan", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"namo-bt plan: error: {path}: movable[0] 'pillar': duplicate id 'pillar' (also used by fixed[0] 'pillar')"]
