"""Write one model file from two: the genre networks, and the networks that dance without --genre.

The bundled model's last step (``scripts/train_demo.sh``): ``generate`` without ``--genre``
dances the second file's networks, with one the first file's; the seed bank and configs are the
first file's, and weights equal in both (the shared BPS) are stored once. The attached networks'
"no genre" vector becomes the mean of the genres that the first file's seed bank records as
danced to their own song (the bundled model's four ballroom genres)
(``danceanyway.model_file.attach_no_genre_networks``, docs/design/genres.md).

Usage::

    .venv/bin/python scripts/attach_no_genre.py GENRES.pt NO_GENRE.pt OUT.pt
"""

from __future__ import annotations

import argparse
import sys

from danceanyway.errors import DanceAnyWayError
from danceanyway.model_file import attach_no_genre_networks, load_model, own_music_genres


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("genres", help="model file of the genre networks (its seed bank is kept)")
    parser.add_argument("no_genre", help="model file of the networks that dance without --genre")
    parser.add_argument("out", help="the model file to write")
    args = parser.parse_args()
    try:
        path = attach_no_genre_networks(args.genres, args.no_genre, args.out)
    except DanceAnyWayError as exc:
        print(f"attach_no_genre: {exc}", file=sys.stderr)
        return 1
    joined = load_model(path, device="cpu")
    genres = own_music_genres(joined.seed_bank)
    slot = ("none (they have no genre input)" if joined.no_genre_model.cfg.genres == 0 else
            f"the mean of {', '.join(genres)}" if genres else
            "the learnt one (the seed bank does not record its windows danced to their own song)")
    print(f"{path} ({path.stat().st_size // 1024} KB); the no-genre networks' \"no genre\" vector: {slot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
