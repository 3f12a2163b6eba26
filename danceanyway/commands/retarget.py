"""``danceanyway retarget DANCE --onto CHARACTER.glb -o OUT.glb``: your own character, dancing.

The character is a rigged glTF binary (``.glb``) or a VRM avatar (``.vrm``) with a skinned mesh.
Its bones are found by their names (Mixamo ``mixamorig:Hips``, VRM humanoid, SMPL, Rigify
``thigh.L``), or by ``--bone-map``; its rest pose (T or A) and proportions are its own. The
output keeps the character's meshes, materials and skins and adds the dance as an animation.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..motion import describe_sources
from ..config import OUTPUT_FPS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dance", metavar="DANCE", help=f"the dance: {describe_sources()}")
    parser.add_argument("--onto", required=True, metavar="CHARACTER",
                        help="the character: a rigged .glb or .vrm with a skinned mesh")
    parser.add_argument("-o", "--out", required=True, metavar="OUT", help="the dancing character (.glb or .vrm)")
    parser.add_argument("--bone-map", default=None, metavar="FILE",
                        help='JSON {SMPL joint or VRM bone: the character\'s bone name}, e.g. {"pelvis": "Root_M"}, '
                             "for rigs whose names no scheme knows")
    parser.add_argument("--fps", type=int, choices=OUTPUT_FPS, default=30,
                        help="the animation's key rate (default: 30)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    parser.add_argument("--quiet", action="store_true", help="print only errors")


def run(args: argparse.Namespace) -> int:
    from ..dance import retarget

    out = retarget(args.dance, onto=args.onto, out=args.out, bone_map=args.bone_map, fps=args.fps,
                   overwrite=args.overwrite)
    if not args.quiet:
        print(f"{out}: {Path(args.onto).name} dancing {Path(args.dance).name} "
              f"({out.stat().st_size / 2**20:.1f} MB; animation 'danceanyway')")
    return 0
