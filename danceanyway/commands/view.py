"""``danceanyway view DANCE [MORE ...] [--music SONG] [-o page.html]``: dances in the browser.

Writes one self-contained HTML page (three.js, the dances and the music embedded; it opens from
``file://`` with no network) showing every dance side by side, in lock step with the music.
Any motion the package reads can be shown: this package's npz, AIST++ / EDGE / Bailando pkl,
BVH, a Dance-with-Melody folder.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from ..errors import printable
from ..motion import describe_sources, read_motion
from ..viewer import FIGURES, dance_for_viewer, write_page


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dances", nargs="+", metavar="DANCE", help=f"motions to show: {describe_sources()}")
    parser.add_argument("--music", default=None, metavar="SONG",
                        help="the music to play (default: the first dance's song, from its start)")
    parser.add_argument("--no-music", action="store_true",
                        help="embed no music (a page to mail may otherwise carry the song a dance names)")
    parser.add_argument("--start", type=float, default=None, metavar="SEC",
                        help="with --music: the song time of the dances' first frame (default 0)")
    parser.add_argument("-o", "--out", default=None, metavar="PAGE",
                        help="the page to write (default: <first dance>.html beside the first dance)")
    parser.add_argument("--title", default=None, help="page title (default: the page's name)")
    parser.add_argument("--figure", choices=FIGURES, default="sticks",
                        help="draw joints and bones (sticks), or the package's skinned mannequin as the .glb "
                             "export plays it (a .glb dance is shown as it is)")
    parser.add_argument("--fps", type=float, default=None,
                        help="frame rate of files that do not state their own (EDGE, Bailando pkl)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing page")
    parser.add_argument("--quiet", action="store_true",
                        help="print only errors, and which song of this machine the page embeds")


def run(args: argparse.Namespace) -> int:
    motions = [read_motion(p, fps=args.fps) for p in args.dances]
    shown = [dance_for_viewer(m) for m in motions]
    if args.figure == "mannequin":
        from ..motion.formats.glb import figure_glb
        shown = [dataclasses.replace(d, figure=figure_glb(m)) for d, m in zip(shown, motions)]
    if args.no_music:
        shown = [dataclasses.replace(d, music=None) for d in shown]
    out = Path(args.out) if args.out else Path(args.dances[0]).resolve().parent / f"{shown[0].label}.html"
    write_page(out, shown, title=args.title, music=None if args.no_music else args.music,
               music_start=args.start if args.music is not None else None, figure=args.figure,
               overwrite=args.overwrite)
    if args.music is None and shown[0].music is not None:
        # The page is meant to be mailed: say which file of this machine went into it.
        print(printable(f"danceanyway view: note: {out} embeds {shown[0].music}, the song {args.dances[0]} "
                        f"names (--music SONG for another, --no-music for none)"), file=sys.stderr)
    if not args.quiet:
        print(f"{out} ({len(shown)} dance{'s' if len(shown) > 1 else ''}; open it in a browser)")
    return 0
