"""The neural moment estimator's architectures, by name: each keeps ``W_hat(0) = 0`` exactly.

An architecture is a list of bias-free weight matrices and a forward pass that maps
0 to 0, written once for NumPy (prediction) and JAX (training), as
:func:`.network.forward` is. ``"mlp"`` is the paper's network (11)-(12);
``"residual"`` (:mod:`.residual`), ``"linear-plus"`` (:mod:`.linear_plus`),
``"features"`` (:mod:`.features`) and ``"highway"`` (:mod:`.highway`) go beyond it.
Some start partly in closed form (:attr:`Architecture.start`). The batched trainer
pads every architecture's matrices alike, so that configurations of one
architecture and one padded shape share a compiled program.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

from ...errors import ValidationError
from . import features, highway, linear_plus, network, residual


@dataclass(frozen=True)
class Architecture:
    """An architecture: its name, its forward pass, and the shapes of its weights.

    Attributes
    ----------
    name : str
    forward : callable
        ``forward(weights, x, activation, xp, special, phi)``, as :func:`.network.forward`.
    constant_width : bool
        Every hidden layer is ``n1`` wide (the residual blocks add their input), so
        that ``rho`` is not used.
    linear_map : bool
        A bias-free linear map ``C`` of shape ``(d_out, d_q)`` follows the
        network's matrices (linear plus network).
    one_layer : bool
        One hidden layer whatever ``L`` (the features).
    shapes : callable, optional
        ``shapes(widths)``, the weights' shapes where they are not a chain of layers.
    start : callable, optional
        ``start(weights, x, y, lam)``: the drawn weights with some replaced by a
        closed-form solution on the training data ``x, y``, where the trainer
        starts (linear plus network's ``C``, the features' ``B``).
    """

    name: str
    forward: Callable
    constant_width: bool = False
    linear_map: bool = False
    one_layer: bool = False
    shapes: Optional[Callable[[Sequence[int]], list[tuple[int, int]]]] = None
    start: Optional[Callable] = None

    def widths(self, d_in: int, d_out: int, n_layers: int, n1: int, rho: float) -> list[int]:
        """The network's widths ``[n_0, ..., n_L]`` (:func:`.network.layer_widths`; rho 1 at constant width)."""
        return network.layer_widths(d_in, d_out, 2 if self.one_layer else n_layers, n1,
                                    1.0 if self.constant_width else rho)

    def weight_shapes(self, widths: Sequence[int]) -> list[tuple[int, int]]:
        """``(rows, columns)`` of each weight matrix of a network of ``widths``, in the order ``forward`` takes them."""
        if self.shapes is not None:
            return self.shapes(widths)
        shapes = [(int(fan_out), int(fan_in)) for fan_in, fan_out in zip(widths[:-1], widths[1:])]
        return shapes + [(int(widths[-1]), int(widths[0]))] if self.linear_map else shapes


#: Every architecture by its name; "mlp" is the paper's.
ARCHITECTURES: dict[str, Architecture] = {a.name: a for a in (
    Architecture("mlp", network.forward),
    Architecture("residual", residual.forward, constant_width=True),
    Architecture("linear-plus", linear_plus.forward, linear_map=True, start=linear_plus.start),
    Architecture("features", features.forward, one_layer=True, shapes=features.weight_shapes,
                 start=features.start),
    Architecture("highway", highway.forward, constant_width=True, shapes=highway.weight_shapes),
)}

#: The paper's network (11)-(12).
PAPER_ARCHITECTURE = "mlp"


def check_architecture(name) -> str:
    """``name`` if it names an architecture, else a ValidationError listing them."""
    if isinstance(name, str) and name in ARCHITECTURES:
        return name
    raise ValidationError("architecture", f"expected one of {', '.join(map(repr, ARCHITECTURES))}, got {name!r}")


def check_architectures(value) -> tuple[str, ...]:
    """``value``, one name or a list or tuple of distinct names, as a tuple of names; else a ValidationError.

    A list or tuple, not any iterable: the order is the search's (the first
    architecture's GLIS-r runs come first), so it must be the caller's.
    """
    if isinstance(value, str):
        return (check_architecture(value),)
    if not isinstance(value, (list, tuple)) or not value:
        raise ValidationError("architecture", f"expected a name or a non-empty list or tuple of names among "
                              f"{', '.join(map(repr, ARCHITECTURES))}, got {value!r}")
    names = tuple(check_architecture(name) for name in value)
    if len(set(names)) != len(names):
        raise ValidationError("architecture", f"expected distinct names, got {value!r}")
    return names


def architecture(name: str) -> Architecture:
    """The :class:`Architecture` of ``name`` (:func:`check_architecture` checks it)."""
    return ARCHITECTURES[check_architecture(name)]
