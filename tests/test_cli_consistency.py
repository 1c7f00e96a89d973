"""The command line as users meet it: --version, exclusive options, choices named on errors, scenes checked
one by one, a scene printed as a template, and `namo-bt sim` exiting 130 / 143 on signals."""

from __future__ import annotations

import signal

import pytest
from mission_helpers import TINY, namo_bt

from namo_bt import __version__
from namo_bt.cli.main import main
from namo_bt.scene import parse_scene
from namo_bt.transport.client import BackendClient
from namo_bt.transport.spawn import free_port


def test_version(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out.strip() == f"namo-bt {__version__}"


def test_verbose_and_quiet_exclude_each_other(capsys):
    with pytest.raises(SystemExit) as done:
        main(["run", str(TINY), "--verbose", "--quiet"])
    assert done.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_unknown_choices_name_the_valid_ones(capsys):
    with pytest.raises(SystemExit) as done:
        main(["run", str(TINY), "--planner", "rrt"])
    assert done.value.code == 2 and "choose from 'hybrid-astar', 'ompl'" in capsys.readouterr().err
    assert main(["run", str(TINY), "--hypothesis", "best", "--dry-run"]) == 2
    assert "--hypothesis 'best': expected a label of the plan table" in capsys.readouterr().err


def test_scenes_checks_every_file_and_reports_each(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nbounds: [0, 0, 1]\n")
    assert main(["scenes", str(TINY), str(bad), "paper-scene-1"]) == 2
    captured = capsys.readouterr()
    assert "mission-tiny" in captured.out and "paper-scene-1" in captured.out
    assert f"{bad}: INVALID:" in captured.err and "1 of 3 scene(s) invalid" in captured.err


def test_scenes_show_prints_a_template_that_loads(capsys):
    assert main(["scenes", "--show", "paper-scene-1"]) == 0
    text = capsys.readouterr().out
    assert parse_scene(text).name == "paper-scene-1"
    assert main(["scenes", "--show", "no-such-scene"]) == 2


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_sim_exits_with_the_signal_code(sig, code):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = namo_bt("sim", str(TINY), "--listen", endpoint, "--quiet")
    try:
        with BackendClient.connect(endpoint) as client:
            assert client.wait_for_backend(60)
            proc.send_signal(sig)
            _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == code, err
    assert f"stopped ({signal.Signals(sig).name})" in err
