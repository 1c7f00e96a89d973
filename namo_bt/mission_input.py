"""Checks of a mission's input before anything starts: options, the scene's pushers, the output directory.

Every problem is a :class:`~namo_bt.errors.UserError` (exit code 2) that names the option and what to do.
"""

from __future__ import annotations

import datetime
import re
import shutil
from pathlib import Path
from typing import Any

from namo_bt.errors import UserError
from namo_bt.pushers import PUSHERS, scene_pusher
from namo_bt.scene import Scene
from namo_bt.world_source import PERCEPTION_MODES

CONTROLLERS = ("analytic", "learned")
PLANNERS = ("hybrid-astar", "ompl")
HYPOTHESIS_LABEL = re.compile(r"^(navigation-only|NAMO|NAMO-[A-Z]|NAMO-\d+)$")


def check_options(c: Any) -> None:
    """Options a user can fix before anything starts (UserError, exit 2)."""
    if c.controller not in CONTROLLERS:
        raise UserError(f"--controller {c.controller!r}: expected one of {', '.join(CONTROLLERS)}")
    if c.perception not in PERCEPTION_MODES:
        raise UserError(f"--perception {c.perception!r}: expected one of {', '.join(PERCEPTION_MODES)}")
    if c.pusher not in PUSHERS:
        raise UserError(f"--pusher {c.pusher!r}: expected one of {', '.join(PUSHERS)}")
    if c.plan_pusher is not None and c.plan_pusher not in PUSHERS:
        raise UserError(f"--plan-pusher {c.plan_pusher!r}: expected one of {', '.join(PUSHERS)}")
    if c.planner not in PLANNERS:
        raise UserError(f"--planner {c.planner!r}: expected one of {', '.join(PLANNERS)}")
    if c.connect and c.physics != "default":
        raise UserError(f"--physics {c.physics} applies to a started simulator; the backend at {c.connect} "
                        f"runs its own settings (start it with `namo-bt sim SCENE --physics {c.physics}`)")
    if c.timeout_s is not None and c.timeout_s <= 0:
        raise UserError(f"--timeout {c.timeout_s:g}: must be positive")
    if c.hypothesis is not None and not HYPOTHESIS_LABEL.match(c.hypothesis):
        raise UserError(f"--hypothesis {c.hypothesis!r}: expected a label of the plan table: navigation-only, "
                        f"NAMO or NAMO-A, NAMO-B, ... (see `namo-bt plan SCENE`)")
    if c.sim_timeout_s is not None and c.sim_timeout_s <= 0:
        raise UserError(f"--sim-timeout {c.sim_timeout_s:g}: must be positive")
    if c.controller == "learned":
        try:
            from namo_bt.control.factory import make_controller

            make_controller("learned")
        except (OSError, ValueError, RuntimeError) as exc:
            raise UserError(f"--controller learned: cannot load the policy ({exc})") from None



def check_pushers(c: Any, scene: Scene) -> None:
    """Refuse an arm pusher (executed or planned for) when the scene's robot cannot carry the arm."""
    scene_pusher(c.pusher, scene, "--pusher")
    if c.plan_pusher is not None:
        scene_pusher(c.plan_pusher, scene, "--plan-pusher")



def prepare_output(c: Any, scene: Scene) -> Path:
    """The run directory: new or empty (cleared with ``force``), created; the report's directory exists."""
    out_dir = Path(c.out_dir) if c.out_dir is not None else default_out_dir(scene.name)
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {out_dir}: exists and is not a directory")
    if out_dir.is_dir() and any(out_dir.iterdir()):
        if not c.force:
            raise UserError(f"--out {out_dir}: the directory is not empty (an earlier run?); "
                            f"give another directory, or --force to clear it")
        clear_directory(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {out_dir}: cannot create the directory ({exc.strerror})") from None
    if c.report_path is not None and not Path(c.report_path).resolve().parent.is_dir():
        raise UserError(f"--report {c.report_path}: directory {Path(c.report_path).resolve().parent} does not exist")

    return out_dir


def clear_directory(path: Path) -> None:
    """Remove everything inside ``path`` (``--force``), keeping the directory itself."""
    for entry in path.iterdir():
        try:
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
        except OSError as exc:
            raise UserError(f"--force: cannot remove {entry} ({exc.strerror})") from None


def default_out_dir(scene_name: str) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{scene_name}-{stamp}"


