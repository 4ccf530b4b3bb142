"""Batched training of bias-free networks (Section 5.1) in JAX.

Many configurations train in one compiled call: ``lax.scan`` over epochs (and the
mini-batches inside each epoch), ``vmap`` over configurations. Configurations of
one *shape bucket* (same depth, padded widths) share a compiled program: each
network is embedded in the bucket's padded shape, and a mask zeroes the padding.
A padded unit has no incoming or outgoing weight, so it outputs phi(0) = 0 and
gets zero gradients: the padded network computes exactly the unpadded function,
and its padding stays zero under RMSProp (the gradients are masked as well, so
that this holds by construction and not only in exact arithmetic).

On a CPU, a thread pool keeps every core busy with its own compiled calls. After
:func:`momentmatch.runtime.configure` (the command line and the study call it),
each call runs on one XLA thread, which measured faster than XLA's intra-op
threads for these small matrices. On a GPU, whole buckets go to the device in one call.

With ``ema_decay`` above 0 (beyond the paper), each training also keeps an
exponential moving average of its weights, updated once an epoch; validation and
the best-validation weights (15) are those of the average, not of the last
iterate (Polyak averaging). The average of bias-free networks is bias-free, so
``W_hat(0) = 0`` still holds exactly.
"""

from __future__ import annotations

import math
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from typing import Any, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import jax.scipy.special
import numpy as np
import optax

from ..._checks import positive_int
from ...errors import ValidationError
from ...runtime import trainer_threads
from .architectures import PAPER_ARCHITECTURE, architecture
from .network import gaussian_cdf, gelu, glorot_matrices
from .training import TrainingConfig, TrainingResult, TrainingState, check_ema_decay, shuffle_stream

#: Width levels of the shape buckets: a configuration with scaling rho is padded
#: as if its rho were the next level up. Four levels bound both the padding waste
#: and the number of compiled programs.
RHO_LEVELS = (0.25, 0.5, 0.75, 1.0)

#: Hidden widths of a bucket are rounded up to a multiple of WIDTH_MULTIPLE, and
#: widths of at most SMALL_WIDTH to SMALL_WIDTH. XLA's CPU kernels ran widths such as
#: 20, 23 or 30 slower than 24 or 32, despite the extra (zero) units
#: (docs/design.md, "Aligned widths").
WIDTH_MULTIPLE = 8
SMALL_WIDTH = 4

#: RMSProp constants of MATLAB's trainingOptions, which the paper used.
RMSPROP_DECAY = 0.9
RMSPROP_EPSILON = 1e-8


def aligned_width(width: int) -> int:
    """A hidden width rounded up as the buckets round it (:data:`WIDTH_MULTIPLE`, :data:`SMALL_WIDTH`)."""
    if width <= SMALL_WIDTH:
        return SMALL_WIDTH
    return -(-width // WIDTH_MULTIPLE) * WIDTH_MULTIPLE


def padded_widths(config: TrainingConfig, d_in: int, d_out: int) -> tuple[int, ...]:
    """The shape bucket of a configuration: its widths with rho rounded up to a level, then aligned.

    The input and output widths stay as they are; each hidden width is
    :func:`aligned_width` of the width at the rho level.
    """
    level = next(level for level in RHO_LEVELS if config.rho <= level + 1e-12)
    widths = architecture(config.architecture).widths(d_in, d_out, config.L, config.n1, level)
    return (widths[0], *(aligned_width(w) for w in widths[1:-1]), widths[-1])


def bucket_shapes(config: TrainingConfig, shape: Sequence[int]) -> list[tuple[int, int]]:
    """The padded shapes of a configuration's weight matrices in the bucket of padded widths ``shape``."""
    return architecture(config.architecture).weight_shapes(shape)


def padding_masks(shapes: Sequence[tuple[int, int]], padded: Sequence[tuple[int, int]]) -> list[np.ndarray]:
    """0/1 masks of weight matrices of ``shapes`` inside the bucket's ``padded`` shapes: 1 on the weights, 0 on the padding."""
    masks = []
    for (rows, cols), padded_shape in zip(shapes, padded):
        m = np.zeros(padded_shape, np.float32)
        m[:rows, :cols] = 1.0
        masks.append(m)
    return masks


def embed(weights: Sequence[np.ndarray], padded: Sequence[tuple[int, int]]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Zero-pad weights into the bucket's ``padded`` shapes; return them with their 0/1 masks."""
    out = []
    for w, padded_shape in zip(weights, padded):
        p = np.zeros(padded_shape, np.float32)
        p[: w.shape[0], : w.shape[1]] = w
        out.append(p)
    return out, padding_masks([w.shape for w in weights], padded)


def initial_weights(config: TrainingConfig, d_in: int, d_out: int) -> list[np.ndarray]:
    """Glorot-uniform weights of the unpadded network, from the configuration's seed.

    Linear plus network's map ``C`` comes last, at zero; the trainer's start puts it,
    and the features' ``B``, at their closed forms (:attr:`.Architecture.start`).
    """
    linear = architecture(config.architecture).linear_map
    shapes = config.weight_shapes(d_in, d_out)
    weights = glorot_matrices(np.random.default_rng(config.seed), shapes[:-1] if linear else shapes)
    if linear:
        weights.append(np.zeros(shapes[-1], np.float32))
    return weights


# --- the compiled core ------------------------------------------------------------

_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


@jax.custom_jvp
def exact_gelu(p):
    """The exact GeLU ``p Phi(p)`` of :func:`~.network.gelu`, with its derivative given by hand.

    The derivative ``Phi(p) + p exp(-p^2 / 2) / sqrt(2 pi)`` reuses the forward
    pass's ``Phi``; autodiff differentiates through ``erf`` instead, a longer
    program for every training (docs/design.md, "Exact GeLU").
    """
    return gelu(p, jnp, jax.scipy.special)


@exact_gelu.defjvp
def _exact_gelu_jvp(primals, tangents):
    (p,), (dp,) = primals, tangents
    cdf = gaussian_cdf(p, jnp, jax.scipy.special)
    return p * cdf, (cdf + _INV_SQRT_2PI * p * jnp.exp(-0.5 * p * p)) * dp


#: The trainer's JAX activations: the table's, but the GeLU with its own derivative.
JAX_ACTIVATIONS = {"gelu": lambda p, xp, special: exact_gelu(p)}

# 2 pi in two parts (Cody and Waite): HIGH has 8 significant bits, so that k HIGH and
# p - k HIGH are exact in float32 for |k| < 2^15, and the reduction keeps float32's
# precision whatever XLA fuses.
_TWO_PI_HIGH = 6.28125
_TWO_PI_LOW = float(np.float32(2.0 * math.pi - _TWO_PI_HIGH))
_SINE_TERMS = [(-1) ** k / math.factorial(2 * k + 1) for k in range(9)]  # Taylor to r^17: 2e-8 at pi
_COSINE_TERMS = [(-1) ** k / math.factorial(2 * k) for k in range(1, 10)]  # r^2 to r^18, no constant


def _horner(terms, r2):
    value = terms[-1]
    for term in terms[-2::-1]:
        value = value * r2 + term
    return value


def _sine_and_cosine_minus_one(p):
    k = jnp.round(p * (1.0 / (2.0 * math.pi)))
    r = (p - k * _TWO_PI_HIGH) - k * _TWO_PI_LOW
    r2 = r * r
    return r * _horner(_SINE_TERMS, r2), r2 * _horner(_COSINE_TERMS, r2)


@jax.custom_jvp
def sine_and_cosine_minus_one(p):
    """``(sin p, cos p - 1)`` as polynomials after reducing ``p`` to [-pi, pi] (float32 accuracy).

    XLA's CPU sine and cosine were most of a features training, three times an MLP
    of as many parameters (docs/performance.md, "Architectures' training
    throughput"). The polynomials are multiply-adds, and ``cos p - 1`` has no constant term, so 0 maps
    to 0 exactly and small ``p`` keep their relative precision. The derivative
    reuses the values: ``(cos p, -sin p) = (1 + c, -s)``.
    """
    return _sine_and_cosine_minus_one(p)


@sine_and_cosine_minus_one.defjvp
def _sine_and_cosine_minus_one_jvp(primals, tangents):
    (p,), (dp,) = primals, tangents
    s, c = _sine_and_cosine_minus_one(p)
    return (s, c), ((1.0 + c) * dp, -s * dp)


#: The trainer's replacements of an architecture's elementwise map (its ``phi``), by architecture.
JAX_ELEMENTWISE = {"features": sine_and_cosine_minus_one}


def network_forward(weights, x, activation: str, architecture_name: str = PAPER_ARCHITECTURE):
    """JAX forward pass of an architecture (the paper's (11)-(12) by default), traced with ``jax.numpy``."""
    phi = JAX_ELEMENTWISE.get(architecture_name, JAX_ACTIVATIONS.get(activation))
    return architecture(architecture_name).forward(weights, x, activation, jnp, jax.scipy.special, phi=phi)


class Configurations(NamedTuple):
    """A compiled call's inputs of its own for each configuration: one row each, stacked on a leading axis.

    A NamedTuple is a JAX pytree, so that ``vmap`` maps every field over the
    configurations with one ``in_axes`` entry. The first six fields are also the
    call's outputs, in this order.
    """

    weights: tuple  #: the padded weights, one array per layer
    nu: tuple  #: RMSProp's running mean of squared gradients, one array per layer
    average: tuple  #: the moving average of the weights, one array per layer (empty: no averaging)
    best_weights: tuple  #: the weights of the best validation MSE so far
    best_val: Any  #: that MSE (float32)
    best_epoch: Any  #: the epoch that reached it (int32)
    start: Any  #: epochs run before this call (int32)
    masks: tuple  #: 0/1 padding masks, one per layer
    lam: Any  #: lambda of (13) (float32)
    learning_rate: Any  #: RMSProp's step size, the paper's eps (float32)
    orders: Any  #: one permutation of the training samples per epoch of K_max (int32)


class Shared(NamedTuple):
    """A compiled call's inputs common to all its configurations: the epoch count and the data."""

    count: Any  #: epochs to run (int32)
    x_train: Any
    y_train: Any
    x_val: Any
    y_val: Any


def _advance_one(row: Configurations, shared: Shared, *, activation, batch_size, ema_decay,
                 architecture_name=PAPER_ARCHITECTURE):
    """Run ``count`` more epochs of one (padded) training from epoch ``start``; return its new state.

    ``row`` is one configuration's :class:`Configurations` (no leading axis); the
    new state is its first six fields, a tuple in the same order. With
    ``ema_decay`` 0, ``average`` is empty and the network validated is the last
    iterate, as in the paper.

    ``orders[k]`` is the permutation of the training samples for the ``k``-th of
    these epochs, drawn on the host: an in-graph ``jax.random.permutation`` goes
    through XLA's CPU sort, which costs more than numpy's permutation
    (bench/train_profile.py).
    """
    w, nu, avg, best_w, best_val, best_epoch, start, masks, lam, learning_rate, orders = row
    count, x_tr, y_tr, x_val, y_val = shared
    n_train = x_tr.shape[0]
    n_batches = -(-n_train // batch_size)
    pad = n_batches * batch_size - n_train
    sample_weight = jnp.concatenate((jnp.ones(n_train, jnp.float32), jnp.zeros(pad, jnp.float32)))
    optimizer = optax.rmsprop(learning_rate, decay=RMSPROP_DECAY, eps=RMSPROP_EPSILON, initial_scale=0.0, eps_in_sqrt=False)
    state = jax.tree.unflatten(jax.tree.structure(optimizer.init(w)), list(nu))

    def loss(w, xb, yb, wb):
        err = jnp.sum((network_forward(w, xb, activation, architecture_name) - yb) ** 2, axis=1)
        return jnp.sum(wb * err) / jnp.sum(wb) + lam * sum(jnp.sum(wi * wi) for wi in w)  # (13)

    grad = jax.grad(loss)

    def epoch(k, carry):
        w, state, avg, best_w, best_val, best_epoch = carry
        e = start + k
        # Reshuffled every epoch; the last mini-batch is short, padded with weight 0.
        order = jnp.concatenate((orders[k], jnp.zeros(pad, jnp.int32)))

        def step(inner, b):
            w, state = inner
            idx = jax.lax.dynamic_slice(order, (b * batch_size,), (batch_size,))
            wb = jax.lax.dynamic_slice(sample_weight, (b * batch_size,), (batch_size,))
            g = jax.tree.map(jnp.multiply, grad(w, x_tr[idx], y_tr[idx], wb), masks)
            updates, state = optimizer.update(g, state, w)
            return (optax.apply_updates(w, updates), state), None

        (w, state), _ = jax.lax.scan(step, (w, state), jnp.arange(n_batches))
        if ema_decay:
            avg = optax.incremental_update(w, avg, 1.0 - ema_decay)
        validated = avg if ema_decay else w
        val = jnp.mean(jnp.sum((network_forward(validated, x_val, activation, architecture_name) - y_val) ** 2, axis=1))
        better = val < best_val  # NaN (a diverged training) is never better
        best_w = jax.tree.map(lambda new, old: jnp.where(better, new, old), validated, best_w)
        return w, state, avg, best_w, jnp.where(better, val, best_val), jnp.where(better, e + 1, best_epoch)

    w, state, avg, best_w, best_val, best_epoch = jax.lax.fori_loop(
        0, count, epoch, (w, state, tuple(avg), best_w, best_val, best_epoch))
    return w, tuple(jax.tree.leaves(state)), avg, best_w, best_val, best_epoch


#: ``vmap``'s ``in_axes`` for ``_advance_one(row, shared)``: every field of the
#: :class:`Configurations` over its leading axis, the :class:`Shared` inputs unmapped.
CONFIGURATION_AXES = (0, None)


def over_configurations(advance_one, n_configs: int):
    """``advance_one`` mapped over a leading axis of ``n_configs`` configurations.

    ``vmap``, except for a single configuration (a CPU's every call): then a plain
    call on the one row. XLA optimizes both to the same program, but tracing and
    lowering a plain call skip vmap's batching of the loops, so it compiles
    sooner (docs/design.md, "Compiling").
    """
    if n_configs > 1:
        return jax.vmap(advance_one, in_axes=CONFIGURATION_AXES)

    def one(rows: Configurations, shared: Shared):
        return jax.tree.map(lambda a: a[None], advance_one(jax.tree.map(lambda a: a[0], rows), shared))

    return one


_COMPILED: dict = {}
_COMPILE_LOCK = threading.Lock()


def compilation_summary() -> tuple[int, float]:
    """Programs compiled in this process so far, and the seconds spent compiling them (summed over threads)."""
    with _COMPILE_LOCK:
        seconds = [entry[2] for entry in _COMPILED.values()]
    return len(seconds), float(sum(seconds))


def compiled_program(key, example_args, activation, batch_size, ema_decay, architecture_name=PAPER_ARCHITECTURE):
    """The compiled batch trainer for one (architecture, bucket, batch size, averaging, data shape); built once per process."""
    with _COMPILE_LOCK:
        event = _COMPILED.get(key)
        if event is None:
            _COMPILED[key] = event = [threading.Event(), None, 0.0]
            owner = True
        else:
            owner = False
    if owner:
        start = time.perf_counter()
        n_configs = len(example_args[0].best_val)
        advance_one = partial(_advance_one, activation=activation, architecture_name=architecture_name,
                              batch_size=batch_size, ema_decay=ema_decay)
        fn = jax.jit(over_configurations(advance_one, n_configs))
        try:
            event[1] = fn.lower(*example_args).compile()
            event[2] = time.perf_counter() - start
        except BaseException:
            with _COMPILE_LOCK:
                del _COMPILED[key]  # let a later call try again
            raise
        finally:
            event[0].set()
    else:
        event[0].wait()
        if event[1] is None:
            raise RuntimeError("compilation of the batched trainer failed in another thread")
    return event[1]


class BatchedTrainer:
    """Trains many network configurations on one dataset split, bucket by bucket.

    Parameters
    ----------
    x_train, y_train, x_val, y_val : ndarray
        The 80/20 split of the scaled inputs q and outputs z.
    activation : {"gelu", "tanh"}
    max_iter : int
        K_max; rounded up to whole epochs of ``ceil(n_train / batch_size)`` mini-batches.
    batch_size : int
    n_threads : int, optional
        Concurrent compiled calls; default :func:`momentmatch.runtime.trainer_threads`
        on a CPU (``MOMENTMATCH_THREADS``, else the number of cores), 1 on a GPU.
    configs_per_call : int, optional
        Largest vmap batch of one call; default 1 on a CPU, 64 on a GPU. Batches are
        padded to a power of two so that few programs get compiled. On a CPU the time
        per configuration is flat in the batch size, so one size, and one program per
        bucket, costs nothing.
    ema_decay : float
        Decay per epoch of the moving average of the weights that is validated
        and kept (0: none, the last iterate, as in the paper); in [0, 1).
    """

    def __init__(self, x_train, y_train, x_val, y_val, activation: str, max_iter: int = 5000, batch_size: int = 256,
                 n_threads: int | None = None, configs_per_call: int | None = None, ema_decay: float = 0.0):
        self.activation = activation
        self.ema_decay = check_ema_decay(ema_decay)
        self.batch_size = int(min(batch_size, len(x_train)))
        self.n_batches = -(-len(x_train) // self.batch_size)
        self.n_epochs = max(1, -(-int(max_iter) // self.n_batches))
        on_cpu = jax.default_backend() == "cpu"
        self.n_threads = n_threads or (trainer_threads() if on_cpu else 1)
        self.configs_per_call = configs_per_call or (1 if on_cpu else 64)
        self.data = tuple(jnp.asarray(a, jnp.float32) for a in (x_train, y_train, x_val, y_val))
        self.d_in, self.d_out = int(np.shape(x_train)[1]), int(np.shape(y_train)[1])
        self._training_data = np.asarray(x_train, np.float32), np.asarray(y_train, np.float32)

    @property
    def iterations(self) -> int:
        """Iterations actually run per training (whole epochs)."""
        return self.n_epochs * self.n_batches

    def _calls(self, configs: Sequence[TrainingConfig], epochs: Sequence[int]):
        """Group trainings into (architecture, bucket, epochs, indices) calls, largest work first."""
        groups: dict[tuple, list[int]] = {}
        for i, (c, e) in enumerate(zip(configs, epochs)):
            groups.setdefault((c.architecture, padded_widths(c, self.d_in, self.d_out), e), []).append(i)
        calls = []
        for (name, shape, e), idx in groups.items():
            for start in range(0, len(idx), self.configs_per_call):
                calls.append((name, shape, e, idx[start:start + self.configs_per_call]))
        def cost(call):  # every weight matrix of the bucket: a chain's for the paper's network
            name, shape, epochs, idx = call
            return epochs * len(idx) * sum(rows * cols for rows, cols in architecture(name).weight_shapes(shape))

        return sorted(calls, key=cost, reverse=True)

    def start(self, configs: Sequence[TrainingConfig]) -> list[TrainingState]:
        """Fresh states at epoch 0: :func:`initial_weights` from each configuration's seed; the average starts there.

        An architecture with a closed-form start (:attr:`.Architecture.start`) starts
        there: linear plus network's C at the least-squares fit of the training data,
        the features' B at the minimizer of (13) for the drawn frequencies.
        """
        states = []
        for c in configs:
            shape = padded_widths(c, self.d_in, self.d_out)
            weights = initial_weights(c, self.d_in, self.d_out)
            closed_form = architecture(c.architecture).start
            if closed_form is not None:
                weights = closed_form(weights, *self._training_data, c.lam)
            weights = tuple(embed(weights, bucket_shapes(c, shape))[0])
            states.append(TrainingState(c, shape, weights, tuple(np.zeros_like(w) for w in weights), weights,
                                        math.inf, 0, 0, shuffle_stream(c.seed), weights if self.ema_decay else (),
                                        self.ema_decay))
        return states

    def advance(self, states: Sequence[TrainingState], epochs: int | Sequence[int]) -> list[TrainingState]:
        """Run ``epochs`` more epochs of every training; the new states come back in the order given.

        ``epochs`` is one count for all, or one per state. A state may come from
        another call, of another batch composition; the training goes on exactly
        where it stopped.

        Raises
        ------
        ValidationError
            If a count is not a positive integer, or would run past K_max; on
            ``states`` if a state was started with another ``ema_decay``.
        """
        states = list(states)
        counts = [epochs] * len(states) if np.ndim(epochs) == 0 else list(epochs)
        if len(counts) != len(states):
            raise ValidationError("epochs", f"expected one count or {len(states)}, got {len(counts)}")
        counts = [positive_int("epochs", e) for e in counts]
        for s, e in zip(states, counts):
            if s.ema_decay != self.ema_decay:
                raise ValidationError("states", f"a training started with ema_decay={s.ema_decay}, but this trainer has "
                                      f"ema_decay={self.ema_decay}; go on with the trainer that started it")
            if s.epoch + e > self.n_epochs:
                raise ValidationError("epochs", f"{e} more from epoch {s.epoch} would pass K_max ({self.n_epochs} epochs)")
        out: list[TrainingState | None] = [None] * len(states)

        def run(call):
            _, shape, count, idx = call
            for i, state in zip(idx, self._run(shape, [states[i] for i in idx], count)):
                out[i] = state

        calls = self._calls([s.config for s in states], counts)
        if self.n_threads == 1 or len(calls) == 1:
            for call in calls:
                run(call)
        else:
            with ThreadPoolExecutor(self.n_threads) as pool:
                list(pool.map(run, calls))
        return out  # type: ignore[return-value]

    def result(self, state: TrainingState) -> TrainingResult:
        """The best-validation outcome (15) so far, with unpadded weights."""
        weights = [best[:rows, :cols].copy()
                   for best, (rows, cols) in zip(state.best_weights, state.config.weight_shapes(self.d_in, self.d_out))]
        val = state.best_val if math.isfinite(state.best_val) else math.inf
        return TrainingResult(state.config, val, state.best_epoch, weights, state.epoch * self.n_batches)

    def train(self, configs: Sequence[TrainingConfig]) -> list[TrainingResult]:
        """Train every configuration for K_max iterations; results come back in the order given."""
        return [self.result(s) for s in self.advance(self.start(configs), self.n_epochs)]

    def _run(self, shape, members: list[TrainingState], epochs: int) -> list[TrainingState]:
        size = 1 << (len(members) - 1).bit_length()  # pad to a power of two: few programs
        padded = members + [members[-1]] * (size - len(members))
        name = members[0].config.architecture
        padded_shapes = bucket_shapes(members[0].config, shape)
        n_weights = len(padded_shapes)

        def stack(arrays):
            return tuple(jnp.asarray(np.stack([a[l] for a in arrays])) for l in range(n_weights))

        masks = [padding_masks(s.config.weight_shapes(self.d_in, self.d_out), padded_shapes) for s in padded]
        # One row per epoch of K_max, so that one program serves calls of any length.
        orders = np.zeros((size, self.n_epochs, len(self.data[0])), np.int32)
        shuffle_states = []
        for j, s in enumerate(members):
            orders[j, :epochs], after = s.shuffles(len(self.data[0]), epochs)
            shuffle_states.append(after)
        orders[len(members):] = orders[len(members) - 1]
        rows = Configurations(
            weights=stack([s.weights for s in padded]), nu=stack([s.nu for s in padded]),
            average=stack([s.average for s in padded]) if self.ema_decay else (),
            best_weights=stack([s.best_weights for s in padded]),
            best_val=jnp.asarray([s.best_val for s in padded], jnp.float32),
            best_epoch=jnp.asarray([s.best_epoch for s in padded], jnp.int32),
            start=jnp.asarray([s.epoch for s in padded], jnp.int32), masks=stack(masks),
            lam=jnp.asarray([s.config.lam for s in padded], jnp.float32),
            learning_rate=jnp.asarray([s.config.learning_rate for s in padded], jnp.float32),
            orders=jnp.asarray(orders),
        )
        args = (rows, Shared(jnp.asarray(epochs, jnp.int32), *self.data))
        key = (name, shape, size, self.activation, self.n_epochs, self.batch_size, self.ema_decay,
               tuple(a.shape for a in self.data))
        program = compiled_program(key, args, self.activation, self.batch_size, self.ema_decay, name)
        w, nu, avg, best_w, best_val, best_epoch = program(*args)
        w, nu, avg, best_w = ([np.asarray(a) for a in arrays] for arrays in (w, nu, avg, best_w))
        best_val, best_epoch = np.asarray(best_val), np.asarray(best_epoch)
        return [
            TrainingState(s.config, shape, tuple(a[j] for a in w), tuple(a[j] for a in nu), tuple(a[j] for a in best_w),
                          float(best_val[j]), int(best_epoch[j]), s.epoch + epochs, shuffle_states[j],
                          tuple(a[j] for a in avg), self.ema_decay)
            for j, s in enumerate(members)
        ]
