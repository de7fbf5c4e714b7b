"""``monolithic-fsi scene show | check | reference``."""
from __future__ import annotations

import sys

from .common import add_scene_arguments, load


def cmd_show(args, petsc_args) -> int:
    from ..scene import scene_to_toml

    sys.stdout.write(scene_to_toml(load(args, petsc_args), comments=not args.bare))
    return 0


def cmd_check(args, petsc_args) -> int:
    scene = load(args, petsc_args)
    print(f"scene '{scene.name}' is valid: {scene.geometry.kind} geometry, {scene.wall.model} wall, "
          f"{scene.flow.model} flow, {scene.geometry.slices} slices, {scene.loading.steps} load steps "
          f"to Pe = {scene.loading.Pe_max:g} Pa")
    return 0


def cmd_reference(args, petsc_args) -> int:
    from ..scene import reference_markdown

    sys.stdout.write(reference_markdown())
    return 0


def register(subparsers) -> None:
    scene = subparsers.add_parser("scene", help="show or check a scene file")
    sub = scene.add_subparsers(dest="scene_command", required=True, metavar="ACTION")
    show = sub.add_parser("show", help="print the resolved scene with every default (TOML)")
    add_scene_arguments(show, output_dir=False)
    show.add_argument("--bare", action="store_true", help="no comments")
    show.set_defaults(func=cmd_show)
    check = sub.add_parser("check", help="validate a scene; exit 2 naming the first bad key")
    add_scene_arguments(check, output_dir=False)
    check.set_defaults(func=cmd_check)
    ref = sub.add_parser("reference", help="print the scene reference (every key) as Markdown")
    ref.set_defaults(func=cmd_reference)
