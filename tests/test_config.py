"""The typed configuration: composition, profiles, overrides and their errors."""

from __future__ import annotations

import math

import pytest

from paperrepro.config import (
    Config,
    ConfigError,
    compose,
    compose_from_snakemake,
    config_yaml,
    load_config,
    save_config,
)


def test_default_composes_to_typed_config(cfg: Config) -> None:
    assert cfg.exp == "default" and cfg.profile == "default"
    assert cfg.robot.link_lengths == (0.114, 0.1389, 0.2484)
    assert [h.x for h in cfg.robot.hips] == [-0.1536, 0.1536, 0.1536, -0.1536]
    assert isinstance(cfg.planner.qp.zmp_margin, float)
    assert isinstance(cfg.datagen.runs, int) and cfg.datagen.runs == 200  # paper: 400
    assert cfg.eval.goal == (0.0, -0.25) and cfg.eval.stop_distance == 0.15


def test_paper_profile_sets_the_papers_protocol() -> None:
    paper = compose(profile="paper")
    assert paper.exp == "paper"
    assert paper.train.epochs == (100, 500, 1000, 2500, 5000, 7500, 10000)
    assert paper.train.batch_size == 1 and paper.train.n_splits == 4
    assert paper.train.random_state == 1 and paper.datagen.runs == 400


def test_overrides_apply_with_types() -> None:
    c = compose(["train.epochs=[100,500]", "datagen.runs=50", "planner.qp.zmp_margin=0.02"])
    assert c.train.epochs == (100, 500) and c.datagen.runs == 50
    assert c.planner.qp.zmp_margin == 0.02
    # An integer where a float is expected is widened, not refused.
    assert compose(["sim.gravity=10"]).sim.gravity == 10.0


def test_group_override_picks_printed_mounting_reading() -> None:
    c = compose(["robot.mounting=printed"])
    assert c.robot.mounting == "printed"


@pytest.mark.parametrize(
    ("overrides", "profile", "must_contain"),
    [
        (["train.foo=1"], None, ["train.foo", "accepts", "epochs"]),
        (["nosuch.key=1"], None, ["nosuch.key", "top level accepts", "train"]),
        (["datagen.runs=many"], None, ["datagen.runs", "'many'", "integer"]),
        (["datagen.runs=2.5"], None, ["datagen.runs", "2.5", "integer"]),
        (["planner.qp.zmp_margin=-0.1"], None, ["planner.qp.zmp_margin", "-0.1", "[0, 0.2]"]),
        (["train.backend=torch"], None, ["train.backend", "'torch'", "'jax', 'tensorflow'"]),
        (["eval.goal=[1,2,3]"], None, ["eval.goal", "2 items"]),
        (["train.epochs=[500,100]"], None, ["train.epochs", "increasing"]),
        (["planner.miqp.shift_samples=[20,60]"], None, ["shift_samples", "below"]),
        (["robot.joints.0=1"], None, ["robot.joints"]),
        ([], "nope", ["unknown profile 'nope'", "default, paper"]),
        (["robot=nope"], None, ["unknown robot 'nope'", "sprawler"]),
        (["train.epochs=[1"], None, ["cannot parse override", "train.epochs=[1"]),
        (["~train.epochs"], None, ["adding or deleting"]),
        (["sim.actuator=pd_torque"], None, ["sim.physics_hz=180", "pd_torque", ">= 240"]),
        (["eval.heldout_seed=0"], None, ["eval.heldout_seed=0", "datagen.seed=0"]),
        (["eval.fold=4"], None, ["eval.fold=4", "n_repeats = 4"]),
    ],
)
def test_bad_input_is_one_line_naming_key_and_accepted(overrides, profile, must_contain) -> None:
    with pytest.raises(ConfigError) as info:
        compose(overrides, profile=profile)
    message = str(info.value)
    assert "\n" not in message
    for part in must_contain:
        assert part in message


def test_snakemake_config_keys_are_checked() -> None:
    with pytest.raises(ConfigError, match="unknown --config key 'profiles'"):
        compose_from_snakemake({"profiles": "paper"})
    with pytest.raises(ConfigError, match="one quoted string"):
        compose_from_snakemake({"overrides": 3})
    c = compose_from_snakemake({"profile": "paper", "overrides": "datagen.runs=7 seed=3"})
    assert (c.exp, c.datagen.runs, c.seed) == ("paper", 7, 3)


def test_saved_config_loads_back_equal(tmp_path, cfg: Config) -> None:
    path = tmp_path / "config.yaml"
    save_config(cfg, path)
    assert load_config(path) == cfg
    assert config_yaml(load_config(path)) == path.read_text()


def test_a_hand_edited_bad_value_is_caught_on_load(tmp_path, cfg: Config) -> None:
    path = tmp_path / "config.yaml"
    path.write_text(config_yaml(cfg).replace("stop_distance: 0.15", "stop_distance: -1"))
    with pytest.raises(ConfigError, match=r"eval\.stop_distance=-1"):
        load_config(path)


def test_non_finite_numbers_are_refused() -> None:
    with pytest.raises(ConfigError, match=r"sim\.gravity"):
        compose(["sim.gravity=nan"])
    assert not math.isnan(compose().sim.gravity)
