"""Where one training's time goes: each part of the trainer timed as its own program.

For the smallest, a median and the widest configuration of Gamma, on S2 data, one
training (one configuration, one thread, 5000 iterations = 1000 epochs of 5
mini-batches) is split into parts. Each part runs alone inside the same two nested
loops (epochs, then mini-batches), on the same shapes as the trainer, and carries a
value from one iteration to the next so that XLA cannot drop or hoist it:

  overhead      what an iteration costs whatever its size: the trainer's own program on
                mini-batches of 8 samples (same loops, same kernels, almost no arithmetic)
  matmul        forward and backward products of a mini-batch (autodiff's three per layer)
  loss          the element-wise rest of the loss (13) and its gradient: squared errors,
                sample weights, the regularizer and its gradient
  activation    the activation and its derivative on every hidden layer (exact GeLU or tanh)
  rmsprop       the masked RMSProp update (optax, MATLAB's constants)
  host shuffle  drawing every epoch's permutation on the host (numpy)
  gather        the mini-batch gathers by those permutations
  validation    the validation forward pass and MSE, every epoch
  best copy     the best-validation weights kept every epoch (a select per weight)

Every part's program also runs the loops, so the time of the bare loops (a carried
counter) is subtracted from each. The parts are timed separately, so their sum is an
estimate of the whole, not a tautology; the script
prints it next to the real BatchedTrainer's time for the same training. Each time
is a median of --repeats runs.

    python benchmarks/train_profile.py [--repeats 3] [--iterations 5000] [--activation gelu]
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _timing import median_seconds  # noqa: E402

import momentmatch as mm  # noqa: E402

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


def part_programs(shape, activation: str, n_epochs: int, n_batches: int, batch_size: int, n_train: int):
    """name -> (jitted program, its inputs builder); each runs one part inside the trainer's loops."""
    import jax
    import jax.numpy as jnp
    import optax

    from momentmatch.estimators.neural.network import ACTIVATIONS
    from momentmatch.estimators.neural.trainer import RMSPROP_DECAY, RMSPROP_EPSILON, network_forward

    phi = ACTIVATIONS[activation]
    pad = n_batches * batch_size - n_train
    sample_weight = jnp.concatenate((jnp.ones(n_train, jnp.float32), jnp.zeros(pad, jnp.float32)))

    def loops(epoch_body, step_body, carry):
        def epoch(e, carry):
            carry = epoch_body(e, carry)
            return jax.lax.fori_loop(0, n_batches, lambda b, c: step_body(e, b, c), carry)

        return jax.lax.fori_loop(0, n_epochs, epoch, carry)

    def no_epoch(e, carry):
        return carry

    def loop(w, x, y, orders, x_tr, y_tr, x_val, y_val):
        return loops(no_epoch, lambda e, b, c: c + 1.0, jnp.float32(0.0))

    def matmul(w, x, y, orders, x_tr, y_tr, x_val, y_val):
        def step(e, b, w):
            hs = [x]
            for wi in w:
                hs.append(hs[-1] @ wi.T)
            delta, grads = hs[-1] - y, []
            for l in range(len(w) - 1, -1, -1):
                grads.append(delta.T @ hs[l])
                if l:
                    delta = delta @ w[l]
            return tuple(wi - 1e-9 * g for wi, g in zip(w, grads[::-1]))

        return loops(no_epoch, step, w)

    def loss(w, x, y, orders, x_tr, y_tr, x_val, y_val):
        wb = sample_weight[:batch_size]

        def step(e, b, carry):
            out, w = carry
            err = out - y
            value = jnp.sum(wb * jnp.sum(err**2, axis=1)) / jnp.sum(wb) + 1e-4 * sum(jnp.sum(wi * wi) for wi in w)
            d_out = 2.0 * err * (wb / jnp.sum(wb))[:, None]
            return out + 1e-9 * (d_out + value), tuple(wi - 1e-9 * (2e-4 * wi) for wi in w)

        return loops(no_epoch, step, (jnp.full((batch_size, shape[-1]), 0.1, jnp.float32), w))

    def activation_part(w, x, y, orders, x_tr, y_tr, x_val, y_val):
        pre = tuple(jnp.full((batch_size, n), 0.1, jnp.float32) for n in shape[1:-1])

        def step(e, b, pre):
            out = []
            for p in pre:
                value, vjp = jax.vjp(lambda a: phi(a, jnp, jax.scipy.special), p)
                out.append(p + 1e-9 * (value + vjp(jnp.ones_like(p))[0]))
            return tuple(out)

        return loops(no_epoch, step, pre)

    def rmsprop(w, x, y, orders, x_tr, y_tr, x_val, y_val):
        optimizer = optax.rmsprop(1e-3, decay=RMSPROP_DECAY, eps=RMSPROP_EPSILON, initial_scale=0.0, eps_in_sqrt=False)
        masks = tuple(jnp.ones_like(wi) for wi in w)

        def step(e, b, carry):
            w, state = carry
            updates, state = optimizer.update(jax.tree.map(jnp.multiply, w, masks), state, w)
            return optax.apply_updates(w, updates), state

        return loops(no_epoch, step, (w, optimizer.init(w)))

    def gather(w, x, y, orders, x_tr, y_tr, x_val, y_val):
        def epoch(e, carry):
            order = jnp.concatenate((orders[e], jnp.zeros(pad, jnp.int32)))
            return order, carry[1]

        def step(e, b, carry):
            order, total = carry
            idx = jax.lax.dynamic_slice(order, (b * batch_size,), (batch_size,))
            wb = jax.lax.dynamic_slice(sample_weight, (b * batch_size,), (batch_size,))
            return order, total + x_tr[idx][0, 0] + y_tr[idx][0, 0] + wb[0]

        return loops(epoch, step, (jnp.zeros(n_batches * batch_size, jnp.int32), jnp.float32(0.0)))

    def validation(w, x, y, orders, x_tr, y_tr, x_val, y_val):
        def epoch(e, w):
            val = jnp.mean(jnp.sum((network_forward(w, x_val, activation) - y_val) ** 2, axis=1))
            return tuple(wi * (1.0 + 1e-30 * val) for wi in w)

        return loops(epoch, lambda e, b, c: c, w)

    def best_copy(w, x, y, orders, x_tr, y_tr, x_val, y_val):
        def epoch(e, carry):
            w, best_w, best_val = carry
            val = best_val * 0.999 + 1e-3 * (e % 3).astype(jnp.float32)
            better = val < best_val
            best_w = jax.tree.map(lambda new, old: jnp.where(better, new, old), w, best_w)
            return tuple(wi * 0.999 for wi in w), best_w, jnp.where(better, val, best_val)

        return loops(epoch, lambda e, b, c: c, (w, w, jnp.float32(1.0)))

    programs = {"loop": loop, "matmul": matmul, "loss": loss, "activation": activation_part, "rmsprop": rmsprop, "gather": gather,
                "validation": validation, "best copy": best_copy}
    return {name: jax.jit(fn) for name, fn in programs.items()}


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
        shape = padded_widths(config, 2, 1)
        w0 = tuple(jnp.asarray(w) for w in embed(initial_weights(config, 2, 1), shape)[0])
        x_tr, y_tr, x_val, y_val = map(jnp.asarray, split)
        (state,) = trainer.start([config])
        shuffle, _ = median_seconds(lambda: state.shuffles(len(split[0]), trainer.n_epochs), args.repeats)
        orders = jnp.asarray(state.shuffles(len(split[0]), trainer.n_epochs)[0])
        inputs = (w0, x_tr[: trainer.batch_size], y_tr[: trainer.batch_size], orders, x_tr, y_tr, x_val, y_val)
        programs = part_programs(shape, args.activation, trainer.n_epochs, trainer.n_batches, trainer.batch_size,
                                 len(split[0]))
        parts = []
        for program in programs.values():
            compiled = program.lower(*inputs).compile()
            jax.block_until_ready(compiled(*inputs))
            seconds, _ = median_seconds(lambda: jax.block_until_ready(compiled(*inputs)), args.repeats)
            parts.append(seconds)
        # Every part's program runs inside the loops: their bare cost is in "overhead".
        timed = dict(zip(programs, parts))
        loops = timed.pop("loop")
        tiny = BatchedTrainer(split[0][:40], split[1][:40], split[2][:8], split[3][:8], args.activation,
                              max_iter=args.iterations, batch_size=8, n_threads=1, configs_per_call=1)
        tiny.train([config])
        overhead, _ = median_seconds(lambda: tiny.train([config]), args.repeats)
        names = ["overhead", "matmul", "loss", "activation", "rmsprop", "host shuffle", "gather", "validation",
                 "best copy"]
        timed = {"overhead": overhead, "host shuffle": shuffle} | {k: v - loops for k, v in timed.items()}
        parts = [timed[name] for name in names]
        per_iteration = 1e6 / trainer.iterations
        print(f"\n{label} (padded to {list(shape)}): BatchedTrainer {total:.3f} s, "
              f"{total * per_iteration:.1f} us/iteration")
        for name, seconds in zip(names, parts):
            print(f"  {name:<12s} {seconds:7.3f} s  {seconds * per_iteration:6.1f} us/it  {100 * seconds / total:5.1f}%")
        print(f"  {'sum':<12s} {sum(parts):7.3f} s  {sum(parts) * per_iteration:6.1f} us/it  "
              f"{100 * sum(parts) / total:5.1f}% of the measured total")


if __name__ == "__main__":
    main()
