"""One configuration (issue 17): `--config FILE` on plan/run/sim, strict validation, the effective
configuration in plan JSON and report.json, and the example file that cannot drift from the code."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from mission_helpers import TINY

from namo_bt.cli.main import main
from namo_bt.config import DEFAULTS, EXAMPLE_FILE, ConfigError, example_yaml, load_config, parse_config
from namo_bt.planning.stages import planning_context
from namo_bt.scene import load_scene


def write(tmp_path: Path, data: dict, name: str = "tunables.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


# -- the example file ---------------------------------------------------------------------------------

def test_the_example_file_is_generated_from_the_code():
    assert EXAMPLE_FILE.read_text(encoding="utf-8") == example_yaml(), \
        "namo_bt/config_default.yaml is stale: python -m namo_bt.config > namo_bt/config_default.yaml"


def test_the_example_file_holds_every_default_and_nothing_else():
    loaded = load_config(EXAMPLE_FILE)
    assert loaded.effective() == DEFAULTS.effective()
    assert yaml.safe_load(EXAMPLE_FILE.read_text(encoding="utf-8")) == DEFAULTS.effective()


# -- validation ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("data, match", [
    ({"relocation": {"candidate_spacin": 0.3}}, r"f\.yaml: relocation\.candidate_spacin: unknown key \(allowed: "
                                                 r"candidate_spacing, "),
    ({"search": {"medium": {}}}, r"search\.medium: unknown key \(allowed at search: coarse, fine\)"),
    ({"push_execution": {"mode_params": {"d_z": 1}}}, r"push_execution\.mode_params\.d_z: unknown key"),
    ({"push_search": {"pusher": "body"}}, r"push_search\.pusher: unknown key here: it is set by --pusher"),
    ({"push_execution": {"standoff": 0.4}}, r"push_execution\.standoff: .* set by push_search\.standoff"),
    ({"navigation": {"max_reference_paths": 2.5}}, r"navigation\.max_reference_paths: expected an integer, "
                                                    r"got float 2\.5"),
    ({"planner": {"safety_margin": True}}, r"planner\.safety_margin: expected a number, got true"),
    ({"relocation": {"level_limits": [1, "a"]}}, r"relocation\.level_limits\[1\]: expected a number"),
    ({"push_execution": {"mode_params": {"lambda_p": [1.0]}}}, r"lambda_p: expected a list of 2 values, got 1"),
    ({"push_execution": {"planner": "rrt"}}, r"push_execution\.planner: expected one of hybrid-astar, ompl"),
    ({"search": [1]}, r"search: expected a mapping of coarse, fine, got a list"),
    ({"relocation": {"candidate_spacing": 0}}, r"relocation\.candidate_spacing: must be above zero, got 0"),
    ({"search": {"fine": {"shot_every": 0}}}, r"search\.fine\.shot_every: must be above zero"),
    ({"planner": {"safety_margin": -0.1}}, r"planner\.safety_margin: must not be negative, got -0\.1"),
    ({"relocation": {"level_limits": [2.0, -1.0]}}, r"relocation\.level_limits\[1\]: must be above zero"),
    ({"push_execution": {"max_switches": -1}}, r"push_execution\.max_switches: must not be negative"),
    ([1, 2], r"the top level: expected a mapping of planner, relocation, "),
])
def test_a_bad_key_or_value_names_the_file_and_the_dotted_key(data, match):
    with pytest.raises(ConfigError, match=match):
        parse_config(data, "f.yaml")


def test_signed_keys_take_negative_values_and_the_defaults_pass_their_own_checks():
    """A key whose default is negative (a depth in front of a face, a yaw offset) is signed."""
    values = parse_config({"push_execution": {"contact_depth": -0.02, "standoff_steps": [0.0, -0.3]},
                           "relocation": {"yaw_offsets_deg": [0.0, -30.0]}}, "f.yaml")
    assert values["push_execution"]["contact_depth"] == -0.02
    assert parse_config(yaml.safe_load(example_yaml()), "default")      # every default is in range


def test_values_merge_over_the_defaults_and_shared_tolerances_come_from_the_push_search(tmp_path: Path):
    cfg = load_config(write(tmp_path, {"push_search": {"standoff": 0.35, "pos_tol": 0.06},
                                       "search": {"fine": {"lattice": 0.04}},
                                       "push_execution": {"mode_params": {"d_s": 0.4}}}))
    push = cfg.push_config(contact="body", async_planning=False)
    assert (push.contact, push.async_planning, push.standoff, push.accept_position_tolerance) == \
        ("body", False, 0.35, 0.06)
    assert push.mode_params.d_s == 0.4 and push.mode_params.eps_s == DEFAULTS.push_config().mode_params.eps_s
    assert cfg.relocation.push.standoff == 0.35            # the relocation plans with the same push search
    eff = cfg.effective()
    assert eff["search"]["fine"]["lattice"] == 0.04 and eff["search"]["coarse"] == DEFAULTS.effective()["search"]["coarse"]
    # the search passes reach every navigation query of a planning context (no module global changes)
    ctx = planning_context(load_scene(TINY), settings=cfg.planning)
    assert [p.lattice for p in ctx.nav.search] == [0.1, 0.04]
    assert [p.lattice for p in planning_context(load_scene(TINY)).nav.search] == [0.1, 0.05]
    assert [p.lattice for p in push.search] == [0.1, 0.04]   # ... and the skills' (Navigate, repositioning)


def test_the_planner_namespace_overrides_only_the_keys_it_sets(tmp_path: Path):
    scene = load_scene(TINY)
    cfg = load_config(write(tmp_path, {"planner": {"beta": 2.0}}))
    assert cfg.scene(scene).planner.beta == 2.0
    assert cfg.scene(scene).planner.safety_margin == scene.planner.safety_margin
    assert load_config(None).scene(scene) is scene


# -- the commands -------------------------------------------------------------------------------------

def test_plan_config_changes_the_plan_and_is_in_its_json(tmp_path: Path):
    cfg = write(tmp_path, {"planner": {"w_man": 2.0, "safety_margin": 0.12}, "relocation": {"candidate_spacing": 0.3}})
    out = tmp_path / "plan.json"
    assert main(["plan", str(TINY), "-q", "--no-dependency-expansion", "--json", str(out), "--config", str(cfg)]) == 0
    data = json.loads(out.read_text())
    assert data["config_file"] == str(cfg)
    assert data["config"]["planner"]["w_man"] == 2.0 and data["config"]["planner"]["safety_margin"] == 0.12
    assert data["config"]["relocation"]["candidate_spacing"] == 0.3
    assert data["config"]["push_search"] == DEFAULTS.effective()["push_search"]
    hyp = data["hypotheses"][data["selected"]]
    assert hyp["J_total"] == pytest.approx(hyp["J_nav"] + 2.0 * hyp["J_man"], abs=2e-3)   # w_man = 2 was used


def test_plan_without_relocation_evaluations_finds_no_namo_plan(tmp_path: Path, capsys):
    cfg = write(tmp_path, {"relocation": {"max_evaluations": 0}})
    assert main(["plan", str(TINY), "-q", "--no-dependency-expansion", "--config", str(cfg)]) == 1
    assert "no feasible" in capsys.readouterr().out.lower()


@pytest.mark.parametrize("command", ["plan", "run", "sim"])
def test_an_unknown_key_is_exit_2_naming_it(tmp_path: Path, capsys, command: str):
    cfg = write(tmp_path, {"navigation": {"time_limt": 5}})
    extra = ["--dry-run", "--out", str(tmp_path / "run")] if command == "run" else []
    assert main([command, str(TINY), "--config", str(cfg), *extra]) == 2
    err = capsys.readouterr().err
    assert f"namo-bt {command}: error: {cfg}: navigation.time_limt: unknown key" in err
    assert not (tmp_path / "run").exists()


def test_a_missing_config_file_is_exit_2(tmp_path: Path, capsys):
    assert main(["plan", str(TINY), "--config", str(tmp_path / "nope.yaml")]) == 2
    assert "nope.yaml: cannot read the configuration file" in capsys.readouterr().err


def test_run_report_holds_the_effective_configuration(tmp_path: Path):
    cfg = write(tmp_path, {"planner": {"safety_margin": 0.12}, "push_execution": {"push_speed": 0.3}})
    out = tmp_path / "run"
    assert main(["run", str(TINY), "--dry-run", "--out", str(out), "-q", "--no-pictures", "--config", str(cfg)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["settings"]["config_file"] == str(cfg)
    assert report["config"]["planner"]["safety_margin"] == 0.12
    assert report["config"]["push_execution"]["push_speed"] == 0.3
    assert report["config"]["relocation"] == DEFAULTS.effective()["relocation"]
    assert set(report["config"]) == set(DEFAULTS.effective())


def test_the_navigation_skills_settings_come_from_the_configuration(tmp_path: Path):
    cfg = load_config(write(tmp_path, {"navigate": {"progress_time": 12.0}, "path_following": {"max_speed": 0.3}}))
    skills = cfg.push_config()
    assert skills.navigate.progress_time == 12.0 and skills.follow.max_speed == 0.3
    assert cfg.effective()["navigate"]["progress_time"] == 12.0
    assert "follow" not in cfg.effective()["push_execution"]          # one place for each value
    with pytest.raises(ConfigError, match=r"path_following\.position_tolerance: unknown key here: it is set by "
                                          r"each caller"):
        parse_config({"path_following": {"position_tolerance": 0.2}}, "f.yaml")


@pytest.mark.parametrize("kind", ["config", "rules", "robot"])
def test_every_user_yaml_file_reports_a_syntax_error_with_its_line(tmp_path: Path, kind: str):
    """The configuration, the substitution rules and the ROS 2 robot file share one reader."""
    from namo_bt.bt.substitution import SubstitutionError, load_rules
    from namo_bt.transport.ros2.robot_file import RobotFileError, load_robot_file

    bad = tmp_path / "bad.yaml"
    bad.write_text("a: 1\nb: [1, 2\n", encoding="utf-8")
    load, error = {"config": (load_config, ConfigError), "rules": (load_rules, SubstitutionError),
                   "robot": (load_robot_file, RobotFileError)}[kind]
    with pytest.raises(error, match=r"bad\.yaml: not valid YAML \(.*line 3, column 1\)"):
        load(bad)
    with pytest.raises(error, match=r"missing\.yaml: cannot read the .*file \(No such file"):
        load(tmp_path / "missing.yaml")
