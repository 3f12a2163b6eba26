"""Parameters, forward FLOPs and forward time per 7 s clip of every network (paper preset).

    python benchmarks/bench_models.py [--preset paper] [--repeats 5] [--threads N]

Prints a markdown table and the machine it ran on. The trajectory row is the autoregressive
``generate`` (inference path); the RPS generator row uses fixed noise. Time per clip is the
median wall time of one forward divided by the batch size.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

from _machine import cpu_name  # benchmarks/_machine.py


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=None, help="torch intra-op threads")
    args = parser.parse_args()

    import torch

    from danceanyway.config import ModelConfig
    from danceanyway.models import NETWORKS, example_inputs, forward_flops, model_summary
    from danceanyway.models.model import build_networks, network_call

    if args.threads:
        torch.set_num_threads(args.threads)
    cfg = ModelConfig.preset(args.preset)
    params = model_summary(cfg)
    flops = forward_flops(cfg, batch=1)
    nets = {k: v.eval() for k, v in build_networks(cfg).items()}
    times: dict[tuple[str, int], float] = {}
    for batch in (1, 8):
        x = example_inputs(cfg, batch=batch, generator=torch.Generator().manual_seed(0))
        for name in NETWORKS:
            with torch.inference_mode():
                network_call(name, nets[name], x, seed_frames=cfg.seed_frames)  # warm-up
                runs = []
                for _ in range(args.repeats):
                    t0 = time.perf_counter()
                    network_call(name, nets[name], x, seed_frames=cfg.seed_frames)
                    runs.append(time.perf_counter() - t0)
            times[name, batch] = statistics.median(runs) / batch

    print(f"machine: {cpu_name()}, {os.cpu_count()} logical cores, torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads, python {platform.python_version()}")
    print(f"preset {args.preset}: clip of {cfg.clip_frames} frames (7 s at 10 fps), "
          f"median of {args.repeats} runs\n")
    print("| network | parameters | forward MFLOPs / clip | ms / clip (batch 1) | ms / clip (batch 8) |")
    print("|---|---:|---:|---:|---:|")
    for name in NETWORKS:
        print(f"| {name} | {params[name]:,} | {flops[name] / 1e6:.2f} | "
              f"{times[name, 1] * 1e3:.1f} | {times[name, 8] * 1e3:.1f} |")
    print(f"| total | {sum(params.values()):,} | {sum(flops.values()) / 1e6:.2f} | "
          f"{sum(times[n, 1] for n in NETWORKS) * 1e3:.1f} | {sum(times[n, 8] for n in NETWORKS) * 1e3:.1f} |")


if __name__ == "__main__":
    main()
