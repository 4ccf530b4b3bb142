"""Training throughput of the neural estimator's trainer against a plain PyTorch loop.

On S2 data, 24 configurations drawn by a Latin hypercube from Gamma, 5000
iterations each. Prints trainings per second (median of the repetitions) for

  (a) the trainer with its defaults (one compiled call per bucket chunk, one
      thread per core; on a CPU one configuration per call),
  (b) the same trainer one configuration at a time on one thread,
  (c) a plain PyTorch loop: torch.nn.Sequential without bias, RMSprop, a Python
      loop over mini-batches, a best-validation state copy every epoch
      (skipped with a message when torch is absent: pip install torch==2.13.0),

the ratios a/c and b/c, and the achieved GFLOP/s of the trainer on the widest
configuration against a measured float32 GEMM peak (numpy 2048 x 2048 matmul).

``--architectures [NAME ...]`` times each architecture (or those named) instead (``estimators.neural.architectures``):
the configurations with that architecture, and each with an MLP of as many
parameters in its place (the same L, rho 1, the n1 nearest in parameters), one at a
time on one thread as (b); it prints microseconds per configuration-iteration of
both and their ratio.

    python bench/train_throughput.py [--repeats 3] [--iterations 5000] [--configs 24]
                                          [--skip-torch] [--library-defaults] [--architectures [NAME ...]]
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import math
import os
import sys
import time

import numpy as np
from scipy.stats import qmc

sys.path.insert(0, os.path.dirname(__file__))
from _data import s2_split  # noqa: E402
from _timing import median_seconds  # noqa: E402

import momentmatch as mm  # noqa: E402
from momentmatch.estimators.neural.search import SearchSpace, training_seed  # noqa: E402
from momentmatch.estimators.neural.trainer import BatchedTrainer  # noqa: E402
from momentmatch.estimators.neural.training import TrainingConfig  # noqa: E402

WIDEST = TrainingConfig(5, 40, 1.0, 1e-4, 1e-3, seed=0)


def lhd_configs(n: int, seed: int = 0) -> list[TrainingConfig]:
    """n configurations from a Latin hypercube over Gamma (L, n1 as discrete levels)."""
    space = SearchSpace()
    u = qmc.LatinHypercube(d=5, seed=seed).random(n)
    configs = []
    for k, row in enumerate(u):
        L = space.layers[min(int(row[0] * len(space.layers)), len(space.layers) - 1)]
        n1 = space.widths[min(int(row[1] * len(space.widths)), len(space.widths) - 1)]
        rho = space.rho_bounds[0] + row[2] * (space.rho_bounds[1] - space.rho_bounds[0])
        lam = math.exp(math.log(space.lambda_bounds[0]) + row[3] * math.log(space.lambda_bounds[1] / space.lambda_bounds[0]))
        eps = math.exp(math.log(space.lr_bounds[0]) + row[4] * math.log(space.lr_bounds[1] / space.lr_bounds[0]))
        configs.append(TrainingConfig(L, n1, rho, lam, eps, training_seed(seed, 0, k)))
    return configs


def matmul_flops(config: TrainingConfig, iterations: int, n_batches: int, batch: int, n_val: int) -> float:
    """Matrix-product FLOPs of one training: forward, both backward products, validation."""
    widths = config.widths(2, 1)
    macs = [a * b for a, b in zip(widths[:-1], widths[1:])]
    per_iteration = 2 * batch * (2 * sum(macs) + sum(macs[1:]))
    per_epoch_val = 2 * n_val * sum(macs)
    return iterations * per_iteration + (iterations // n_batches) * per_epoch_val


def parameters(config: TrainingConfig, d_in: int = 2, d_out: int = 1) -> int:
    return sum(rows * cols for rows, cols in config.weight_shapes(d_in, d_out))


def mlp_of_as_many_parameters(config: TrainingConfig) -> TrainingConfig:
    """The paper's network with ``config``'s L, rho 1, and the n1 whose parameters are nearest ``config``'s."""
    target = parameters(config)
    n1 = min(range(1, 257), key=lambda n: abs(parameters(dataclasses.replace(
        config, n1=n, rho=1.0, architecture="mlp")) - target))
    return dataclasses.replace(config, n1=n1, rho=1.0, architecture="mlp")


def architecture_throughput(split, configs, iterations: int, repeats: int, names) -> None:
    """Per architecture of ``names``: microseconds per configuration-iteration, against MLPs of as many parameters."""
    trainer = BatchedTrainer(*split, "gelu", max_iter=iterations, n_threads=1, configs_per_call=1)
    count = len(configs) * trainer.iterations

    def microseconds(cs):
        trainer.train(cs)  # compiled first
        seconds, _ = median_seconds(lambda: [trainer.train([c]) for c in cs], repeats)
        return 1e6 * seconds / count

    print("| architecture | parameters (median) | us per configuration-iteration | MLP of as many | ratio |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for name in names:
        own = [dataclasses.replace(c, architecture=name) for c in configs]
        mlps = [mlp_of_as_many_parameters(c) for c in own]
        mine, theirs = microseconds(own), microseconds(mlps)
        print(f"| {name} | {int(np.median([parameters(c) for c in own]))} | {mine:.2f} | {theirs:.2f} | "
              f"{mine / theirs:.2f} |")


def gemm_peak() -> float:
    a = np.random.default_rng(0).standard_normal((2048, 2048)).astype(np.float32)
    a @ a
    seconds, _ = median_seconds(lambda: a @ a, 5)
    return 2 * 2048**3 / seconds / 1e9


def torch_trainings_per_second(split, configs, iterations, repeats):
    try:
        import torch
    except ImportError:
        print("(c) PyTorch: skipped, torch is not installed (pip install torch==2.13.0 installs a CPU build here)")
        return None
    x_tr, y_tr, x_val, y_val = (torch.from_numpy(a) for a in split)
    n_batches = math.ceil(len(x_tr) / 256)
    epochs = iterations // n_batches

    def train(c: TrainingConfig):
        torch.manual_seed(c.seed)
        widths = c.widths(2, 1)
        layers = []
        for i, (a, b) in enumerate(zip(widths[:-1], widths[1:])):
            layers.append(torch.nn.Linear(a, b, bias=False))
            if i < len(widths) - 2:
                layers.append(torch.nn.GELU())
        net = torch.nn.Sequential(*layers)
        opt = torch.optim.RMSprop(net.parameters(), lr=c.learning_rate, alpha=0.9, eps=1e-8)
        best, best_state = math.inf, None
        for _ in range(epochs):
            perm = torch.randperm(len(x_tr))
            for b in range(n_batches):
                idx = perm[b * 256:(b + 1) * 256]
                opt.zero_grad()
                loss = torch.mean(torch.sum((net(x_tr[idx]) - y_tr[idx]) ** 2, 1))
                loss = loss + c.lam * sum(torch.sum(p * p) for p in net.parameters())
                loss.backward()
                opt.step()
            with torch.no_grad():
                val = torch.mean(torch.sum((net(x_val) - y_val) ** 2, 1)).item()
            if val < best:
                best, best_state = val, copy.deepcopy(net.state_dict())
        return best, best_state

    seconds, samples = median_seconds(lambda: [train(c) for c in configs], repeats)
    return len(configs) / seconds, samples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--iterations", type=int, default=5000)
    parser.add_argument("--configs", type=int, default=24)
    parser.add_argument("--skip-torch", action="store_true")
    parser.add_argument("--library-defaults", action="store_true",
                        help="skip momentmatch.runtime.configure(): what a library user who does not opt in gets")
    parser.add_argument("--architectures", nargs="*", default=None, metavar="NAME",
                        help="each architecture (all, or those named) against an MLP of as many parameters, one at "
                             "a time on one thread")
    args = parser.parse_args()
    if not args.library_defaults:
        mm.runtime.configure()
    split = s2_split()
    configs = lhd_configs(args.configs)
    if args.architectures is not None:
        from momentmatch.estimators.neural.architectures import ARCHITECTURES

        print(f"{args.configs} LHD configurations from Gamma, {args.iterations} iterations each, one thread; "
              f"median of {args.repeats}")
        architecture_throughput(split, configs, args.iterations, args.repeats, args.architectures or list(ARCHITECTURES))
        return
    print(f"{args.configs} LHD configurations from Gamma, {args.iterations} iterations each, "
          f"{os.cpu_count()} cores; repeats {args.repeats}")

    batched = BatchedTrainer(*split, "gelu", max_iter=args.iterations)
    start = time.perf_counter()
    batched.train(configs)
    cold = time.perf_counter() - start
    a_sec, a_samples = median_seconds(lambda: batched.train(configs), args.repeats)
    a = len(configs) / a_sec
    print(f"(a) batched trainer:            {a:7.3f} trainings/s  (median {a_sec:.2f} s of {[round(s, 2) for s in a_samples]};"
          f" first run with compilation {cold:.1f} s)")

    single = BatchedTrainer(*split, "gelu", max_iter=args.iterations, n_threads=1, configs_per_call=1)
    single.train(configs)
    b_sec, b_samples = median_seconds(lambda: [single.train([c]) for c in configs], args.repeats)
    b = len(configs) / b_sec
    print(f"(b) one configuration at a time: {b:7.3f} trainings/s  (median {b_sec:.2f} s of {[round(s, 2) for s in b_samples]})")

    torch_result = None if args.skip_torch else torch_trainings_per_second(split, configs, args.iterations, args.repeats)
    if torch_result:
        c, c_samples = torch_result
        print(f"(c) plain PyTorch loop:          {c:7.3f} trainings/s  (samples {[round(s, 1) for s in c_samples]} s)")
        print(f"    a/c = {a / c:.1f}   b/c = {b / c:.1f}")

    # One widest training per core, as the batched trainer runs them.
    widest = BatchedTrainer(*split, "gelu", max_iter=args.iterations, configs_per_call=1)
    pair = [WIDEST] * widest.n_threads
    widest.train(pair)
    w_sec, _ = median_seconds(lambda: widest.train(pair), args.repeats)
    flops = matmul_flops(WIDEST, widest.iterations, widest.n_batches, widest.batch_size, len(split[2]))
    achieved = len(pair) * flops / w_sec / 1e9
    peak = gemm_peak()
    print(f"widest [2,40,40,40,40,1]: {w_sec:.2f} s for {len(pair)} concurrent trainings, {achieved:.1f} GFLOP/s "
          f"of matrix products; numpy float32 GEMM peak {peak:.1f} GFLOP/s ({100 * achieved / peak:.0f}%)")


if __name__ == "__main__":
    main()
