"""Style and layer contracts, checked by the test suite itself (so CI fails on them):

* ``ruff check`` is clean;
* imports point one way: cli -> mission -> {skills, perception} -> bt -> {planning, control, transport, llm}
  -> {scene, geometry}; the simulator (``sim``, ``namo_bt.sim``) shares only transport, scene, geometry and the
  robot model with the rest. Every import counts, also those inside functions and ``importlib`` strings.
"""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: source folders and the package each one is installed as (pyproject's package-dir)
FOLDERS = {"namo_bt": "namo_bt", "skills": "namo_bt.skills", "perception": "namo_bt.perception",
           "sim": "namo_bt.sim", "trees": "namo_bt.trees"}
PACKAGES = ("namo_bt",)
DYNAMIC = re.compile(r"^namo_bt(\.\w+)+$")      # a module path in a string (importlib, provider lists)

#: layer of each module prefix (longest prefix wins); a module may import only its own layer or lower ones
LAYERS: dict[str, int] = {
    "namo_bt.cli": 6,
    "namo_bt.mission": 5, "namo_bt.backend_session": 5, "namo_bt.dry_run": 5, "namo_bt.run_pictures": 5,
    "namo_bt.nodes": 5, "namo_bt.view": 5, "namo_bt.groot2": 5, "namo_bt.mission_report": 5,
    "namo_bt.mission_hooks": 5, "namo_bt.mission_input": 5, "namo_bt.config": 5,
    "namo_bt.skills": 4, "namo_bt.perception": 4, "namo_bt.world_source": 4,
    "namo_bt.bt": 3,
    "namo_bt.planning": 2, "namo_bt.control": 2, "namo_bt.transport": 2, "namo_bt.llm": 2,
    "namo_bt.report": 2, "namo_bt.pushers": 2, "namo_bt.contact": 2, "namo_bt.segments": 2,
    "namo_bt.robot_model": 1, "namo_bt.scene": 1, "namo_bt.scenes": 1, "namo_bt.geometry": 1, "namo_bt.errors": 1, "namo_bt": 1,
    "namo_bt.trees": 1,
}
#: the simulator is a separate program: it may use only these of the executive
SIM = ("namo_bt.sim",)
SIM_MAY_USE = ("namo_bt.transport", "namo_bt.scene", "namo_bt.scenes", "namo_bt.geometry", "namo_bt.errors",
               "namo_bt.robot_model", "namo_bt.pushers", "namo_bt.contact", "namo_bt.control", "namo_bt",
               "namo_bt.sim")


#: edges that are not imports: (module, string) -> why
NOT_IMPORTS = {("namo_bt.transport.spawn", "namo_bt.cli.main"): "runs `python -m namo_bt.cli.main sim` as a "
                                                                "separate process",
               ("namo_bt.view.attach", "namo_bt.cli.main"): "runs `python -m namo_bt.cli.main view` as a "
                                                            "separate process"}


def _match(module: str, table) -> str | None:
    best = None
    for prefix in table:
        if module == prefix or module.startswith(prefix + "."):
            if best is None or len(prefix) > len(best):
                best = prefix
    return best


def module_name(path: Path) -> str:
    """The installed module name of a source file (``skills/push.py`` -> ``namo_bt.skills.push``)."""
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    head = FOLDERS[parts[0]].split(".")
    return ".".join(head + parts[1:])


def imports_of(path: Path) -> list[tuple[str, int]]:
    """(imported module, line) for every import in the file, relative ones resolved, and importlib strings."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    me = module_name(path) if path.is_relative_to(ROOT) else path.stem
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            out += [(f"{base}.{a.name}" if a.name != "*" else base, node.lineno) for a in node.names]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and DYNAMIC.match(node.value):
            out.append((node.value, node.lineno))
    return out


def violations() -> list[str]:
    found = []
    for folder in FOLDERS:
        for path in sorted((ROOT / folder).rglob("*.py")):
            me = module_name(path)
            in_sim = _match(me, SIM) is not None
            my_layer = LAYERS.get(_match(me, LAYERS) or "", 0)
            for target, line in imports_of(path):
                if _match(target, PACKAGES) is None or (me, target) in NOT_IMPORTS:
                    continue                                   # third-party, standard library, or no import
                where = f"{path.relative_to(ROOT)}:{line}: {me} imports {target}"
                if in_sim:
                    if _match(target, SIM_MAY_USE) is None:
                        found.append(f"{where} (the simulator may use only {', '.join(SIM_MAY_USE)})")
                    continue
                if _match(target, SIM) is not None and not me.startswith("namo_bt.cli"):
                    found.append(f"{where} (only the command line starts the simulator)")
                    continue
                their = LAYERS.get(_match(target, LAYERS) or "", 0)
                if their > my_layer:
                    found.append(f"{where} (layer {my_layer} imports layer {their}, which is above it)")
    return found


def test_imports_point_down_the_layers():
    found = violations()
    assert found == [], "\n".join(found)


def test_the_checker_sees_function_level_and_importlib_imports(tmp_path: Path):
    src = tmp_path / "m.py"
    src.write_text("import importlib\n\ndef f():\n    from namo_bt.cli import plan\n"
                   "    importlib.import_module('namo_bt.skills.robot')\n")
    assert sorted(t for t, _ in imports_of(src)) == ["importlib", "namo_bt.cli.plan", "namo_bt.skills.robot"]


def test_ruff_is_clean():
    ruff = shutil.which("ruff") or str(Path(sys.executable).parent / "ruff")
    done = subprocess.run([ruff, "check", "."], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
