"""Deployable exports of a trained policy (`python -m ressafe_jax.export`,
`cli/export.py`, writes them).

Exports a trained policy for deployment: the deterministic action of one actor
observation, exactly as `ppo.networks.make_inference_fn` computes it,

    action = clip(MLP((obs - mean) / std), action_low, action_high)

with the observation normaliser and the action clip inside the export, so a
robot-side runtime needs neither JAX nor this package. POLICY_DIR is a folder
the trainers write (`<dir>/checkpoints/<step>/` with the orbax items `policy`
and `meta`); --step picks a checkpoint (default: the newest).

  .npz   the arrays (obs_mean, obs_std, kernel_<i>, bias_<i>, action_low,
         action_high) and the activation's name; run it with NumPy alone through
         `numpy_policy(path)`. Needs no extra package.
  .onnx  the same computation as an ONNX graph (input "obs" [batch, obs_size],
         output "action" [batch, action_size], opset 17), built node by node from
         those arrays; needs the `onnx` package (`pip install 'ressafe_jax[export]'`).

A safety filter deploys with its reference (`--pair`, residual filters): one graph
(or .npz) computes what reaches the robot from the two observations a controller has,

    a_ref     = reference(reference_obs)        the tracking policy's observation (158)
    delta     = filter([filter_state, a_ref])   the filter's state: the G1's 93
                                                proprioceptive dims (691 for the
                                                full-state actor), then a_ref
    a_applied = clip(a_ref + delta, base_low, base_high)   the robot's action box

with both normalisers and action clips inside; outputs a_applied, a_ref and delta. Its
metadata names the reference and filter checkpoints, the filter's actor observation and
the rule. `numpy_pair(path)` runs the .npz with NumPy alone. The robot applies a_applied
as the reference's actions are applied (joint targets: envs/g1/tracking.py).

An existing --out file is never replaced unless --overwrite is given.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ressafe_jax import paths, policies
from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.config import PPOConfig

FORMAT_VERSION = 1
FORMATS = (".npz", ".onnx")
ACTIVATIONS = ("elu", "relu", "tanh", "swish")
ONNX_OPSET = 17
ONNX_IR_VERSION = 8  # the IR of opset 17: readable by older runtimes too


class ExportError(ValueError):
    """A policy folder, its meta or an export file is unusable; the message names it."""


# --- the policy as plain arrays ----------------------------------------------------------

def _field(tree: dict, path: str, source: str):
    """tree[a][b]... for path "a.b...", or an error naming the missing field."""
    node = tree
    for i, part in enumerate(path.split(".")):
        if not isinstance(node, dict) or part not in node:
            raise ExportError(f"{source}: missing field {'.'.join(path.split('.')[:i + 1])}")
        node = node[part]
    return node


def policy_arrays(policy: dict, meta: dict, source: str = "policy") -> dict[str, np.ndarray]:
    """The export's arrays from restored policy params and the checkpoint meta.

    policy: {"actor": {"params": {"Dense_<i>": {"kernel", "bias"}}}, "normalizer":
    {"mean", "std"}, ...}; meta: {"ppo": {hidden_sizes, activation, normalize_obs},
    "obs_size": {"actor": [n]}, "action_size", "action_low", "action_high"}.
    Without normalize_obs the statistics are stored as 0 and 1, so that one forward
    function serves both. Shapes are checked layer by layer; errors name the field."""

    ppo = _field(meta, "ppo", source)
    activation = ppo.get("activation", PPOConfig.activation)
    if activation not in ACTIVATIONS:
        raise ExportError(f"{source}: meta field ppo.activation: unknown activation "
                          f"{activation!r} (known: {', '.join(ACTIVATIONS)})")
    hidden = [int(h) for h in _field(meta, "ppo.hidden_sizes", source)]
    obs_size = _actor_obs_size(meta, source)
    action_size = int(_field(meta, "action_size", source))
    out = {"format_version": np.asarray(FORMAT_VERSION),
           "activation": np.asarray(activation)}
    out.update(_layer_arrays(policy, [obs_size, *hidden, action_size], hidden, source))
    if ppo.get("normalize_obs", PPOConfig.normalize_obs):
        out.update(_normalizer_arrays(policy, obs_size, source))
    else:
        out["obs_mean"] = np.zeros(obs_size, np.float32)
        out["obs_std"] = np.ones(obs_size, np.float32)
    out.update(_action_bounds(meta, action_size, source))
    return out


def _actor_obs_size(meta: dict, source: str) -> int:
    obs_shape = tuple(_field(meta, "obs_size.actor", source))
    if len(obs_shape) != 1:
        raise ExportError(f"{source}: meta field obs_size.actor is {list(obs_shape)}; "
                          "only a flat observation vector exports")
    return int(obs_shape[0])


def _layer_arrays(policy: dict, sizes: list[int], hidden: list[int],
                  source: str) -> dict[str, np.ndarray]:
    """{kernel_<i>, bias_<i>} of the actor's Dense layers, each checked against `sizes`
    ([obs, *hidden, action])."""
    layers = _field(policy, "actor.params", source)
    expected = {f"Dense_{i}" for i in range(len(sizes) - 1)}
    if set(layers) != expected:
        raise ExportError(f"{source}: policy field actor.params holds layers "
                          f"{sorted(layers)}, expected {sorted(expected)} for "
                          f"ppo.hidden_sizes {hidden}")
    out = {}
    for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        for name, shape in (("kernel", (n_in, n_out)), ("bias", (n_out,))):
            out[f"{name}_{i}"] = _shaped_array(layers, f"Dense_{i}.{name}", shape, source,
                                               prefix="actor.params.")
    return out


def _normalizer_arrays(policy: dict, obs_size: int, source: str) -> dict[str, np.ndarray]:
    return {f"obs_{name}": _shaped_array(policy, f"normalizer.{name}", (obs_size,), source)
            for name in ("mean", "std")}


def _shaped_array(tree: dict, path: str, shape: tuple, source: str,
                  prefix: str = "") -> np.ndarray:
    """The policy field at `path` as float32, or an error naming it (`prefix` + path) when
    its shape is not `shape`."""
    value = np.asarray(_field(tree, path, source), np.float32)
    if value.shape != shape:
        hint = (" (a checkpoint of several vmapped members? export one member's "
                "policy folder)" if value.shape[1:] == shape else "")
        raise ExportError(f"{source}: policy field {prefix}{path} has shape {value.shape}, "
                          f"expected {shape}{hint}")
    return value


def _action_bounds(meta: dict, action_size: int, source: str) -> dict[str, np.ndarray]:
    out = {}
    for name in ("action_low", "action_high"):
        value = np.asarray(_field(meta, name, source), np.float32)
        try:
            out[name] = np.broadcast_to(value, (action_size,)).copy()
        except ValueError:
            raise ExportError(f"{source}: meta field {name} has shape {value.shape}, "
                              f"expected ({action_size},)") from None
    return out


def load_arrays(policy_dir: str | Path, step: int | None = None) -> tuple[dict, dict, int]:
    """(export arrays, meta, step) of a policy folder's checkpoint (default newest)."""
    policy, meta, step = checkpoint.restore_policy(policy_dir, step)
    return policy_arrays(policy, meta, f"{policy_dir} (step {step})"), meta, step


def _num_layers(arrays: dict) -> int:
    n = 0
    while f"kernel_{n}" in arrays:
        n += 1
    return n


# --- NumPy forward -----------------------------------------------------------------------

def _activation(name: str) -> Callable[[np.ndarray], np.ndarray]:
    """The activations of `ppo.networks.ACTIVATIONS` (flax's definitions) in NumPy;
    the sigmoid as 0.5 (1 + tanh(x / 2)), which cannot overflow."""
    return {"elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0))),
            "relu": lambda x: np.maximum(x, 0),
            "tanh": np.tanh,
            "swish": lambda x: x * (0.5 * (1.0 + np.tanh(0.5 * x)))}[name]


def forward(arrays: dict, obs: np.ndarray) -> np.ndarray:
    """The deterministic, clipped action of `obs` ([obs_size] or [batch, obs_size]),
    in float32 as the JAX policy computes it."""
    act = _activation(str(arrays["activation"]))
    x = (np.asarray(obs, np.float32) - arrays["obs_mean"]) / arrays["obs_std"]
    n = _num_layers(arrays)
    for i in range(n):
        x = x @ arrays[f"kernel_{i}"] + arrays[f"bias_{i}"]
        if i < n - 1:
            x = act(x)
    return np.clip(x, arrays["action_low"], arrays["action_high"])


def read_npz(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of an .npz export, checked for what `forward` needs."""
    path = Path(path)
    if not path.is_file():
        raise ExportError(f"npz export: {path} does not exist")
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    needed = ["format_version", "activation", "obs_mean", "obs_std", "action_low",
              "action_high", "kernel_0", "bias_0"]
    missing = [k for k in needed if k not in arrays]
    if missing:
        raise ExportError(f"npz export: {path} lacks {', '.join(missing)}: not a policy export")
    if int(arrays["format_version"]) != FORMAT_VERSION:
        raise ExportError(f"npz export: {path} has format_version "
                          f"{int(arrays['format_version'])}, this reader knows {FORMAT_VERSION}")
    if str(arrays["activation"]) not in ACTIVATIONS:
        raise ExportError(f"npz export: {path} field activation: unknown "
                          f"{str(arrays['activation'])!r}")
    return arrays


def numpy_policy(npz_path: str | Path) -> Callable[[np.ndarray], np.ndarray]:
    """`policy(obs) -> action` from an .npz export, NumPy only (no JAX needed)."""
    arrays = read_npz(npz_path)
    return lambda obs: forward(arrays, obs)


# --- ONNX --------------------------------------------------------------------------------

def _onnx() -> Any:
    try:
        import onnx  # optional: pip install 'ressafe_jax[export]'
    except ImportError as err:
        raise ExportError(f"ONNX export needs the onnx package ({err}): pip install "
                          "'ressafe_jax[export]', or export to .npz") from None
    return onnx


def _mlp_nodes(onnx, arrays: dict, x: str, out: str, prefix: str = "") -> tuple[list, list]:
    """(nodes, initializers) of one policy's computation from input `x` to `out`: Sub,
    Div, then per layer MatMul, Add and the activation (swish as x * Sigmoid(x)), then
    Max/Min with the per-dimension bounds (ONNX's Clip takes scalar bounds only). Every
    name carries `prefix`, so that two policies share one graph."""
    helper, numpy_helper = onnx.helper, onnx.numpy_helper
    n = _num_layers(arrays)
    names = ["obs_mean", "obs_std", "action_low", "action_high"]
    names += [f"{k}_{i}" for i in range(n) for k in ("kernel", "bias")]
    inits = [numpy_helper.from_array(np.asarray(arrays[k], np.float32), prefix + k)
             for k in names]
    p = lambda name: prefix + name
    nodes = [helper.make_node("Sub", [x, p("obs_mean")], [p("centred")]),
             helper.make_node("Div", [p("centred"), p("obs_std")], [p("x0")])]
    activation, x = str(arrays["activation"]), p("x0")
    for i in range(n):
        nodes += [helper.make_node("MatMul", [x, p(f"kernel_{i}")], [p(f"matmul_{i}")]),
                  helper.make_node("Add", [p(f"matmul_{i}"), p(f"bias_{i}")], [p(f"dense_{i}")])]
        x = p(f"dense_{i}")
        if i < n - 1:
            nodes += _onnx_activation(helper, activation, x, p(f"hidden_{i}"))
            x = p(f"hidden_{i}")
    nodes += [helper.make_node("Max", [x, p("action_low")], [p("above_low")]),
              helper.make_node("Min", [p("above_low"), p("action_high")], [out])]
    return nodes, inits


def _model(onnx, nodes: list, inits: list, inputs: dict, outputs: dict, props: dict):
    """A checked ModelProto of float inputs/outputs {name: size} (a batch axis first)."""
    helper, TensorProto = onnx.helper, onnx.TensorProto
    info = lambda items: [helper.make_tensor_value_info(k, TensorProto.FLOAT, ["batch", n])
                          for k, n in items.items()]
    graph = helper.make_graph(nodes, "ressafe_policy", info(inputs), info(outputs),
                              initializer=inits)
    model = helper.make_model(graph, producer_name="ressafe_jax.export",
                              opset_imports=[helper.make_opsetid("", ONNX_OPSET)])
    model.ir_version = ONNX_IR_VERSION
    helper.set_model_props(model, {k: str(v) for k, v in props.items()})
    onnx.checker.check_model(model)
    return model


def onnx_model(arrays: dict, metadata: dict[str, str] | None = None):
    """The export's computation as an `onnx.ModelProto` (input "obs", output "action";
    `_mlp_nodes`)."""
    onnx = _onnx()
    nodes, inits = _mlp_nodes(onnx, arrays, "obs", "action")
    return _model(onnx, nodes, inits, {"obs": arrays["obs_mean"].shape[0]},
                  {"action": arrays["action_low"].shape[0]},
                  {"activation": str(arrays["activation"]), "format_version": FORMAT_VERSION,
                   **(metadata or {})})


def _onnx_activation(helper, name: str, x: str, out: str) -> list:
    if name == "elu":
        return [helper.make_node("Elu", [x], [out], alpha=1.0)]
    if name == "relu":
        return [helper.make_node("Relu", [x], [out])]
    if name == "tanh":
        return [helper.make_node("Tanh", [x], [out])]
    return [helper.make_node("Sigmoid", [x], [out + "_sigmoid"]),
            helper.make_node("Mul", [x, out + "_sigmoid"], [out])]


# --- a safety filter with its reference ---------------------------------------------------

PAIR_FORMAT_VERSION = 1


def pair_arrays(filter_dir: str | Path, reference: str | None = None,
                step: int | None = None) -> tuple[dict, dict]:
    """(arrays, props) of a residual filter and its reference as one deployable
    computation (`pair_forward`): "reference/<k>" and "filter/<k>" the two policies'
    export arrays, "base_low"/"base_high" the robot's action box (the reference's).
    reference: "DIR[@STEP]" of the reference (default: the one the filter's meta names;
    a filter trained around several needs it). props name both sources and the rule."""
    f_policy, f_meta, f_step = checkpoint.restore_policy(filter_dir, step)
    if f_meta.get("kind") != "g1-residual":
        raise ExportError(f"--pair: {filter_dir} was trained by {f_meta.get('kind')!r}; a "
                          "pair export holds a residual filter (g1-residual) and its reference")
    refs = f_meta.get("task_meta", {}).get("references", [])
    if reference is None and len(refs) != 1:
        raise ExportError(f"--reference: {filter_dir} was trained around {len(refs)} "
                          "reference checkpoints; name the one to export with it")
    spec = reference or f"{paths.locate(refs[0]['path'], filter_dir)}@{refs[0]['step']}"
    r_folder, r_step = policies.parse_spec(spec)
    r_policy, r_meta, r_step = checkpoint.restore_policy(r_folder, r_step)
    ref = policy_arrays(r_policy, r_meta, f"{r_folder} (step {r_step})")
    fil = policy_arrays(f_policy, f_meta, f"{filter_dir} (step {f_step})")
    state_size = fil["obs_mean"].shape[0] - ref["action_low"].shape[0]
    arrays = {**{f"reference/{k}": v for k, v in ref.items()},
              **{f"filter/{k}": v for k, v in fil.items()},
              "base_low": ref["action_low"], "base_high": ref["action_high"],
              "pair_format_version": np.asarray(PAIR_FORMAT_VERSION)}
    props = {"reference": f"{r_folder}@{r_step}", "filter": f"{filter_dir}@{f_step}",
             "actor_obs": f_meta["task_meta"].get("actor_obs", "safety"),
             "filter_state_size": state_size,
             "rule": "a_ref = reference(reference_obs); delta = filter([filter_state, "
                     "a_ref]); a_applied = clip(a_ref + delta, base_low, base_high)"}
    return arrays, props


def _part(arrays: dict, name: str) -> dict:
    return {k[len(name) + 1:]: v for k, v in arrays.items() if k.startswith(name + "/")}


def pair_forward(arrays: dict, reference_obs: np.ndarray, filter_state: np.ndarray) -> dict:
    """The filtered action of a pair export, NumPy only: {"a_ref", "delta", "a_applied"}
    for the reference's observation and the filter's state (its actor observation
    without a_ref: the G1's 93 proprioceptive dims, 186 for the history actor (this
    step's and the last step's), or 691 for the full-state actor)."""
    a_ref = forward(_part(arrays, "reference"), reference_obs)
    delta = forward(_part(arrays, "filter"),
                    np.concatenate([np.asarray(filter_state, np.float32), a_ref], -1))
    return {"a_ref": a_ref, "delta": delta,
            "a_applied": np.clip(a_ref + delta, arrays["base_low"], arrays["base_high"])}


def numpy_pair(npz_path: str | Path) -> Callable[[np.ndarray, np.ndarray], dict]:
    """`filtered(reference_obs, filter_state) -> {"a_ref", "delta", "a_applied"}` from a
    pair export's .npz, NumPy only."""
    path = Path(npz_path)
    if not path.is_file():
        raise ExportError(f"npz export: {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (ValueError, OSError) as err:  # not an .npz (e.g. the ONNX file)
        raise ExportError(f"npz export: {path} is no pair export ({err})") from None
    if int(arrays.get("pair_format_version", -1)) != PAIR_FORMAT_VERSION:
        raise ExportError(f"npz export: {path} is no pair export of format "
                          f"{PAIR_FORMAT_VERSION} (export FILTER --pair writes one)")
    return lambda reference_obs, state: pair_forward(arrays, reference_obs, state)


def pair_onnx_model(arrays: dict, props: dict):
    """A pair export as one ONNX graph: inputs "reference_obs" and "filter_state",
    outputs "a_applied", "a_ref" and "delta" (`pair_forward`)."""
    onnx = _onnx()
    helper = onnx.helper
    ref, fil = _part(arrays, "reference"), _part(arrays, "filter")
    ref_nodes, ref_inits = _mlp_nodes(onnx, ref, "reference_obs", "a_ref", "reference/")
    fil_nodes, fil_inits = _mlp_nodes(onnx, fil, "filter_obs", "delta", "filter/")
    bounds = [onnx.numpy_helper.from_array(np.asarray(arrays[k], np.float32), k)
              for k in ("base_low", "base_high")]
    nodes = [*ref_nodes, helper.make_node("Concat", ["filter_state", "a_ref"], ["filter_obs"],
                                          axis=-1), *fil_nodes,
             helper.make_node("Add", ["a_ref", "delta"], ["unclipped"]),
             helper.make_node("Max", ["unclipped", "base_low"], ["above_base_low"]),
             helper.make_node("Min", ["above_base_low", "base_high"], ["a_applied"])]
    size = ref["action_low"].shape[0]
    return _model(onnx, nodes, [*ref_inits, *fil_inits, *bounds],
                  {"reference_obs": ref["obs_mean"].shape[0],
                   "filter_state": int(props["filter_state_size"])},
                  {"a_applied": size, "a_ref": size, "delta": size},
                  {"pair_format_version": PAIR_FORMAT_VERSION, **props})


# --- writing -----------------------------------------------------------------------------

def _check_out(out: Path, overwrite: bool) -> str:
    """The export format of --out (its suffix); refuses an existing file unless
    overwrite, before anything is read or built."""
    fmt = out.suffix.lower()
    if fmt not in FORMATS:
        raise ExportError(f"--out: {out} must end in {' or '.join(FORMATS)}")
    if out.is_dir():
        raise ExportError(f"--out: {out} is a folder; name the file to write")
    if out.exists() and not overwrite:
        raise FileExistsError(f"--out: {out} exists; pass --overwrite to replace it")
    return fmt


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def export(policy_dir: str | Path, out: str | Path, step: int | None = None,
           overwrite: bool = False, pair: bool = False, reference: str | None = None) -> Path:
    """Writes the policy of `policy_dir` (checkpoint `step`, default newest) to `out`
    (.npz or .onnx, by its suffix), or with `pair` the residual filter there together
    with its reference (`pair_arrays`); returns `out`."""
    out = Path(out)
    fmt = _check_out(out, overwrite)
    if pair:
        arrays, props = pair_arrays(policy_dir, reference, step)
        data = (_npz_bytes(arrays) if fmt == ".npz"
                else pair_onnx_model(arrays, props).SerializeToString())
        _write_atomic(out, data)
        return out
    arrays, meta, step = load_arrays(policy_dir, step)
    if fmt == ".npz":
        _write_atomic(out, _npz_bytes(arrays))
    else:
        props = {"source": str(policy_dir), "step": str(step),
                 "label": str(meta.get("label", Path(policy_dir).name))}
        _write_atomic(out, onnx_model(arrays, props).SerializeToString())
    return out


def _npz_bytes(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()
