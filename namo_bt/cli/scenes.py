"""`namo-bt scenes [FILE ...]`: list the built-in scenes, or validate scene files."""

from __future__ import annotations

import argparse

from namo_bt.scene import builtin_scene_names, load_scene


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="*", help="scene files or built-in names to validate (default: list built-ins)")


def run(args: argparse.Namespace) -> int:
    targets = args.files or builtin_scene_names()
    for target in targets:
        scene = load_scene(target)
        print(f"{scene.name:32s} {len(scene.fixed):3d} fixed {len(scene.movable):3d} movable  {scene.description}")
    return 0
