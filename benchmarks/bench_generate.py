"""End-to-end speed of ``generate``: music file -> npz + bvh, at the paper preset.

The weights are random (initialised, not trained): inference cost does not depend on the
weight values, so the timings are those of a trained model. Songs are synthesised
(danceanyway.data.synth_music, 120 BPM drums, bass and chords).

Prints, for the machine it runs on:
1. the stage breakdown for a 3-minute song (model load, audio load, features, BPS, RPS,
   trajectory, upsample, export) and the network real-time factor (seconds of dance per
   second of BPS + RPS + trajectory compute);
2. scaling from 10 s to 10 min (end-to-end and network time per song second);
3. peak resident memory of a 10-minute song, measured in a fresh process.

Usage: ``python benchmarks/bench_generate.py [--quick] [--threads N] [--device cpu]``
(``--quick``: 3 min -> 30 s and scaling up to 1 min, for a smoke run);
``--memory 10 30 60``: only the peak memory (and time) of songs of those minutes, each in a
fresh process, as one table.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import cpu_name  # benchmarks/_machine.py


def make_model(path: Path) -> Path:
    import numpy as np
    import torch

    from danceanyway.checkpoint import save_checkpoint
    from danceanyway.config import AudioConfig, ClipConfig, ModelConfig
    from danceanyway.models import DanceAnyWayModel
    from danceanyway.seeds import idle_seed

    torch.manual_seed(0)
    model = DanceAnyWayModel(ModelConfig.preset("paper"))
    seed = idle_seed(seed_frames=ClipConfig().seed_frames)
    payload = model.model_payload(
        audio_config=AudioConfig(), clip_config=ClipConfig(), stages=("bps", "rps", "traj"),
        seed_bank={"bones": torch.tensor(np.stack([seed.bones] * 4)),
                   "root": torch.tensor(np.stack([seed.root] * 4))})
    return save_checkpoint(path, payload)


def song_and_warmup(prefix: str, seconds: float) -> tuple[Path, Path]:
    """A synthesised song of ``seconds`` and a 10 s warm-up song, in a new temporary folder."""
    import tempfile

    work = Path(tempfile.mkdtemp(prefix=prefix))
    return make_song(work / "song.wav", seconds), make_song(work / "warmup.wav", 10.0)


def song_arguments(description: str, *, repeats: int):
    """The ``--seconds`` (default 180) and ``--repeats`` options of the song benchmarks, parsed."""
    import argparse

    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--seconds", type=float, default=180.0)
    parser.add_argument("--repeats", type=int, default=repeats)
    return parser.parse_args()


def make_song(path: Path, seconds: float) -> Path:
    import numpy as np
    import soundfile as sf

    from danceanyway.data.synth_music import synthesize_song

    song = synthesize_song(bpm=120.0, seconds=seconds, rng=np.random.default_rng(0))
    sf.write(path, song.waveform, song.sample_rate)
    return path


def run_once(song: Path, model_path: Path, out_dir: Path, *, device: str) -> dict[str, float]:
    from danceanyway.model_file import load_model
    from danceanyway.dancer import generate

    t0 = time.perf_counter()
    loaded = load_model(model_path, device=device)
    t_load = time.perf_counter() - t0
    dance = generate(song, model=loaded, fps=30, seed=0)
    t1 = time.perf_counter()
    dance.save(out_dir / f"{song.stem}.npz", overwrite=True)
    dance.save(out_dir / f"{song.stem}.bvh", overwrite=True)
    t_export = time.perf_counter() - t1
    row = {"seconds": dance.duration, **dance.timings, "export": t_export}
    row["load"] = t_load + dance.timings.get("load", 0.0)
    row["total"] = t_load + sum(dance.timings.values()) + t_export
    row["network"] = row["networks"] + row["trajectory"]
    return row


def peak_rss_mib() -> float:
    """This process's peak resident memory. Linux: VmHWM, which starts afresh at exec (ru_maxrss
    keeps the parent's peak from before the fork, so a child would report the parent's songs)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    scale = 1 if sys.platform == "darwin" else 1024  # ru_maxrss: KiB on Linux, bytes on macOS
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale / 2**20


def peak_memory_child(song: Path, model_path: Path, out_dir: Path, device: str, threads: int) -> None:
    import torch

    torch.set_num_threads(threads)
    row = run_once(song, model_path, out_dir, device=device)
    row["peak_rss_mib"] = peak_rss_mib()
    print(json.dumps(row))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--threads", type=int, default=1,
                        help="torch intra-op threads (default 1, what `danceanyway generate` uses on CPU)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--memory", type=float, nargs="+", metavar="MINUTES",
                        help="only the peak RSS of songs of these lengths, each in a fresh process")
    parser.add_argument("--_child", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()

    import torch

    if args._child:
        peak_memory_child(*(Path(p) for p in args._child), device=args.device, threads=args.threads)
        return
    torch.set_num_threads(args.threads)
    work = Path(tempfile.mkdtemp(prefix="bench_generate_"))
    model_path = make_model(work / "paper.pt")
    if args.memory:
        memory_table(args, work, model_path)
        return
    main_len = 30.0 if args.quick else 180.0
    lengths = [10.0, 30.0, 60.0] if args.quick else [10.0, 60.0, 180.0, 600.0]

    print(f"machine: {cpu_name()}, {os.cpu_count()} CPUs, "
          f"torch {torch.__version__}, {args.threads} threads, device {args.device}")
    print("weights: random initialisation at the paper preset (inference cost is weight-independent)")
    run_once(make_song(work / "warmup.wav", 10.0), model_path, work, device=args.device)  # JIT/caches

    row = run_once(make_song(work / "main.wav", main_len), model_path, work, device=args.device)
    print(f"\n{main_len / 60:g}-minute song -> npz + bvh (30 fps)")
    print(f"{'stage':<14}{'seconds':>10}")
    for key in ("load", "audio", "features", "networks", "trajectory", "windows", "upsample", "export", "total"):
        print(f"{key:<14}{row.get(key, 0.0):>10.3f}")
    print(f"network real-time factor: {row['seconds'] / row['network']:.0f}x "
          f"({row['seconds']:.0f} s of dance / {row['network']:.2f} s of BPS+RPS+trajectory)")

    print(f"\n{'song':>8}{'total s':>10}{'network s':>11}{'total/song s':>14}{'net RTF':>9}")
    for seconds in lengths:
        r = row if seconds == main_len else run_once(make_song(work / f"s{int(seconds)}.wav", seconds),
                                                     model_path, work, device=args.device)
        print(f"{seconds:>7.0f}s{r['total']:>10.2f}{r['network']:>11.2f}{r['total'] / seconds:>14.4f}"
              f"{seconds / r['network']:>8.0f}x")

    peak = peak_in_child(work / f"s{int(lengths[-1])}.wav", model_path, work, args)
    print(f"\npeak RSS, {lengths[-1] / 60:g}-minute song in a fresh process: {peak['peak_rss_mib']:.0f} MiB "
          f"(end to end {peak['total']:.1f} s, including cold start)")


def peak_in_child(song: Path, model_path: Path, work: Path, args: argparse.Namespace) -> dict[str, float]:
    child = subprocess.run(
        [sys.executable, __file__, "--device", args.device, "--threads", str(args.threads),
         "--_child", str(song), str(model_path), str(work)],
        check=True, capture_output=True, text=True,
    )
    return json.loads(child.stdout.strip().splitlines()[-1])


def memory_table(args: argparse.Namespace, work: Path, model_path: Path) -> None:
    import torch

    print(f"machine: {cpu_name()}, {os.cpu_count()} CPUs, torch {torch.__version__}, {args.threads} threads")
    print("\n| song | peak RSS (fresh process) | end to end | features |\n|---:|---:|---:|---:|")
    for minutes in args.memory:
        song = make_song(work / f"m{minutes:g}.wav", minutes * 60)
        row = peak_in_child(song, model_path, work, args)
        print(f"| {minutes:g} min | {row['peak_rss_mib'] / 1024:.2f} GiB | {row['total']:.1f} s | {row['features']:.1f} s |")
        song.unlink()


if __name__ == "__main__":
    main()
