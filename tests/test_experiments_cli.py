"""Smoke tests of the cart-pole demo with tiny budgets (outputs and their plumbing, not
quality: the demo's quality targets are measured by `make cartpole-demo` itself and
reported in its metrics.json, see experiments/cartpole/README.md)."""

import json

import pytest

from ressafe_jax.cli import cartpole_demo as demo_cli
from ressafe_jax.config import ConfigError, override
from ressafe_jax.workflows import cartpole_demo

TINY = ["reference.total_env_steps=8192", "dh.total_env_steps=8192",
        "residual.total_env_steps=8192", "eval_episodes=32", "cartpole.episode_length=40",
        "seeds=0,1"]


@pytest.fixture(scope="module")
def tiny_demo(tmp_path_factory):
    root = tmp_path_factory.mktemp("demo")
    metrics = demo_cli.main(["--root", str(root), "--run", "tiny", "--no-progress", *TINY])
    return root, metrics


def test_demo_writes_metrics_figure_and_policies(tiny_demo):
    root, metrics = tiny_demo
    run = root / "tiny"
    saved = json.loads((run / "metrics.json").read_text())
    assert set(saved["sets"]) == {"train", "wide"}
    for set_name in ("train", "wide"):
        for name in ("reference", "dh", "residual"):
            rows = saved["sets"][set_name][name]["per_seed"]
            assert [r["seed"] for r in rows] == [0, 1]
            for r in rows:  # a share of the 32 episodes, not any number in [0, 1]
                assert r["episodes"] == 32
                assert r["safety_rate"] * 32 == pytest.approx(round(r["safety_rate"] * 32))
    # The acceptance table reads the measured sets: the gap target's values are the
    # train set's per-seed gaps, the DH's safety its safety rates.
    train = saved["sets"]["train"]
    assert saved["acceptance"]["action_gap"]["values"] == pytest.approx(
        train["residual_vs_dh_abs_action_gap"]["per_seed"])
    assert saved["acceptance"]["dh_safety_rate"]["values"] == [
        r["safety_rate"] for r in train["dh"]["per_seed"]]
    for name in ("reference", "dh", "residual"):
        assert (run / name / "policies" / "s0").is_dir()
        assert (run / name / "policies" / "s1").is_dir()
        assert saved["stages"][name]["env_steps_per_second"] > 0
    # The acceptance table: one value and one verdict per seed, and all_ok their AND.
    acc = saved["acceptance"]
    for name in cartpole_demo.TARGETS:
        assert len(acc[name]["values"]) == len(acc[name]["ok"]) == 2
    assert acc["all_ok"] == all(all(acc[n]["ok"]) for n in cartpole_demo.TARGETS)
    wide = saved["start_distributions"]["wide"]
    train = saved["start_distributions"]["train"]
    assert wide["init_position"][0] < train["init_position"][0]  # wider than training
    assert (run / "figure.png").stat().st_size > 10_000
    assert metrics["sets"]["train"]["reference"]["per_seed"][0]["episodes"] == 32


def test_resume_reuses_finished_stages(tiny_demo):
    root, _ = tiny_demo
    saved = json.loads((root / "tiny" / "metrics.json").read_text())
    again = demo_cli.main(["--root", str(root), "--run", "tiny", "--resume",
                                "--no-progress", *TINY])
    assert again["sets"]["train"]["residual"] == saved["sets"]["train"]["residual"]
    assert again["stages"] == saved["stages"]


def test_resume_with_a_changed_config_is_refused_naming_the_field(tiny_demo):
    root, _ = tiny_demo
    before = (root / "tiny" / "config.json").read_text()
    with pytest.raises(ConfigError, match="min_norm_weight"):
        demo_cli.main(["--root", str(root), "--run", "tiny", "--resume", "--no-progress",
                            *TINY, "min_norm_weight=0.5"])
    assert (root / "tiny" / "config.json").read_text() == before
    with pytest.raises(ConfigError, match="--resume and --overwrite"):
        demo_cli.main(["--root", str(root), "--run", "tiny", "--resume", "--overwrite",
                            *TINY])


def test_demo_refuses_overrides_that_would_change_nothing(tmp_path, capsys):
    """The stages' PPO seeds are not the demo's (seeds= seeds every stage): setting one
    is an error naming seeds=, in one line, as are the other fields the demo never
    reads in the given setting; nothing is trained or written."""
    for bad, message in ((["reference.seed=11", "dh.seed=12", "residual.seed=13"],
                          r"^reference\.seed: has no effect: seeds= sets every stage's seeds"),
                         (["residual.seed=13"], r"^residual\.seed: .*seeds="),
                         (["dh.lr_schedule=fixed", "dh.desired_kl=0.02"],
                          r"^dh\.desired_kl: has no effect with dh\.lr_schedule=fixed"),
                         (["reference.normalize_obs=false", "reference.obs_std_min=0.1"],
                          r"^reference\.obs_std_min: has no effect"),
                         (["cartpole.precision_cost=0", "cartpole.precision_width=0.2"],
                          r"^cartpole\.precision_width: has no effect")):
        with pytest.raises(ConfigError, match=message) as err:
            demo_cli.main(["--root", str(tmp_path), *bad])
        assert "\n" not in str(err.value)
    assert not any(tmp_path.iterdir())
    # The same values where they do act are accepted.
    from_code = cartpole_demo.CartPoleDemoConfig()
    assert override(from_code, ["dh.lr_schedule=adaptive",
                                                         "dh.desired_kl=0.02"]).dh.desired_kl \
        == 0.02
    assert override(from_code, ["seeds=11,12,13"]).seeds == (11, 12, 13)


def test_demo_rejects_bad_config(tmp_path):
    for bad, field in (("min_norm_weight=-1", "min_norm_weight"), ("not_a_key=3", "not_a_key"),
                       ("dh_random_input_prob=2", "dh_random_input_prob"),
                       ("dh_plane=tilted", "dh_plane"), ("alive_bonus=nan", "alive_bonus"),
                       ("wide_init_position=0.3,0.6", "wide_init_position")):
        with pytest.raises(ConfigError, match=field):
            demo_cli.main(["--root", str(tmp_path), bad])
    assert not any(tmp_path.iterdir())  # refused before any folder was made
