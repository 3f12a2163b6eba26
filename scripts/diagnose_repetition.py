"""Why does window w + 1 repeat window w? Perturb one input of a window at a time and measure.

For every window after the first of the given songs (the dance generated as ``generate`` does,
with the seed-alone take: no song key),
the window's inputs are kept (seed motion, audio features, beat slots, BPS beat poses, noise)
and RPS is rerun with **one** of them replaced by that of another window of another song. The
change in the window's new frames, over the random-pair distance of the generated dances,
says how much each input sets the pose (``danceanyway.metrics.choreography``). A second table
does the same for BPS's beat poses. Distances between each window's output and the next
window's, at the same position in the window, measure the loop itself.

Usage::

    .venv/bin/python scripts/diagnose_repetition.py --dwm ../shared/datasets/dance-with-melody \\
        [--model danceanyway/assets/demo.pt] [--split val]
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from danceanyway.audio import clip_beats  # noqa: E402
from danceanyway.data.dwm import DwmDataset  # noqa: E402
from danceanyway.metrics.choreography import pose_distance, random_pair_distance  # noqa: E402
from danceanyway.models.model import beat_poses  # noqa: E402
from danceanyway.clock import StageClock  # noqa: E402
from danceanyway.model_file import load_model  # noqa: E402
from danceanyway.dancer import Dancer  # noqa: E402
from danceanyway.pipeline import dance_windows, song_features  # noqa: E402
from danceanyway.windows import seed_phase  # noqa: E402
from danceanyway.skeleton import bones_to_joints  # noqa: E402


def rel_joints(bones: np.ndarray) -> np.ndarray:
    return bones_to_joints(np.asarray(bones, dtype=np.float64), np.zeros(bones.shape[:-2] + (3,)))


def window_inputs(loaded, song, bones: np.ndarray, *, seed: int) -> list[dict[str, torch.Tensor]]:
    """The tensors each window of a generated dance was given (seed = the dance's own frames)."""
    ccfg = loaded.clip_config
    T, S = ccfg.clip_frames, ccfg.seed_frames
    out = []
    for a in (int(x) for x in song.starts[1:]):
        slots = clip_beats(song.beats, start=a, clip=ccfg)
        frames = np.asarray(slots["beat_frames"], dtype=np.int64)
        seed_mask = np.asarray(slots["seed_beat_mask"], dtype=bool)
        seed_beats = np.zeros((len(frames), 23, 3))
        seed_beats[seed_mask] = bones[a:a + S][frames[seed_mask]]
        out.append({
            "mfcc": torch.as_tensor(np.asarray(song.feats.mfcc[a:a + T], dtype=np.float32))[None],
            "chroma": torch.as_tensor(np.asarray(song.feats.chroma[a:a + T], dtype=np.float32))[None],
            "beat_frames": torch.as_tensor(frames)[None],
            "beat_mask": torch.as_tensor(np.asarray(slots["beat_mask"], dtype=bool))[None],
            "seed_beat_mask": torch.as_tensor(seed_mask)[None],
            "seed_bones": torch.as_tensor(bones[a:a + S], dtype=torch.float32)[None],
            "seed_beat_bones": torch.as_tensor(seed_beats, dtype=torch.float32)[None],
            "frame_offset": torch.tensor([song.first + a + seed_phase(seed, period=loaded.model.cfg.position_period)]),
        })
    return out


@torch.no_grad()
def run_window(model, x: dict[str, torch.Tensor], *, noise_seed: int, beats=None):
    if beats is None:
        beats, mask = beat_poses(model.bps, mfcc=x["mfcc"], chroma=x["chroma"], beat_frames=x["beat_frames"],
                                 beat_mask=x["beat_mask"], seed_beat_mask=x["seed_beat_mask"],
                                 beat_bones=x["seed_beat_bones"])
    else:
        mask = x["beat_mask"]
    gen = torch.Generator().manual_seed(noise_seed)
    out, _ = model.rps(mfcc=x["mfcc"], chroma=x["chroma"], beat_frames=x["beat_frames"], beat_mask=mask,
                       seed_bones=x["seed_bones"], beat_bones=beats, generator=gen,
                       frame_offset=x["frame_offset"])
    return out[0].numpy(), beats


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dwm", required=True)
    parser.add_argument("--model", default=None, help="model file (default: the bundled one)")
    parser.add_argument("--split", default="val", choices=("val", "test"))
    parser.add_argument("--seconds", type=float, default=30.0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    dataset = DwmDataset(args.dwm)
    loaded = load_model(args.model, device="cpu").networks_for(None)  # the networks of a dance without --genre
    model = loaded.model
    S = loaded.clip_config.seed_frames
    windows: list[dict[str, torch.Tensor]] = []
    owner: list[int] = []
    dances = []
    for k, seq in enumerate(dataset.sequences(args.split)):
        start = dataset.music_start(seq)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            song = song_features(dataset.music_path(seq), loaded, start=start, end=start + args.seconds,
                                 clock=StageClock())
            seed_src = Dancer(model=loaded).take(seed=k).first_seconds(None)
            bones = dance_windows(loaded, song, seed_src, seed=k, key=None, progress=False, clock=StageClock())
        dances.append(rel_joints(bones[:song.n]))
        ws = window_inputs(loaded, song, bones, seed=k)
        windows += ws
        owner += [k] * len(ws)
    scale = random_pair_distance(*dances)
    rng = np.random.default_rng(0)
    base = [run_window(model, x, noise_seed=i) for i, x in enumerate(windows)]

    def other(i: int) -> int:
        choices = [j for j in range(len(windows)) if owner[j] != owner[i]]
        return int(rng.choice(choices))

    def change(outs: list[np.ndarray]) -> float:
        d = [pose_distance(rel_joints(o[S:]), rel_joints(b[0][S:])).mean() for o, b in zip(outs, base)]
        return float(np.mean(d) / scale)

    swaps = {
        "noise (another draw)": [run_window(model, x, noise_seed=10_000 + i)[0] for i, x in enumerate(windows)],
        "seed motion (another window's)": [],
        "audio (another song's)": [],
        "BPS beat poses (another window's)": [],
        "beat times (another window's, with its beat poses)": [],
    }
    bps_change = {"seed beat poses": [], "audio": []}
    swapped_seeds: list[dict[str, torch.Tensor]] = []
    for i, x in enumerate(windows):
        j = other(i)
        y = windows[j]
        seed = dict(x, seed_bones=y["seed_bones"])
        swapped_seeds.append(seed)
        swaps["seed motion (another window's)"].append(run_window(model, seed, noise_seed=i)[0])
        audio = dict(x, mfcc=y["mfcc"], chroma=y["chroma"])
        out, beats_a = run_window(model, audio, noise_seed=i)
        swaps["audio (another song's)"].append(out)
        swaps["BPS beat poses (another window's)"].append(
            run_window(model, dict(x, beat_mask=x["beat_mask"] & y["beat_mask"]), noise_seed=i, beats=base[j][1])[0])
        timing = dict(x, beat_frames=y["beat_frames"], beat_mask=y["beat_mask"], seed_beat_mask=y["seed_beat_mask"])
        swaps["beat times (another window's, with its beat poses)"].append(
            run_window(model, timing, noise_seed=i, beats=base[j][1])[0])
        real = x["beat_mask"][0] & ~x["seed_beat_mask"][0]
        if real.any():
            bps_change["audio"].append(float(pose_distance(rel_joints(beats_a[0][real].numpy()),
                                                           rel_joints(base[i][1][0][real].numpy())).mean()))
            y_seed = dict(x, seed_beat_bones=y["seed_beat_bones"])
            _, beats_s = run_window(model, y_seed, noise_seed=i)
            bps_change["seed beat poses"].append(float(pose_distance(rel_joints(beats_s[0][real].numpy()),
                                                                     rel_joints(base[i][1][0][real].numpy())).mean()))
    print(f"{len(windows)} windows of {len(dances)} songs ({args.split} split); random-pair distance "
          f"{scale * 100:.1f} cm\n")
    print("| RPS input replaced | change of the new frames / random-pair |\n|---|---:|")
    for name, outs in swaps.items():
        print(f"| {name} | {change(outs):.2f} |")
    print("\n| BPS input replaced | change of the beat poses / random-pair |\n|---|---:|")
    for name, d in bps_change.items():
        print(f"| {name} | {np.mean(d) / scale:.2f} |")
    # Does RPS even pass its seed through? Its output at the seed frames, seed swapped, against
    # how far apart the two seeds are.
    moved = [pose_distance(rel_joints(o[:S]), rel_joints(b[0][:S])).mean()
             for o, b in zip(swaps["seed motion (another window's)"], base)]
    apart = [pose_distance(rel_joints(windows[i]["seed_bones"][0].numpy()),
                           rel_joints(seed["seed_bones"][0].numpy())).mean()
             for i, seed in enumerate(swapped_seeds)]
    print(f"\nseed swapped: the output's seed frames move {np.mean(moved) * 100:.1f} cm; the two seeds "
          f"are {np.mean(apart) * 100:.1f} cm apart")
    # The loop: window w's new frames against window w + 1's, same position in the window.
    same = [pose_distance(rel_joints(base[i][0][S:]), rel_joints(base[i + 1][0][S:])).mean()
            for i in range(len(windows) - 1) if owner[i] == owner[i + 1]]
    print(f"\nwindow w against w + 1 at the same position: {np.mean(same) / scale:.2f} of random-pair")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
