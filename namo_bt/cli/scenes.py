"""`namo-bt scenes [FILE ...]`: list the built-in scenes, validate scene files, or print one as a template."""

from __future__ import annotations

import argparse
import sys

from namo_bt.errors import UserError
from namo_bt.scene import builtin_scene_names, load_scene, resolve_scene_path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="*", help="scene files or built-in names to validate (default: list the "
                                                 "built-in scenes)")
    parser.add_argument("--show", metavar="NAME", help="print the YAML of a built-in scene (or a scene file), "
                                                      "to copy as the start of your own")


def run(args: argparse.Namespace) -> int:
    if args.show:
        if args.files:
            raise UserError("--show prints one scene; give no other files")
        load_scene(args.show)                      # a clear error for an unknown name or a bad file
        sys.stdout.write(resolve_scene_path(args.show).read_text(encoding="utf-8"))
        return 0
    targets = args.files or builtin_scene_names()
    bad = 0
    for target in targets:
        try:
            scene = load_scene(target)
        except UserError as exc:
            bad += 1
            print(f"{target}: INVALID: {exc}", file=sys.stderr)
            continue
        print(f"{scene.name:32s} {len(scene.fixed):3d} fixed {len(scene.movable):3d} movable  {scene.description}")
    if bad:
        print(f"namo-bt scenes: {bad} of {len(targets)} scene(s) invalid", file=sys.stderr)
        return 2
    return 0
