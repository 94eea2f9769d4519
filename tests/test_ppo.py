import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax.config import ConfigError, override
from ressafe_jax.envs.cartpole import CartPole, CartPoleConfig
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.ppo.losses import Transition, ppo_loss
from ressafe_jax.ppo.networks import ActorCritic
from ressafe_jax.ppo.runner import Runner
from ressafe_jax.ppo.train import Curriculum, default_hparams, make_ppo


def test_ppo_learns_cartpole_balance():
    """Balance only (target p = 0): a random policy drops the pole in ~30 steps."""
    env = CartPole(CartPoleConfig(target_position=0.0, init_noise=0.1))
    cfg = PPOConfig(num_envs=128, rollout_length=32, num_minibatches=4, num_epochs=5,
                    hidden_sizes=(32, 32), updates_per_chunk=10, total_env_steps=410_000)
    ppo = make_ppo(lambda p: env, cfg, {}, episode_length=200)
    _, history = Runner(ppo).train(jax.random.PRNGKey(0), default_hparams(cfg, {}),
                                   progress=False)
    first, last = history[0], history[-1]
    assert first["episode/length"] < 80
    assert last["episode/length"] > 180, last["episode/length"]
    assert last["episode/return"] > 120, last["episode/return"]


def test_config_errors_name_the_field():
    with pytest.raises(ConfigError, match="num_envs"):
        PPOConfig(num_envs=10, num_minibatches=4)
    with pytest.raises(ConfigError, match="bogus"):
        override(PPOConfig(), ["bogus=1"])
    with pytest.raises(ConfigError, match="learning_rate"):
        override(PPOConfig(), ["learning_rate=-1"])
    with pytest.raises(ConfigError, match="learning_rate"):
        override(PPOConfig(), ["learning_rate=fast"])
    cfg = override(PPOConfig(), ["hidden_sizes=64,32", "num_envs=24"])
    assert cfg.hidden_sizes == (64, 32) and cfg.num_envs == 24


def test_loss_sees_the_rollout_policy():
    """Before its first gradient step an update's policy is the one that collected the
    rollout: KL 0 and no clipping, even though the observation statistics take in
    every rollout (else the adaptive lr would react to normaliser drift)."""
    env = CartPole(CartPoleConfig(target_position=0.0, init_noise=0.1))
    cfg = PPOConfig(num_envs=32, rollout_length=16, num_minibatches=1, num_epochs=1,
                    hidden_sizes=(16,), updates_per_chunk=1, total_env_steps=32 * 16 * 4,
                    learning_rate=1e-12)
    ppo = make_ppo(lambda p: env, cfg, {}, episode_length=200)
    state, history = Runner(ppo).train(jax.random.PRNGKey(0), default_hparams(cfg, {}),
                                       progress=False)
    assert not np.allclose(np.asarray(state.normalizer.std["actor"]), 1.0)  # they moved
    for row in history:
        assert abs(row["loss/approx_kl"]) < 1e-6, row["loss/approx_kl"]
        assert row["loss/clip_fraction"] == 0.0


def test_linear_schedule_anneals_the_learning_rate_to_zero():
    """lr_schedule="linear": update k of n learns at learning_rate * (1 - k / n)."""
    env = CartPole(CartPoleConfig(target_position=0.0, init_noise=0.1))
    cfg = PPOConfig(num_envs=32, rollout_length=16, num_minibatches=1, num_epochs=1,
                    hidden_sizes=(16,), updates_per_chunk=1, total_env_steps=32 * 16 * 4,
                    learning_rate=1e-3, lr_schedule="linear")
    ppo = make_ppo(lambda p: env, cfg, {}, episode_length=200)
    _, history = Runner(ppo).train(jax.random.PRNGKey(0), default_hparams(cfg, {}),
                                   progress=False)
    np.testing.assert_allclose([r["optim/learning_rate"] for r in history],
                               [1e-3, 0.75e-3, 0.5e-3, 0.25e-3], rtol=1e-5)
    with pytest.raises(ConfigError, match="lr_schedule"):
        PPOConfig(lr_schedule="cosine")


def test_curriculum_sees_per_step_info():
    """A `Curriculum` gets the pre-step values it records and the failure flags per
    step, consistent with the episode counts; its state is the member's own, apart from
    the hparams, and only its scalars are logged."""
    env = CartPole(CartPoleConfig(target_position=0.0, init_noise=0.1))
    cfg = PPOConfig(num_envs=16, rollout_length=8, num_minibatches=1, num_epochs=1,
                    hidden_sizes=(8,), updates_per_chunk=3, total_env_steps=16 * 8 * 3)

    def update(c, hp, stats):
        steps = stats["steps"]
        assert steps["terminated"].shape == steps["steps"].shape == (8, 16)
        fails = steps["terminated"].sum()
        # A failure's pre-step counter is its episode length - 1.
        lengths = (steps["terminated"] * (steps["steps"] + 1.0)).sum()
        return {**c, "fails": c["fails"] + fails,
                "fails_mismatch": c["fails_mismatch"] + jnp.abs(fails - stats["terminations"]),
                "fail_lengths": c["fail_lengths"] + lengths,
                "table": c["table"].at[0].add(fails)}

    init = {"fails": 0.0, "fails_mismatch": 0.0, "fail_lengths": 0.0, "table": np.zeros(3)}
    curriculum = Curriculum(update, record=lambda s: {"steps": s.info["steps"]})
    ppo = make_ppo(lambda p: env, cfg, {}, episode_length=200, curriculum=curriculum,
                   curriculum_init=init)
    state, history = Runner(ppo).train(jax.random.PRNGKey(0), default_hparams(cfg),
                                       curriculum=init, progress=False)
    c = jax.device_get(state.curriculum)
    assert c["fails"] > 0 and c["fails_mismatch"] == 0.0
    assert c["table"][0] == c["fails"] and c["table"].shape == (3,)
    # Random policies drop the pole early: the failures' lengths are short but >= 1.
    assert c["fails"] <= c["fail_lengths"] < 200 * c["fails"]
    assert "curriculum/fails" in history[-1] and "curriculum/table" not in history[-1]
    assert set(state.hparams) == {"ppo"}  # the curriculum is no hyperparameter


def test_hparams_namespaces_and_reward_scale():
    """Each owner has its namespace; 'ppo' belongs to the PPO config. reward_scale
    scales what the critic learns, not the reward the env gives."""
    cfg = PPOConfig(num_envs=16, rollout_length=8, num_minibatches=1, num_epochs=1,
                    hidden_sizes=(8,), updates_per_chunk=1, total_env_steps=16 * 8)
    hp = default_hparams(cfg, {"env": {"a": 1.0}, "filter": {"a": 2.0}})
    assert float(hp["env"]["a"]) == 1.0 and float(hp["filter"]["a"]) == 2.0
    assert float(hp["ppo"]["reward_scale"]) == 1.0
    with pytest.raises(ValueError, match="ppo"):
        default_hparams(cfg, {"ppo": {}})
    seen = {}
    env = CartPole(CartPoleConfig(target_position=0.0, init_noise=0.1))

    def env_fn(p):
        seen.update(p)
        return env

    ppo = make_ppo(env_fn, cfg, {"env": {"a": 1.0}}, episode_length=50)
    assert set(seen) == {"env", "curriculum"}
    rewards = []
    for scale in (1.0, 10.0):
        h = default_hparams(override(cfg, {"reward_scale": scale}), {"env": {"a": 1.0}})
        _, hist = Runner(ppo).train(jax.random.PRNGKey(0), h, progress=False)
        rewards.append((hist[-1]["reward/mean"], hist[-1]["loss/value"]))
    assert rewards[0][0] == pytest.approx(rewards[1][0], rel=1e-6)  # same env rewards
    assert rewards[1][1] > 20 * rewards[0][1]  # the critic's targets are 10x larger


class _WeakCartPole(CartPole):
    """Cart-pole whose step returns weakly typed done and reward, as `jnp.where(c,
    1.0, 0.0)` does, while its reset's are strong."""

    def step(self, state, action):
        nxt = super().step(state, action)
        return nxt.replace(done=jnp.where(nxt.done > 0, 1.0, 0.0),
                           reward=jnp.where(nxt.done > 0, 0.0, 1.0))


def test_the_train_chunk_compiles_once_even_for_weakly_typed_env_outputs():
    env = _WeakCartPole(CartPoleConfig(target_position=0.0, init_noise=0.1))
    cfg = PPOConfig(num_envs=16, rollout_length=8, num_minibatches=1, num_epochs=1,
                    hidden_sizes=(8,), updates_per_chunk=1, total_env_steps=16 * 8 * 3)
    runner = Runner(make_ppo(lambda p: env, cfg, {}, episode_length=50))
    _, history = runner.train(jax.random.PRNGKey(0), default_hparams(cfg, {}), progress=False)
    assert len(history) == 3
    assert runner._compiled_chunk._cache_size() == 1


def test_max_std_bounds_the_std_smoothly():
    """PPOConfig.max_std: std = exp(log_std) far below the bound, never above it, and
    still a function of log_std there (the policy gradient can bring it back)."""
    sizes = {"actor": (3,), "critic": (3,)}
    free = ActorCritic(sizes, 2, (8,), "elu", 0.2)
    capped = ActorCritic(sizes, 2, (8,), "elu", 0.2, max_std=0.5)
    params = free.init(jax.random.PRNGKey(0))
    obs = jnp.zeros(3)

    def std_at(net, log_std):
        return net.mean_std({**params, "log_std": jnp.full(2, log_std)}, obs)[1][0]

    assert float(std_at(free, 5.0)) == pytest.approx(np.exp(5.0), rel=1e-5)
    assert float(std_at(capped, np.log(0.01))) == pytest.approx(0.01, rel=0.03)
    assert float(std_at(capped, 5.0)) <= 0.5
    assert float(std_at(capped, 5.0)) > float(std_at(capped, 0.0)) > float(
        std_at(capped, np.log(0.2)))
    assert float(jax.grad(lambda s: std_at(capped, s))(0.0)) > 0
    with pytest.raises(ConfigError, match="max_std"):
        PPOConfig(init_std=0.5, max_std=0.3)


def test_the_pull_loss_is_the_weighted_squared_mean_action():
    """ppo_loss adds mean(pull * ||mean action||^2), nothing where the weight is 0 (the
    training it causes: test_filters' calm-pull test)."""
    sizes = {"actor": (3,), "critic": (4,)}
    net = ActorCritic(sizes, 2, (8,), "elu", 0.5)
    params = net.init(jax.random.PRNGKey(0))
    obs = {"actor": jax.random.normal(jax.random.PRNGKey(1), (6, 3)),
           "critic": jnp.ones((6, 4))}
    mean, std = net.mean_std(params, obs["actor"])
    zeros = jnp.zeros(6)
    batch = lambda pull: Transition(obs, mean + 0.1, net.log_prob(mean, std, mean + 0.1),
                                      mean, std, zeros, zeros, zeros, zeros, pull)
    hp = {"clip_eps": 0.2, "value_coef": 1.0, "entropy_coef": 0.0}
    loss = lambda pull: ppo_loss(params, net.init_normalizer(), batch(pull), zeros + 1.0,
                                   zeros, hp, net, False, False)
    (plain, plain_metrics), (pulled, metrics) = loss(zeros), loss(zeros.at[:3].set(2.0))
    expected = 2.0 * float(jnp.sum(jnp.square(mean[:3]))) / 6
    assert float(plain_metrics["loss/pull"]) == 0.0
    np.testing.assert_allclose(float(pulled - plain), expected, rtol=1e-5)
    np.testing.assert_allclose(float(metrics["loss/pull"]), expected, rtol=1e-5)
