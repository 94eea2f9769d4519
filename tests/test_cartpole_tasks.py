"""The cart-pole tasks' own machinery (tasks/cartpole.py, envs/cartpole.py): one
reference per member, start sets in one evaluation program, the reference's
validation score. No training here (tests/test_experiments_cli.py runs the demo)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax.config import ConfigError
from ressafe_jax.envs.cartpole import CartPole, start_vector
from ressafe_jax.filters import ReferencePolicy
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.tasks import cartpole as tasks
from ressafe_jax.tasks.base import Member


def _reference(num_checkpoints=3) -> ReferencePolicy:
    """Linear references u = tanh(x . w_k), different per checkpoint."""
    ws = [jnp.asarray([0.3 * (k + 1), 2.0 - k, 1.0, 0.5 * k]) for k in range(num_checkpoints)]
    return ReferencePolicy(lambda w, obs: jnp.tanh(obs["actor"] @ w)[None], ws)


def _linear_act(pp, obs):
    return jnp.tanh(obs["actor"][..., :4] @ pp["w"])[None]


def test_own_reference_acts_as_the_checkpoint_its_one_hot_mask_selects():
    reference = _reference()
    ppo = PPOConfig(**tasks.RESIDUAL_PPO)
    shared = tasks.filter_task("residual", tasks.task_config(), ppo, reference, {})
    own = tasks.filter_task("residual", tasks.task_config(), ppo, reference, {},
                            one_reference=True)
    keys = jax.random.split(jax.random.PRNGKey(0), 32)
    for k in range(3):
        params = {"filter": {**shared.hparams["filter"],
                             "reference_mask": np.asarray(reference.mask([k]))}}
        a = jax.vmap(shared.env_fn(params).reset)(keys).info["a_ref"]
        b = jax.vmap(own.env_fn(params).reset)(keys).info["a_ref"]
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)
        weights = tasks.own_reference(reference, params["filter"])[0].params
        np.testing.assert_array_equal(np.asarray(weights[0]),  # the checkpoint's, exactly
                                      np.asarray(reference.params[k]))
    with pytest.raises(ConfigError, match="reference_mask: one_reference needs a one-hot"):
        own.check_hparams({"filter": {**own.hparams["filter"],
                                      "reference_mask": np.asarray(reference.mask([0, 2]))}})


def test_reset_to_the_configs_start_vector_is_reset():
    env = CartPole(tasks.task_config())
    keys = jax.random.split(jax.random.PRNGKey(4), 64)
    a = jax.vmap(env.reset)(keys).data
    starts = jnp.broadcast_to(start_vector(env.config), (64, 4))
    b = jax.jit(jax.vmap(lambda k, s: env.reset_to(k, start=s)))(keys, starts).data
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_start_sets_in_one_program_are_each_set_alone():
    """evaluate_sets plays every set's episodes in one program; each set's rows are
    those of evaluating it alone, on paired starts."""
    train = tasks.task_config(episode_length=60)
    wide = tasks.task_config(episode_length=60, init_position=(-1.0, 0.1),
                             init_velocity=0.4)
    members = [Member("s0", 0), Member("s1", 1)]
    policies = {"w": np.asarray([[1.0, 20.0, 2.0, 3.0], [0.5, 15.0, 1.0, 2.0]], np.float32)}
    together = tasks.evaluate_sets(lambda p: CartPole(train), _linear_act, policies, members,
                                   [{}, {}], {"train": train, "wide": wide}, 16, 60)
    for name, cfg in (("train", train), ("wide", wide)):
        rows, trajs = tasks.evaluate_rollouts(lambda p, c=cfg: CartPole(c), _linear_act,
                                              policies, members, [{}, {}], 16, 60)
        for got, want in zip(together[name][0], rows):  # float rounding apart
            assert got.keys() == want.keys() and got["label"] == want["label"]
            for k, v in want.items():
                if isinstance(v, float):
                    assert got[k] == pytest.approx(v, rel=1e-5, abs=1e-6), (name, k)
        np.testing.assert_allclose(together[name][1][1]["state"], trajs[1]["state"],
                                   rtol=1e-5, atol=1e-5)
    # Paired: episode i starts from the same draw, scaled to its set's widths.
    p_train = together["train"][1][0]["initial"]["position"]
    p_wide = together["wide"][1][0]["initial"]["position"]
    np.testing.assert_allclose((p_train + 0.8) / 1.0, (p_wide + 1.0) / 1.1, atol=1e-5)


def test_reference_score_is_minus_the_mean_final_distance_less_the_falls():
    alive = np.ones((5, 4))
    alive[3:, 3] = 0.0  # episode 3 ended at step 2 (a fall)
    position = np.tile(np.asarray([0.6, 0.5, 0.7, 0.2]), (5, 1))
    traj = {"alive": alive, "position": position, "ended": np.asarray([0, 0, 0, 1.0]),
            "unsafe": np.zeros((5, 4)), "task_cost": np.zeros((5, 4))}
    score = tasks.reference_score(traj, target=0.6)
    assert score == pytest.approx(-(0.0 + 0.1 + 0.1 + 0.4) / 4 - 0.25)
