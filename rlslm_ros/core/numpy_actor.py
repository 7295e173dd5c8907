"""The actor of a Stable-Baselines3 ``MlpPolicy`` evaluated in numpy, for single decisions.

A decision in a node is one observation through a small MLP; torch's per-call overhead is most of
its 0.2 ms. :class:`NumpyActor` copies the actor's layers (the flatten features, the policy
network's ``Linear`` and activation layers, ``action_net``) into float32 arrays once and gives the
categorical distribution's probabilities with a handful of matrix products. It agrees with torch
to float32 rounding (checked in the tests); the copy is taken again whenever a parameter of the
policy has changed in place (an optimiser step, ``load_state_dict``), tracked by torch's version
counters, so a policy under training never acts on stale weights.

:func:`NumpyActor.from_policy` returns None for an architecture it does not know (another feature
extractor, another layer type); the caller keeps torch then.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["NumpyActor"]

_ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "Tanh": np.tanh,
    "ReLU": lambda x: np.maximum(x, 0.0),
    "Identity": lambda x: x,
}


class NumpyActor:
    """Action probabilities of an SB3 discrete ``ActorCriticPolicy`` with a flatten extractor.

    :param layers: (weight (out, in), bias (out,)) per linear layer, float32
    :param activations: the activation after each linear layer but the last
    :param source: the torch policy and the tensors copied, whose version counters say when the
        copy is stale (None: never)
    """

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray]],
                 activations: list[Callable[[np.ndarray], np.ndarray]],
                 source: tuple[Any, list[Any]] | None = None) -> None:
        if len(activations) != len(layers) - 1:
            raise ValueError(f"{len(layers)} layers need {len(layers) - 1} activations, got {len(activations)}")
        self._layers = [(w.T.copy(), b) for w, b in layers]  # (in, out): x @ w
        self._activations = activations
        self._policy, self._tensors = source if source is not None else (None, [])
        self._versions = self._tensor_versions()

    def _tensor_versions(self) -> tuple[int, ...]:
        return tuple(t._version for t in self._tensors)

    @classmethod
    def from_policy(cls, policy: Any) -> NumpyActor | None:
        """A copy of ``policy``'s actor (an SB3 ``ActorCriticPolicy``), or None when its
        architecture is not a flatten extractor, linear layers with known activations and a
        categorical action head."""
        import torch

        extractor = getattr(policy, "pi_features_extractor", getattr(policy, "features_extractor", None))
        net = getattr(getattr(policy, "mlp_extractor", None), "policy_net", None)
        head = getattr(policy, "action_net", None)
        if type(extractor).__name__ != "FlattenExtractor" or net is None or not isinstance(head, torch.nn.Linear):
            return None
        if getattr(policy, "normalize_images", False) and len(getattr(policy.observation_space, "shape", ())) == 3:
            return None
        layers, activations, tensors = [], [], []
        for module in list(net) + [head]:
            if isinstance(module, torch.nn.Linear) and module.bias is not None:
                if len(layers) > len(activations):
                    activations.append(_ACTIVATIONS["Identity"])
                layers.append((module.weight.detach().cpu().numpy().astype(np.float32),
                               module.bias.detach().cpu().numpy().astype(np.float32)))
                tensors += [module.weight, module.bias]
            elif type(module).__name__ in _ACTIVATIONS and len(layers) > len(activations):
                activations.append(_ACTIVATIONS[type(module).__name__])
            else:
                return None
        return cls(layers, activations, (policy, tensors))

    def is_current(self, policy: Any) -> bool:
        """Whether ``policy`` is the one copied and its actor's parameters have not changed since."""
        return policy is self._policy and self._tensor_versions() == self._versions

    def probs(self, obs: np.ndarray) -> np.ndarray:
        """Softmax of the action logits, shape (batch, n_actions), for observations (batch, size)."""
        x = np.asarray(obs, dtype=np.float32).reshape(len(obs), -1)
        last = len(self._layers) - 1
        for i, (w, b) in enumerate(self._layers):
            x = x @ w + b
            if i < last:
                x = self._activations[i](x)
        x = x - x.max(axis=1, keepdims=True)
        e = np.exp(x)
        return e / e.sum(axis=1, keepdims=True)
