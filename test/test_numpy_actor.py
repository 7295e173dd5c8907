"""The actor's numpy copy: the same probabilities as torch, refreshed when the weights change."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from rlslm_ros.core.generalist import GeneralistPolicy
from rlslm_ros.core.numpy_actor import NumpyActor
from rlslm_ros.core.resources import DEFAULT_MODEL, resource_path


@pytest.fixture(scope="module")
def bundled() -> GeneralistPolicy:
    return GeneralistPolicy.load(resource_path(DEFAULT_MODEL))


def _torch_probs(policy: GeneralistPolicy, obs: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        dist = policy.model.policy.get_distribution(torch.as_tensor(np.asarray(obs, dtype=np.float32)))
        return dist.distribution.probs.numpy()


def test_a_hand_computed_two_layer_actor():
    # one hidden tanh unit: h = tanh(x0 - x1); logits = (2h, 0, -h)
    actor = NumpyActor([(np.array([[1.0, -1.0]], np.float32), np.zeros(1, np.float32)),
                        (np.array([[2.0], [0.0], [-1.0]], np.float32), np.zeros(3, np.float32))], [np.tanh])
    h = math.tanh(0.5)
    z = np.exp([2 * h, 0.0, -h])
    np.testing.assert_allclose(actor.probs(np.array([[1.0, 0.5]])), [z / z.sum()], rtol=1e-6)
    with pytest.raises(ValueError, match="activations"):
        NumpyActor([(np.ones((1, 2), np.float32), np.zeros(1, np.float32))], [np.tanh])


def test_the_bundled_actor_agrees_with_torch(bundled):
    space = bundled.model.observation_space
    obs = np.random.default_rng(3).uniform(space.low, space.high, (500, space.shape[0])).astype(np.float32)
    ours, theirs = bundled.action_probs(obs), _torch_probs(bundled, obs)
    assert bundled._numpy_actor() is not None
    np.testing.assert_allclose(ours, theirs, atol=1e-5)
    assert np.array_equal(ours.argmax(axis=1), theirs.argmax(axis=1))
    np.testing.assert_allclose(bundled.action_probs(obs[7]), theirs[7], atol=1e-5)  # one observation


def test_the_copy_follows_a_training_step():
    policy = GeneralistPolicy.load(resource_path(DEFAULT_MODEL))
    obs = np.zeros((1, policy.model.observation_space.shape[0]), np.float32)
    before = policy.action_probs(obs)
    optimiser = torch.optim.SGD(policy.model.policy.action_net.parameters(), lr=1.0)
    loss = -policy.model.policy.get_distribution(torch.as_tensor(obs)).distribution.logits[0, 0]
    loss.backward()
    optimiser.step()  # in place, as SB3's updates are
    after = policy.action_probs(obs)
    assert after[0, 0] > before[0, 0] + 1e-3
    np.testing.assert_allclose(after, _torch_probs(policy, obs), atol=1e-5)


def test_an_unknown_architecture_stays_in_torch():
    policy = GeneralistPolicy.load(resource_path(DEFAULT_MODEL))
    net = policy.model.policy.mlp_extractor.policy_net
    net.insert(1, torch.nn.LayerNorm(net[0].out_features))
    assert NumpyActor.from_policy(policy.model.policy) is None
    obs = np.zeros((2, policy.model.observation_space.shape[0]), np.float32)
    np.testing.assert_allclose(policy.action_probs(obs), _torch_probs(policy, obs), atol=1e-6)
