"""The README's two commands are the project's contract: CI must run exactly the second one."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _readme_commands() -> list[str]:
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    commands, inside = [], False
    for line in lines:
        if line.startswith("```"):
            inside = not inside
            continue
        if inside:
            commands.append(line.strip())
        if len(commands) == 2 and not inside:
            break
    return commands


def test_readme_starts_with_two_commands():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert text.splitlines()[0].startswith("# ")
    commands = _readme_commands()
    assert len(commands) == 2
    assert "pip install" in commands[0] and "namo-bt" in commands[0]
    assert "pytest" in commands[1]


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert _readme_commands()[1] in ci.splitlines()


def test_every_figure_the_readme_names_exists_and_hero_captions_are_generated():
    import sys

    sys.path.insert(0, str(ROOT / "tools"))
    import make_figures

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(make_figures.readme_images(text)) >= 5
    assert make_figures.missing_images(text) == []
    names = {m.group("name") for m in make_figures.CAPTION.finditer(text)}
    assert {"paper-scene-1-run", "paper-scene-1-plan"} <= names
    report = {"success": True, "status": "SUCCESS", "reason": "", "sim_time_s": 12.34, "replans": 1,
              "contact_switches": 2, "settings": {"backend": "spawned, lock-step"},
              "hypothesis": {"label": "NAMO", "feasible": True, "J_nav": 1, "J_man": 2, "J_total": 3},
              "obstacles": {"o1": {"target": [1.0, 2.0, 0.0], "moved_m": 0.5}}}
    new = make_figures.write_captions(text, make_figures.captions(report))
    assert "12.3 s of simulated time with 1 replan(s) and 2 contact switch(es); o1 0.50 m to (1.00, 2.00)" in new
