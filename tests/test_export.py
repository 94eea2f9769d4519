import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax.cli import export as export_cli
from ressafe_jax.deploy import export
from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.networks import ActorCritic, make_inference_fn

OBS, ACT, HIDDEN = 7, 3, (16, 8)
LOW = np.array([-0.5, -1.0, -0.2], np.float32)
HIGH = np.array([0.3, 1.0, 0.2], np.float32)


def _policy_dir(tmp_path, activation: str, normalize_obs: bool = True, seed: int = 0):
    """A policy folder as the trainers write it, with random (not near-zero) actor
    weights and statistics, so that actions spread over and past the bounds.
    Returns (folder, the JAX policy `obs -> action`)."""
    net = ActorCritic({"actor": (OBS,), "critic": (OBS + 2,)}, ACT, HIDDEN, activation, 0.5)
    keys = iter(jax.random.split(jax.random.PRNGKey(seed), 16))
    params = net.init(next(keys))
    actor = jax.tree_util.tree_map(
        lambda x: jax.random.normal(next(keys), x.shape) * 1.5 / np.sqrt(x.shape[0]),
        params["actor"])
    policy = {"actor": actor, "log_std": params["log_std"],
              "normalizer": {"mean": jax.random.normal(next(keys), (OBS,)),
                             "std": jax.random.uniform(next(keys), (OBS,), minval=0.5,
                                                       maxval=2.0)}}
    meta = {"ppo": {"hidden_sizes": list(HIDDEN), "activation": activation,
                    "normalize_obs": normalize_obs, "init_std": 0.5},
            "obs_size": {"actor": [OBS], "critic": [OBS + 2]}, "action_size": ACT,
            "action_low": LOW.tolist(), "action_high": HIGH.tolist(), "label": "tiny"}
    folder = tmp_path / f"policy-{activation}"
    checkpoint.save_policy(folder, 5, policy, meta)
    inference = make_inference_fn(net, normalize_obs, jnp.asarray(LOW), jnp.asarray(HIGH))
    return folder, lambda obs: np.asarray(jax.jit(inference)(policy, {"actor": obs}))


def _obs(n: int = 64) -> np.ndarray:
    return np.random.default_rng(1).normal(0.0, 2.0, (n, OBS)).astype(np.float32)


@pytest.mark.parametrize("activation", ["elu", "relu", "tanh", "swish"])
def test_npz_export_reproduces_the_jax_policy(tmp_path, activation):
    folder, jax_policy = _policy_dir(tmp_path, activation)
    out = export_cli.main([str(folder), "--out", str(tmp_path / "policy.npz")])
    obs = _obs()
    expected = jax_policy(obs)
    got = export.numpy_policy(out)(obs)
    np.testing.assert_allclose(got, expected, atol=1e-5)
    # The clip is exercised from both sides, and some actions lie inside the box.
    assert (expected == LOW).any() and (expected == HIGH).any()
    assert ((expected > LOW) & (expected < HIGH)).any()
    # One observation vector works too.
    np.testing.assert_allclose(export.numpy_policy(out)(obs[0]), expected[0], atol=1e-5)


def test_export_without_normalizer_and_older_step(tmp_path):
    folder, jax_policy = _policy_dir(tmp_path, "elu", normalize_obs=False)
    arrays, meta, step = export.load_arrays(folder)
    assert step == 5 and meta["label"] == "tiny"
    np.testing.assert_array_equal(arrays["obs_std"], np.ones(OBS, np.float32))
    out = export.export(folder, tmp_path / "p.npz", step=5)
    np.testing.assert_allclose(export.numpy_policy(out)(_obs()), jax_policy(_obs()), atol=1e-5)


@pytest.mark.parametrize("activation", ["elu", "swish"])
def test_onnx_export_runs_in_onnxruntime(tmp_path, activation):
    pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    folder, jax_policy = _policy_dir(tmp_path, activation)
    out = export_cli.main([str(folder), "--step", "5", "--out", str(tmp_path / "policy.onnx")])
    session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    obs = _obs()
    (got,) = session.run(["action"], {"obs": obs})
    np.testing.assert_allclose(got, jax_policy(obs), atol=1e-5)
    props = session.get_modelmeta().custom_metadata_map
    assert props["activation"] == activation and props["step"] == "5"


def test_existing_out_is_refused_before_anything_is_read(tmp_path):
    out = tmp_path / "policy.npz"
    out.write_bytes(b"keep me")
    with pytest.raises(FileExistsError, match="policy.npz"):
        export_cli.main([str(tmp_path / "no_such_policy"), "--out", str(out)])
    assert out.read_bytes() == b"keep me"
    folder, _ = _policy_dir(tmp_path, "tanh")
    export_cli.main([str(folder), "--out", str(out), "--overwrite"])
    assert export.read_npz(out)["activation"] == "tanh"


def test_errors_name_the_path_and_field(tmp_path):
    with pytest.raises(export.ExportError, match="policy.pt"):
        export_cli.main([str(tmp_path), "--out", str(tmp_path / "policy.pt")])
    with pytest.raises(checkpoint.CheckpointError, match="no_such_policy"):
        export_cli.main([str(tmp_path / "no_such_policy"), "--out", str(tmp_path / "p.npz")])
    folder, _ = _policy_dir(tmp_path, "relu")
    policy, meta, _ = checkpoint.restore_policy(folder)
    with pytest.raises(export.ExportError, match="ppo.hidden_sizes"):
        export.policy_arrays(policy, {**meta, "ppo": {"activation": "relu"}})
    with pytest.raises(export.ExportError, match="ppo.activation"):
        export.policy_arrays(policy, {**meta, "ppo": {**meta["ppo"], "activation": "gelu"}})
    with pytest.raises(export.ExportError, match=r"Dense_0.kernel .*several vmapped members"):
        stacked = jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), policy)
        export.policy_arrays(stacked, meta)
    with pytest.raises(export.ExportError, match="action_high"):
        export.policy_arrays(policy, {**meta, "action_high": [1.0, 2.0]})
    with pytest.raises(export.ExportError, match="not a policy export"):
        np.savez(tmp_path / "other.npz", x=np.zeros(3))
        export.numpy_policy(tmp_path / "other.npz")


def test_pair_export_computes_the_applied_action_as_the_filter_env_does(tmp_path):
    """`export FILTER --pair`: the committed residual and its Baseline as one graph (and
    .npz) from the two observations to a_applied, equal to the JAX reference, filter and
    clip on random observations; a DH or a missing reference is refused."""
    import jax.numpy as jnp
    import onnxruntime as ort

    from ressafe_jax.policies import load_policy, policy_fn

    folder = "experiments/ressafe/residual-gpu-53M"
    onnx_path = export_cli.main([folder, "--pair", "--out", str(tmp_path / "pair.onnx")])
    npz_path = export_cli.main([folder, "--pair", "--out", str(tmp_path / "pair.npz")])
    f_params, f_meta, _, _ = load_policy(folder)
    r_params, r_meta, _, _ = load_policy("experiments/reference/baseline-m0")
    rng = np.random.default_rng(0)
    ref_obs = rng.normal(size=(5, 158)).astype(np.float32)
    state = rng.normal(size=(5, 93)).astype(np.float32)
    a_ref = np.asarray(policy_fn(r_meta)(r_params, {"actor": jnp.asarray(ref_obs)}))
    delta = np.asarray(policy_fn(f_meta)(f_params,
                                         {"actor": jnp.concatenate([state, a_ref], -1)}))
    applied = np.clip(a_ref + delta, r_meta["action_low"], r_meta["action_high"])
    got = export.numpy_pair(npz_path)(ref_obs, state)
    session = ort.InferenceSession(str(onnx_path))
    names = [o.name for o in session.get_outputs()]
    onnx_out = dict(zip(names, session.run(None, {"reference_obs": ref_obs,
                                                   "filter_state": state})))
    for name, want in (("a_ref", a_ref), ("delta", delta), ("a_applied", applied)):
        np.testing.assert_allclose(got[name], want, atol=2e-5, err_msg=name)
        np.testing.assert_allclose(onnx_out[name], want, atol=2e-5, err_msg=name)
    assert np.abs(delta).max() > 1e-3  # the filter really corrects
    with pytest.raises(export.ExportError, match="g1-residual"):
        export_cli.main(["experiments/ressafe/dh-anchored-gpu-53M", "--pair",
                         "--out", str(tmp_path / "dh.onnx")])
    with pytest.raises(export.ExportError, match="no pair export"):
        export.numpy_pair(tmp_path / "pair.onnx")
