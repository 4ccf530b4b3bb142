"""Where one training's time goes: a profile of the trainer by incremental ablation.

For the smallest, a median and the widest configuration of Gamma, on S2 data, one
training (one configuration per call, one thread) is rebuilt step by step, and
each step adds one part of the real trainer's program:

  loop          the two nested lax.scan loops (epochs, then mini-batches), nothing inside
  matmul        forward and backward matrix products (identity activation, plain update)
  activation    the activation and its derivative (exact GeLU or tanh)
  rmsprop       the RMSProp update (optax, MATLAB's constants) and the padding mask
  gather        the per-epoch permutation and the mini-batch gathers
  validation    the validation pass every epoch
  best copy     keeping the best-validation weights

A part's time is the difference between the step that adds it and the one before,
so the parts add up to the last step. That last step is the trainer's program; the
script also times the real BatchedTrainer and prints how far the sum is from it.
Each time is a median of --repeats runs of the compiled program.

    python benchmarks/train_profile.py [--repeats 3] [--iterations 5000]
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _timing import median_seconds  # noqa: E402

import momentmatch as mm  # noqa: E402

PARTS = ("loop", "matmul", "activation", "rmsprop", "gather", "validation", "best copy")

#: Smallest, median and widest configurations of Gamma (L, n1, rho).
CONFIGS = {"smallest [2,20,1]": (2, 20, 0.1), "median [2,30,21,15,1]": (4, 30, 0.7), "widest [2,40,40,40,40,1]": (5, 40, 1.0)}


def s2_split(seed: int = 0):
    """The 80/20 split of one S2 run's scaled data, as the estimator makes it."""
    from momentmatch.estimators.base import input_scale

    data = mm.benchmarks.get("s2").sample_run(seed).data
    q = data.q / input_scale(data.q)
    order = np.random.default_rng(seed).permutation(len(q))
    val, train = order[:300], order[300:]
    return tuple(a.astype(np.float32) for a in (q[train], data.z[train], q[val], data.z[val]))


def build(level: int, activation: str, n_epochs: int, batch_size: int):
    """The training program with the first ``level + 1`` parts of :data:`PARTS`."""
    import jax
    import jax.numpy as jnp
    import optax

    from momentmatch.estimators.neural.trainer import RMSPROP_DECAY, RMSPROP_EPSILON, network_forward

    def run(w0, masks, lam, eps, key, x_tr, y_tr, x_val, y_val):
        n_train = x_tr.shape[0]
        n_batches = -(-n_train // batch_size)
        pad = n_batches * batch_size - n_train
        sample_weight = jnp.concatenate((jnp.ones(n_train, jnp.float32), jnp.zeros(pad, jnp.float32)))
        optimizer = optax.rmsprop(eps, decay=RMSPROP_DECAY, eps=RMSPROP_EPSILON, eps_in_sqrt=False)
        act = activation if level >= 2 else None

        def forward(w, x):
            if act is None:  # identity activation: the products alone
                h = x
                for wi in w[:-1]:
                    h = h @ wi.T
                return h @ w[-1].T
            return network_forward(w, x, act)

        def loss(w, xb, yb, wb):
            err = jnp.sum((forward(w, xb) - yb) ** 2, axis=1)
            return jnp.sum(wb * err) / jnp.sum(wb) + lam * sum(jnp.sum(wi * wi) for wi in w)

        grad = jax.grad(loss)
        fixed_x, fixed_y, fixed_wb = x_tr[:batch_size], y_tr[:batch_size], sample_weight[:batch_size]

        def epoch(carry, epoch_key):
            w, state, best_w, best_val, count = carry
            order = jnp.concatenate((jax.random.permutation(epoch_key, n_train), jnp.zeros(pad, jnp.int32)))

            def step(inner, b):
                w, state = inner
                if level == 0:
                    return (w, state), None
                if level >= 4:
                    idx = jax.lax.dynamic_slice(order, (b * batch_size,), (batch_size,))
                    wb = jax.lax.dynamic_slice(sample_weight, (b * batch_size,), (batch_size,))
                    g = grad(w, x_tr[idx], y_tr[idx], wb)
                else:
                    g = grad(w, fixed_x, fixed_y, fixed_wb)
                if level >= 3:
                    updates, state = optimizer.update(jax.tree.map(jnp.multiply, g, masks), state, w)
                    return (optax.apply_updates(w, updates), state), None
                return (jax.tree.map(lambda a, d: a - 1e-6 * d, w, g), state), None

            (w, state), _ = jax.lax.scan(step, (w, state), jnp.arange(n_batches))
            if level >= 5:
                val = jnp.mean(jnp.sum((forward(w, x_val) - y_val) ** 2, axis=1))
                better = val < best_val
                if level >= 6:
                    best_w = jax.tree.map(lambda new, old: jnp.where(better, new, old), w, best_w)
                best_val = jnp.where(better, val, best_val)
            return (w, state, best_w, best_val, count + 1), None

        init = (w0, optimizer.init(w0), w0, jnp.asarray(jnp.inf, jnp.float32), jnp.asarray(0, jnp.int32))
        (w, _, best_w, best_val, count), _ = jax.lax.scan(epoch, init, jax.random.split(key, n_epochs))
        return w, best_w, best_val, count

    return jax.jit(run)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--iterations", type=int, default=5000)
    parser.add_argument("--activation", default="gelu")
    args = parser.parse_args()
    mm.runtime.configure(threads=1)

    import jax
    import jax.numpy as jnp

    from momentmatch.estimators.neural.trainer import BatchedTrainer, embed, initial_weights, padded_widths
    from momentmatch.estimators.neural.training import TrainingConfig

    split = s2_split()
    print(f"one training, {args.iterations} iterations, activation {args.activation}, one thread, "
          f"median of {args.repeats}; jax {jax.__version__}")
    for label, (L, n1, rho) in CONFIGS.items():
        config = TrainingConfig(L, n1, rho, 1e-4, 1e-3, seed=0)
        trainer = BatchedTrainer(*split, args.activation, max_iter=args.iterations, n_threads=1, configs_per_call=1)
        trainer.train([config])
        total, _ = median_seconds(lambda: trainer.train([config]), args.repeats)
        w0, masks = embed(initial_weights(config, 2, 1), padded_widths(config, 2, 1))
        inputs = (tuple(map(jnp.asarray, w0)), tuple(map(jnp.asarray, masks)), jnp.float32(config.lam),
                  jnp.float32(config.eps), jax.random.PRNGKey(config.seed), *map(jnp.asarray, split))
        steps = []
        for level in range(len(PARTS)):
            program = build(level, args.activation, trainer.n_epochs, trainer.batch_size).lower(*inputs).compile()
            jax.block_until_ready(program(*inputs))
            seconds, _ = median_seconds(lambda: jax.block_until_ready(program(*inputs)), args.repeats)
            steps.append(seconds)
        parts = np.diff([0.0, *steps])
        per_iteration = 1e6 / trainer.iterations
        print(f"\n{label} (padded to {list(padded_widths(config, 2, 1))}): BatchedTrainer {total:.3f} s, "
              f"{total * per_iteration:.1f} us/iteration")
        for name, seconds in zip(PARTS, parts):
            print(f"  {name:<11s} {seconds:7.3f} s  {seconds * per_iteration:6.1f} us/it  {100 * seconds / total:5.1f}%")
        print(f"  {'sum':<11s} {steps[-1]:7.3f} s  {steps[-1] * per_iteration:6.1f} us/it  "
              f"{100 * steps[-1] / total:5.1f}% of the measured total")


if __name__ == "__main__":
    main()
