"""Where one training's time goes: the trainer's program built up one part at a time.

For the smallest, a median and the widest configuration of Gamma, on S2 data, one
training (one configuration, one thread, 5000 iterations = 1000 epochs of 5
mini-batches) is rebuilt in stages. Stage 0 is the trainer's two nested loops
(epochs, then mini-batches) with a carried counter; each later stage switches on
one more part, in this order, until the last stage is the trainer's program:

  gathers       the mini-batch gathers by each epoch's permutation, and the sample weights
  matmul        forward and backward matrix products of a mini-batch (autodiff's three
                per layer, on a linear network with a fixed output cotangent)
  loss          the loss (13) in place of the fixed cotangent: squared errors, sample
                weights, the regularizer and their gradients
  activation    the activation and its derivative on every hidden layer (exact GeLU or tanh)
  rmsprop       the masked RMSProp update (optax, MATLAB's constants) in place of a plain step
  validation    the validation forward pass and MSE, every epoch
  best copy     the best-validation weights, MSE and epoch kept every epoch

A part's cost is what switching it on adds, inside the fused program that XLA
runs, so the parts include what XLA does around them (layout copies, kernels that
do not fuse across parts); standalone programs miss that. The call's host work
(the fresh state, the epochs' permutations drawn with numpy, stacking, transfers
and reading back) is timed on its own, by a trainer call whose program returns its
inputs. The parts therefore add up to the last stage plus the host work by
construction; the check is against the real BatchedTrainer's time for the same
training. The runs are taken round-robin over the
stages, so that a slow spell of the machine hits all alike. Each figure is the median
over --rounds rounds of the fastest of --repeats runs in the round.

    python bench/train_profile.py [--rounds 3] [--repeats 5] [--iterations 5000] [--activation gelu]
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _data import s2_split  # noqa: E402
from _timing import median_seconds  # noqa: E402

import momentmatch as mm  # noqa: E402

#: Smallest, median and widest configurations of Gamma (L, n1, rho).
CONFIGS = {"smallest [2,20,1]": (2, 20, 0.1), "median [2,30,21,15,1]": (4, 30, 0.7), "widest [2,40,40,40,40,1]": (5, 40, 1.0)}

#: The parts, in the order they are switched on after the bare loops.
PARTS = ("gathers", "matmul", "loss", "activation", "rmsprop", "validation", "best copy")


def stage_program(n_parts: int, activation: str, n_batches: int, batch_size: int, n_train: int):
    """The trainer's program with the first ``n_parts`` of :data:`PARTS` switched on (all of them: the trainer's)."""
    import jax
    import jax.numpy as jnp
    import optax

    from momentmatch.estimators.neural.network import ACTIVATIONS
    from momentmatch.estimators.neural.trainer import JAX_ACTIVATIONS, RMSPROP_DECAY, RMSPROP_EPSILON

    def on(part: str) -> bool:
        return PARTS.index(part) < n_parts

    if on("activation"):
        phi = JAX_ACTIVATIONS.get(activation, ACTIVATIONS[activation])  # what the trainer runs
    else:
        phi = lambda p, xp, special: p  # noqa: E731
    pad = n_batches * batch_size - n_train
    sample_weight = jnp.concatenate((jnp.ones(n_train, jnp.float32), jnp.zeros(pad, jnp.float32)))
    optimizer = optax.rmsprop(1e-3, decay=RMSPROP_DECAY, eps=RMSPROP_EPSILON, initial_scale=0.0, eps_in_sqrt=False)

    def net(w, x):
        h = x
        for wi in w[:-1]:
            h = phi(h @ wi.T, jnp, jax.scipy.special)
        return h @ w[-1].T

    def loss(w, xb, yb, wb, lam):
        err = jnp.sum((net(w, xb) - yb) ** 2, axis=1)
        return jnp.sum(wb * err) / jnp.sum(wb) + lam * sum(jnp.sum(wi * wi) for wi in w)

    def program(w, masks, lam, orders, count, x_tr, y_tr, x_val, y_val):
        def epoch(k, carry):
            w, state, best_w, best_val, best_epoch, acc = carry
            order = jnp.concatenate((orders[k], jnp.zeros(pad, jnp.int32)))

            def step(inner, b):
                w, state, acc = inner
                if on("gathers"):
                    idx = jax.lax.dynamic_slice(order, (b * batch_size,), (batch_size,))
                    wb = jax.lax.dynamic_slice(sample_weight, (b * batch_size,), (batch_size,))
                    xb, yb = x_tr[idx], y_tr[idx]
                else:
                    xb, yb, wb = x_tr[:batch_size], y_tr[:batch_size], sample_weight[:batch_size]
                if not on("matmul"):
                    return (w, state, acc + xb[0, 0] + yb[0, 0] + wb[0] + b.astype(jnp.float32)), None
                if on("loss"):
                    g = jax.grad(loss)(w, xb, yb, wb, lam)
                else:
                    out, vjp = jax.vjp(lambda w: net(w, xb), w)
                    (g,) = vjp(jnp.ones_like(out) + yb[0, 0] + wb[0])
                if on("rmsprop"):
                    g = jax.tree.map(jnp.multiply, g, masks)
                    updates, state = optimizer.update(g, state, w)
                    return (optax.apply_updates(w, updates), state, acc), None
                return (tuple(wi - 1e-9 * gi for wi, gi in zip(w, g)), state, acc), None

            (w, state, acc), _ = jax.lax.scan(step, (w, state, acc), jnp.arange(n_batches))
            if on("validation"):
                val = jnp.mean(jnp.sum((net(w, x_val) - y_val) ** 2, axis=1))
                if on("best copy"):
                    better = val < best_val
                    best_w = jax.tree.map(lambda new, old: jnp.where(better, new, old), w, best_w)
                    best_val, best_epoch = jnp.where(better, val, best_val), jnp.where(better, k + 1, best_epoch)
                else:
                    acc = acc + val
            return w, state, best_w, best_val, best_epoch, acc

        carry = (w, optimizer.init(w), w, jnp.float32(jnp.inf), jnp.int32(0), jnp.float32(0.0))
        return jax.lax.fori_loop(0, count, epoch, carry)

    return jax.jit(program)


def host_work(trainer, config) -> None:
    """One ``trainer.train`` call with its compiled program replaced by one that returns its inputs.

    What is left is the call's host work: the fresh state, the epochs' permutations,
    stacking and transferring the arrays, and reading the results back. The program's
    first six inputs are its outputs' structure (weights, nu, the weights' average,
    best weights, best MSE and epoch), so the rest of the call runs unchanged.
    """
    from unittest import mock

    from momentmatch.estimators.neural import trainer as trainer_module

    def returns_inputs(*_key_and_options):
        return lambda rows, shared: tuple(rows)[:6]

    with mock.patch.object(trainer_module, "compiled_program", returns_inputs):
        trainer.train([config])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=5, help="runs per round; a round keeps the fastest")
    parser.add_argument("--iterations", type=int, default=5000)
    parser.add_argument("--activation", default="gelu")
    args = parser.parse_args()
    mm.runtime.configure(threads=1)

    import jax
    import jax.numpy as jnp

    from momentmatch.estimators.neural.trainer import BatchedTrainer, bucket_shapes, embed, initial_weights, padded_widths
    from momentmatch.estimators.neural.training import TrainingConfig

    split = s2_split()
    print(f"one training, {args.iterations} iterations, activation {args.activation}, one thread, "
          f"median of {args.rounds} rounds of the fastest of {args.repeats}; jax {jax.__version__}")
    for label, (L, n1, rho) in CONFIGS.items():
        config = TrainingConfig(L, n1, rho, 1e-4, 1e-3, seed=0)
        trainer = BatchedTrainer(*split, args.activation, max_iter=args.iterations, n_threads=1, configs_per_call=1)
        shape = padded_widths(config, 2, 1)
        weights, masks = embed(initial_weights(config, 2, 1), bucket_shapes(config, shape))
        (state,) = trainer.start([config])
        orders = jnp.asarray(state.shuffles(len(split[0]), trainer.n_epochs)[0])
        inputs = (tuple(map(jnp.asarray, weights)), tuple(map(jnp.asarray, masks)), jnp.float32(config.lam), orders,
                  jnp.int32(trainer.n_epochs), *map(jnp.asarray, split))
        runs = {"trainer": lambda: trainer.train([config]),
                "host work": lambda: host_work(trainer, config)}
        for n_parts in range(len(PARTS) + 1):
            program = stage_program(n_parts, args.activation, trainer.n_batches, trainer.batch_size, len(split[0]))
            compiled = program.lower(*inputs).compile()
            runs[n_parts] = lambda compiled=compiled: jax.block_until_ready(compiled(*inputs))
        for run in runs.values():
            run()
        # Round-robin, so that a slow spell of the machine hits every stage alike; within
        # a round each time is the fastest of --repeats runs, because the machine's noise
        # only ever adds time (identical calls ranged over +-15%, their minima over +-3%),
        # and differences of medians came out negative. The figures are medians of the rounds.
        rounds = []
        for _ in range(args.rounds):
            samples = {name: [] for name in runs}
            for _ in range(args.repeats):
                for name, run in runs.items():
                    samples[name].append(median_seconds(run, 1)[0])
            fastest = {name: min(values) for name, values in samples.items()}
            stages = [fastest[n] for n in range(len(PARTS) + 1)]
            rounds.append([fastest["trainer"], stages[0], fastest["host work"], *np.diff(stages)])
        total, *parts = np.median(np.array(rounds), axis=0)
        names = ["loop overhead", "host work", *PARTS]
        per_iteration = 1e6 / trainer.iterations
        print(f"\n{label} (padded to {list(shape)}): BatchedTrainer {total:.3f} s, "
              f"{total * per_iteration:.1f} us/iteration")
        for name, seconds in zip(names, parts):
            print(f"  {name:<13s} {seconds:7.3f} s  {seconds * per_iteration:6.1f} us/it  {100 * seconds / total:5.1f}%")
        ratios = ", ".join(f"{100 * sum(r[1:]) / r[0]:.0f}%" for r in rounds)
        print(f"  {'sum':<13s} {sum(parts):7.3f} s  {sum(parts) * per_iteration:6.1f} us/it  "
              f"{100 * sum(parts) / total:5.1f}% of the measured total (rounds: {ratios})")


if __name__ == "__main__":
    main()
