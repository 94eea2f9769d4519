"""`rollout_batch`: envs batched over several leading axes (policies x episodes), the
time scan outermost, give what `rollout` gives one policy at a time."""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax.cli import evaluate as evaluate_cli
from ressafe_jax.cli import transfer as transfer_cli
from ressafe_jax.config import ConfigError
from ressafe_jax.envs.cartpole import CartPole
from ressafe_jax.evaluation.rollout import rollout, rollout_batch

GAINS = jnp.asarray([[0.0, 0.0, 0.0, 0.0], [1.0, 2.0, 20.0, 3.0], [-3.0, 0.5, 2.0, -1.0]])
EPISODES, LENGTH = 5, 60


def _act(gain, obs):
    return jnp.tanh(obs["actor"] @ gain)[None]


def test_batched_rollout_over_policies_equals_one_rollout_per_policy():
    env = CartPole()
    key = jax.random.PRNGKey(3)
    state0 = jax.vmap(lambda _: jax.vmap(env.reset)(jax.random.split(key, EPISODES)))(GAINS)
    step = jax.vmap(jax.vmap(env.step))
    policy = lambda obs: jax.vmap(lambda g, o: jax.vmap(lambda oo: _act(g, oo))(o))(GAINS, obs)
    batched = jax.jit(lambda s: rollout_batch(step, policy, s, LENGTH))(state0)
    assert batched["alive"].shape == (LENGTH, len(GAINS), EPISODES)
    for p, gain in enumerate(GAINS):
        alone = rollout(env, lambda obs: _act(gain, obs), key, EPISODES, LENGTH)
        for name in ("alive", "reward"):  # [T, P, E] against [T, E]
            np.testing.assert_allclose(batched[name][:, p], alone[name], rtol=1e-5,
                                       atol=1e-6, err_msg=f"{name}, policy {p}")
        np.testing.assert_array_equal(batched["ended"][p], alone["ended"])
    # The policies differ, so the rows are different trajectories.
    assert not np.allclose(batched["reward"][:, 0], batched["reward"][:, 1])
    # `alive` is 1 up to and including the step an episode ends, then 0.
    alive = np.asarray(batched["alive"])
    assert np.all(np.diff(alive, axis=0) <= 0) and np.all(alive[0] == 1.0)


def test_table_names_tell_checkpoints_of_one_policy_apart():
    from ressafe_jax.evaluation.g1 import markdown_table, table_name

    cond = {"e_pos_l_mm_mean": 1.0, "e_pos_l_mm_std": 0.0, "fall_rate_pct": 0.0,
            "episodes": 2}
    rows = [{"label": "s0 + ref@37", "step": step, "total_env_steps": total,
             "payload": cond, "no_payload": cond} for step, total in ((87, 9.2448e6), (174, None))]
    rows.append({"label": "ref@37 alone", "payload": cond, "no_payload": cond})
    names = [table_name(r) for r in rows]
    assert names == ["s0 + ref@37 (chunk 87, 9.24 M env steps)", "s0 + ref@37 (chunk 174)",
                     "ref@37 alone"]
    table = markdown_table([(n, r) for n, r in zip(names, rows)])
    assert all(f"| {n} |" in table for n in names)


def test_evaluate_and_transfer_refuse_an_existing_out_before_any_work(tmp_path):
    """Nothing the user made is overwritten: an --out that holds results needs --overwrite
    (refused before any policy is loaded)."""
    for name, cli_main in (("results.json", evaluate_cli.main),
                           ("transfer.json", transfer_cli.main)):
        (tmp_path / name).write_text("{}")
        with pytest.raises(FileExistsError, match=f"{name} exists; pass --overwrite"):
            cli_main([str(tmp_path / "nowhere"), "--out", str(tmp_path)])
        assert (tmp_path / name).read_text() == "{}"


def test_reference_split_names_the_general_familys_checkpoints(tmp_path):
    """--reference-split: the general family's unseen test (or train, or all) checkpoints
    without listing them, the catalogue's split (the one Fig. 4 and g1-residual-general
    train and evaluate on); with --reference too, or without the family, refused by name."""
    from ressafe_jax.policies import split_specs
    from ressafe_jax.workflows.generalisation import references

    specs, train, test = references()
    assert evaluate_cli.reference_specs(None, "test") == [specs[i] for i in test]
    assert evaluate_cli.reference_specs(None, "train") == [specs[i] for i in train]
    assert evaluate_cli.reference_specs(None, "all") == specs
    assert set(evaluate_cli.reference_specs(None, "test")).isdisjoint(
        split_specs(Path("experiments/reference/general"))["train"])
    assert evaluate_cli.reference_specs(["a@1"], None) == ["a@1"]
    with pytest.raises(ConfigError, match="--reference-split: .* not both"):
        evaluate_cli.reference_specs(["a@1"], "test")
    with pytest.raises(ConfigError, match="--reference-split: no general checkpoints at"):
        evaluate_cli.reference_specs(None, "test", tmp_path / "none")
    with pytest.raises(SystemExit):
        evaluate_cli.main(["x", "--reference-split", "unseen"])


def test_cpu_runs_many_checkpoints_in_groups_of_one_shape(monkeypatch):
    """On a CPU the filters' evaluation runs 16 checkpoints as programs of 8 (XLA:CPU
    crashes on the one of 16): every group has one shape, and the rows come back in
    order, the padding dropped."""
    from ressafe_jax.evaluation import g1 as E

    shapes = []

    def run_group(refs):  # [P=2, C, K=1]: the reference index per (policy, checkpoint)
        shapes.append(len(refs))
        return {"ref": np.tile(np.asarray(refs, float)[None, :, None], (2, 1, 1))}

    monkeypatch.setattr(E, "CPU_REFERENCE_GROUP", 4)
    out = E._by_reference_groups(run_group, list(range(10)))
    assert shapes == [4, 4, 4]
    np.testing.assert_array_equal(out["ref"][1, :, 0], np.arange(10))
    shapes.clear()
    assert E._by_reference_groups(run_group, [3, 5])["ref"].shape == (2, 2, 1)
    assert shapes == [2]


def test_condition_lists_are_parsed_once_and_refused_by_field():
    """evaluate's and transfer's --conditions and the tasks' --eval-conditions share one
    parser: blanks and spaces dropped, an unknown or empty list refused by its field."""
    from ressafe_jax.evaluation.g1 import parse_conditions

    assert parse_conditions(" payload , no_payload,") == ("payload", "no_payload")
    with pytest.raises(ConfigError, match="--eval-conditions: pushed: expected some of"):
        parse_conditions("payload,pushed", "--eval-conditions")
    with pytest.raises(ConfigError, match="--conditions: none given"):
        parse_conditions(" , ")
    with pytest.raises(ConfigError, match="--conditions: pushed"):
        transfer_cli.main(["policy", "--conditions", "pushed"])
