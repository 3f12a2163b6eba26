"""Two diagnostics of the dance without ``--genre`` on the ballroom songs (issue 16's MD_k gap).

- ``roam``: the no-genre networks of a model file told each ballroom genre (and none) dance the
  test cha-cha and rumba (C_7, R_4) for 30 s with seeds ``0 .. N-1``; the mean distance of the
  pelvis from its start (``metrics.choreography.roam``) of each. The real dancers stay 0.6 and
  0.5 m from their start.
- ``music``: can the music tell the ballroom genre? A multinomial logistic regression (the genre
  classifier's, ``GenreClassifier.fit_features``) on 30 s excerpts of each Dance-with-Melody
  song (up to 6, from the capture's start in the song), with the tempo and the onset envelope's
  autocorrelation at 1, 2, 3, 4, 6, 8 and 12 beats (a 3/4 metre shows at 3 and 6). It is fitted
  on the training songs leaving one song out at a time, and on all of them for the validation
  and test songs; a song's genre is the most frequent over its excerpts.

docs/findings/motion-diversity.md holds what they printed.

Usage::

    .venv/bin/python scripts/diagnose_ballroom_genre.py --dwm ../shared/datasets/dance-with-melody roam
    .venv/bin/python scripts/diagnose_ballroom_genre.py --dwm ../shared/datasets/dance-with-melody music
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from danceanyway.config import AudioConfig  # noqa: E402
from danceanyway.data.dwm import DwmDataset  # noqa: E402
from danceanyway.metrics.genre import GenreClassifier  # noqa: E402

BALLROOM = ("cha-cha", "rumba", "tango", "waltz")
LATIN_TEST = ("DANCE_C_7", "DANCE_R_4")
BEAT_LAGS = (1, 2, 3, 4, 6, 8, 12)
EXCERPT_SECONDS = 30.0
MAX_EXCERPTS = 6


def roam_by_genre(dataset: DwmDataset, model: str | None, seeds: int) -> None:
    import torch

    from danceanyway.metrics.choreography import roam
    from danceanyway.model_file import load_model
    from danceanyway.protocol import dwm_window_dances

    torch.set_num_threads(1)
    no_genre = load_model(model, device="cpu").networks_for(None)  # these networks, whatever the genre
    print(f"{model or 'the bundled model'}: its no-genre networks, seeds 0-{seeds - 1}, mean roam (m); "
          f"the dancers: C_7 0.6, R_4 0.5")
    for genre in (None, *BALLROOM):
        roams = {seq: [] for seq in LATIN_TEST}
        for seed in range(seeds):
            dances = dwm_window_dances(dataset, LATIN_TEST, no_genre, seconds=30.0, seed=seed, genre=genre)
            for seq in LATIN_TEST:
                roams[seq].append(roam(dances[seq]))
        cells = "  ".join(f"{seq[6:]} {np.mean(r):.2f} ({' '.join(f'{x:.1f}' for x in r)})" for seq, r in roams.items())
        print(f"  told {genre or 'no genre':8s} {cells}", flush=True)


def rhythm_features(y: np.ndarray, config: AudioConfig) -> np.ndarray:
    """log2(tempo / 120) and the onset envelope's autocorrelation at :data:`BEAT_LAGS` beats."""
    import librosa

    sr, hop = config.sample_rate, config.beat_hop_length
    envelope = librosa.onset.onset_strength(y=y, sr=sr, hop_length=hop)
    tempo = float(librosa.feature.tempo(onset_envelope=envelope, sr=sr, hop_length=hop)[0])
    period = 60.0 / tempo * sr / hop
    e = envelope - envelope.mean()
    ac = np.fft.irfft(np.abs(np.fft.rfft(e, 2 * len(e))) ** 2)[: len(e)]
    ac /= ac[0]
    width = max(1, int(round(0.1 * period)))
    at = [ac[max(0, int(round(k * period)) - width): int(round(k * period)) + width + 1].max() for k in BEAT_LAGS]
    return np.array([np.log2(tempo / 120.0), *at])


def music_genre(dataset: DwmDataset) -> None:
    from danceanyway.audio import load_audio

    config = AudioConfig()
    rate, n = config.sample_rate, int(EXCERPT_SECONDS * config.sample_rate)
    rows, labels, songs, splits = [], [], [], []
    for split in ("train", "val", "test"):
        for seq in dataset.sequences(split):
            y = load_audio(dataset.music_path(seq), sample_rate=rate)[int(dataset.music_start(seq) * rate):]
            for i in range(0, min(len(y) - n, (MAX_EXCERPTS - 1) * n) + 1, n):
                rows.append(rhythm_features(y[i:i + n], config))
                labels.append(dataset.genre(seq))
                songs.append(seq)
                splits.append(split)
    x, labels, songs, splits = np.asarray(rows), np.asarray(labels), np.asarray(songs), np.asarray(splits)

    def heard(fit_rows: np.ndarray, song: str) -> str:
        classifier = GenreClassifier.fit_features(x[fit_rows], labels[fit_rows].tolist(), l2=0.1)
        picks = np.argmax(classifier.feature_log_probabilities(x[songs == song]), axis=1)
        return Counter(classifier.classes[i] for i in picks).most_common(1)[0][0]

    train = splits == "train"
    loo = {song: heard(train & (songs != song), song) for song in dict.fromkeys(songs[train])}
    truth = {song: labels[songs == song][0] for song in dict.fromkeys(songs)}
    right = sum(loo[s] == truth[s] for s in loo)
    print(f"{len(x)} excerpts of {len(truth)} songs; leaving one training song out: {right} of {len(loo)} right")
    print("  not waltzes: " + ", ".join(f"{s[6:]} -> {loo[s]}" for s in loo if truth[s] != "waltz"))
    print("  waltzes heard as another: " + (", ".join(f"{s[6:]} -> {loo[s]}" for s in loo
                                                        if truth[s] == "waltz" and loo[s] != "waltz") or "none"))
    held = {song: heard(train, song) for song in dict.fromkeys(songs[~train])}
    print("held-out songs (fitted on all training songs): " + ", ".join(f"{s[6:]} -> {g}" for s, g in held.items()))
    first = {song: int(np.argmax(songs == song)) for song in truth}
    print("tempo of each song's first excerpt, BPM: " + ", ".join(
        f"{s[6:]} {120 * 2 ** x[i, 0]:.0f}" for s, i in first.items()))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dwm", required=True, type=Path, help="Dance-with-Melody folder")
    parser.add_argument("--model", default=None, help="model file (default: the bundled one)")
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("what", choices=("roam", "music"))
    args = parser.parse_args()
    dataset = DwmDataset(args.dwm)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        if args.what == "roam":
            roam_by_genre(dataset, args.model, args.seeds)
        else:
            music_genre(dataset)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
