"""The typed configuration: composition, profiles, overrides and their errors."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import pytest

from paperrepro.apps.walk import parse_args
from paperrepro.config import (
    Config,
    ConfigError,
    DatagenConfig,
    EvalSetup,
    TrainConfig,
    WalkSetup,
    build,
    compose,
    compose_from_snakemake,
    config_yaml,
    eval_setup,
    load_config,
    save_config,
    steps_per_sample_ratio,
    to_dict,
    walk_setup,
)
from paperrepro.paper import SAMPLES_PER_ITERATION

DECISIONS = Path(__file__).resolve().parents[1] / "docs" / "decisions.md"


def test_default_composes_to_typed_config(cfg: Config) -> None:
    assert cfg.exp == "default" and cfg.profile == "default"
    assert cfg.robot.link_lengths == (0.114, 0.1389, 0.2484)
    assert [h.x for h in cfg.robot.hips] == [-0.1536, 0.1536, 0.1536, -0.1536]
    assert isinstance(cfg.planner.qp.zmp_margin, float)
    assert isinstance(cfg.datagen.runs, int) and cfg.datagen.runs == 200  # paper: 400
    assert cfg.eval.goal == (0.0, -0.25) and cfg.eval.stop_distance == 0.15
    assert cfg.eval.stop_rule == "algorithm1"  # Algorithm 1 as printed
    assert compose(["eval.stop_rule=fresh"]).eval.stop_rule == "fresh"
    assert cfg.eval.fold_rule == "fixed" and cfg.train.final_model is False
    final = compose(["eval.fold_rule=all", "train.final_model=true"])
    assert (final.eval.fold_rule, final.train.final_model) == ("all", True)


def test_paper_profile_sets_the_papers_protocol() -> None:
    paper = compose(profile="paper")
    assert paper.exp == "paper"
    assert paper.train.epochs == (100, 500, 1000, 2500, 5000, 7500, 10000)
    assert paper.train.batch_size == 1 and paper.train.n_splits == 4
    assert paper.train.random_state == 1 and paper.datagen.runs == 400


def test_paper1_profile_is_the_paper_profile_with_one_repeat() -> None:
    paper, one = compose(profile="paper"), compose(profile="paper1")
    assert (one.exp, one.profile, one.train.n_repeats) == ("paper1", "paper1", 1)
    assert paper.train.n_repeats == 240
    for group in ("robot", "planner", "sim", "datagen", "eval", "report"):
        assert getattr(one, group) == getattr(paper, group), group
    assert one.train == dataclasses.replace(paper.train, n_repeats=1)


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
        (["planner.miqp.shift_samples=[20,60]"], None, ["shift_samples", "below", "60"]),
        (["robot.joints.0=1"], None, ["robot.joints[0]=1", "a mapping with keys lower"]),
        (["robot.joints.5.lower=0"], None, ["'robot.joints' accepts: 0, 1, 2"]),
        (["sim.gravity.x=1"], None, ["'sim.gravity' has no keys", "sim.gravity=VALUE"]),
        (["robot.link_lengths=[0.1,0.2]"], None, ["link_lengths=[0.1, 0.2]", "3 items"]),
        (["eval.goal=[1,200]"], None, ["eval.goal[1]=200", "a number in [-100, 100]"]),
        (["sim.friction_anchor=1"], None, ["sim.friction_anchor=1", "a boolean"]),
        (["exp=a/b"], None, ["exp='a/b'", "an identifier"]),
        ([], "nope", ["unknown profile 'nope'", "default, paper"]),
        (["robot=nope"], None, ["unknown robot 'nope'", "sprawler"]),
        (["train.epochs=[1"], None, ["cannot parse override", "train.epochs=[1"]),
        (["~train.epochs"], None, ["adding or deleting"]),
        (["sim.actuator=pd_torque"], None, ["sim.physics_hz=180", "pd_torque", ">= 240"]),
        (["eval.heldout_seed=0"], None, ["eval.heldout_seed=0", "datagen.seed=0"]),
        (["eval.fold=4"], None, ["eval.fold=4", "n_repeats = 4"]),
        (["eval.fold_rule=all"], None, ["eval.fold_rule=all", "train.final_model=true"]),
        (["eval.fold_rule=last"], None, ["eval.fold_rule", "'fixed', 'best', 'all'"]),
        (["train.final_model=1"], None, ["train.final_model=1", "a boolean"]),
        (["eval.stop_rule=before"], None, ["eval.stop_rule", "'before'", "'algorithm1', 'fresh'"]),
        # The rules found accepted before and failing later, in a job or in the data.
        (["sim.physics_hz=100"], None, ["sim.physics_hz=100", "multiple", "control_rate_hz=60"]),
        (["planner.gait.control_rate_hz=50"], None, ["sim.physics_hz=180", "control_rate_hz=50"]),
        (["train.batch_size=2"], None, ["train.batch_size=2: expected 1", "only batch size"]),
        (["planner.gait.stride_max=0"], None, ["planner.gait.stride_max=0", "(0, 0.5]"]),
        (
            ["planner.gait.samples_per_iteration=50"],
            None,
            ["unknown key 'planner.gait.samples_per_iteration'", "accepts: control_rate_hz"],
        ),
        (["sim.gravity=0"], None, ["sim.gravity=0", "(0, 20]"]),
        (["robot.joints.1.upper=-2"], None, ["robot.joints[1] (j2)", "lower < upper"]),
        (["datagen.min_distance=2"], None, ["datagen.min_distance=2.0", "max_distance=1.25"]),
        (["eval.fall_height=0.2"], None, ["eval.fall_height=0.2", "hip_height=0.15"]),
        (["planner.miqp.stride_fractions=[]"], None, ["stride_fractions=[]", "one stride"]),
        # 4 folds in jobs of 3: a job of one fold would round otherwise
        (["train.folds_per_job=3"], None, ["train.folds_per_job=3", "a job of one fold of the 4"]),
        (["train.folds_per_job=1"], None, ["train.folds_per_job=1", "[2, 100000] or null"]),
        (["train.checkpoint_minutes=0"], None, ["checkpoint_minutes=0", "(0, 10000] or null"]),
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


def test_yaml_integers_of_float_fields_stay_floats_and_lists_tuples(cfg: Config) -> None:
    assert compose(["sim.physics_hz=240"]).sim.physics_hz == 240.0
    assert type(compose(["sim.physics_hz=240"]).sim.physics_hz) is float
    assert type(cfg.eval.start) is tuple and type(cfg.eval.start[0]) is float  # YAML 0.0
    assert type(cfg.train.epochs) is tuple and type(cfg.train.epochs[0]) is int
    assert type(cfg.robot.hips) is tuple and type(to_dict(cfg)["robot"]["hips"]) is list
    assert to_dict(cfg)["planner"]["gait"]["control_rate_hz"] == 60.0


def test_samples_per_iteration_is_the_papers_constant(cfg: Config) -> None:
    assert SAMPLES_PER_ITERATION == 60
    assert "samples_per_iteration" not in to_dict(cfg)["planner"]["gait"]


def test_float_for_an_integer_and_a_string_for_a_number_are_refused() -> None:
    with pytest.raises(ConfigError, match=r"^train\.seed=1\.0: expected an integer in "):
        compose(["train.seed=1.0"])
    with pytest.raises(ConfigError, match=r"^sim\.gravity='9': expected a number in \(0, 20\]$"):
        compose(["sim.gravity='9'"])


def test_the_first_error_in_schema_order_is_reported(cfg: Config) -> None:
    data = to_dict(cfg)
    data["train"] = {**data["train"], "zz": 1, "seed": -1}
    data["eval"] = {**data["eval"], "trials": 0}
    with pytest.raises(ConfigError, match=r"^unknown key 'train\.zz'; 'train' accepts: backend"):
        build(Config, data)  # train comes before eval, and its unknown key before its fields
    del data["train"]["zz"]
    with pytest.raises(ConfigError, match=r"^train\.seed=-1: expected an integer in \[0, "):
        build(Config, data)
    del data["report"]
    data["train"]["seed"] = 0
    with pytest.raises(ConfigError, match=r"^eval\.trials=0: "):
        build(Config, data)
    data["eval"]["trials"] = 1
    with pytest.raises(
        ConfigError, match=r"^missing key 'report': expected a mapping with keys dpi"
    ):
        build(Config, data)


def test_a_slice_names_its_keys_from_its_path(cfg: Config) -> None:
    data = {**to_dict(cfg.datagen), "runs": 0}
    with pytest.raises(ConfigError, match=r"^datagen\.runs=0: expected an integer in \[1, "):
        build(DatagenConfig, data, "datagen")
    with pytest.raises(ConfigError, match=r"^datagen=3: expected a mapping with keys runs"):
        build(DatagenConfig, 3, "datagen")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("group", "key", "value", "message"),
    [
        ("sim", "physics_hz", 100.0, "sim.physics_hz=100: expected a whole multiple"),
        ("sim", "physics_hz", 150.0, "sim.physics_hz=150: expected a whole multiple"),
        ("eval", "fall_height", 0.15, "eval.fall_height=0.15: expected a height below"),
    ],
)
def test_the_walking_parts_check_the_same_rules(cfg, group, key, value, message) -> None:
    """The workflow's scripts rebuild WalkSetup and EvalSetup: they run the rules too."""
    for cls, part in ((WalkSetup, walk_setup(cfg)), (EvalSetup, eval_setup(cfg))):
        data = to_dict(part)
        data[group][key] = value
        with pytest.raises(ConfigError) as info:
            build(cls, data)
        assert str(info.value).startswith(message)
    assert build(WalkSetup, to_dict(walk_setup(cfg))) == walk_setup(cfg)
    assert build(EvalSetup, to_dict(eval_setup(cfg))) == eval_setup(cfg)


def test_heldout_and_distance_rules_hold_for_the_evaluation_part(cfg: Config) -> None:
    data = to_dict(eval_setup(cfg))
    data["eval"]["heldout_seed"] = data["datagen"]["seed"]
    with pytest.raises(ConfigError, match=r"^eval\.heldout_seed=0: expected a seed other than"):
        build(EvalSetup, data)
    data["eval"]["heldout_pairs"] = 0  # no held-out pairs: the seed does not matter
    assert build(EvalSetup, data).eval.heldout_pairs == 0
    data["datagen"]["min_distance"] = 3.0
    with pytest.raises(ConfigError, match=r"^datagen\.min_distance=3\.0: expected at most"):
        build(EvalSetup, data)


def test_a_pd_torque_world_needs_240_hz_and_a_multiple_of_the_control_rate() -> None:
    assert compose(["sim.actuator=pd_torque", "sim.physics_hz=240"]).sim.physics_hz == 240.0
    with pytest.raises(ConfigError, match=r"^sim\.physics_hz=270: expected a whole multiple"):
        compose(["sim.actuator=pd_torque", "sim.physics_hz=270"])


@pytest.mark.parametrize(
    ("physics_hz", "control_rate_hz", "expected"),
    [
        (180.0, 60.0, 3),
        (240.0, 60.0, 4),
        (100.0, 60.0, None),
        (60.0, 60.0, 1),
        (60.0, 120.0, None),
        (1000.0, 3.0, None),
        (180.0 + 1e-10, 60.0, 3),
    ],
)
def test_the_rate_rule(physics_hz: float, control_rate_hz: float, expected) -> None:
    assert steps_per_sample_ratio(physics_hz, control_rate_hz) == expected


def test_trainer_settings_rebuild_and_replace_with_checks() -> None:
    train = compose(profile="tiny").train
    assert build(TrainConfig, to_dict(train), "train") == train
    assert dataclasses.replace(train, seed=9).seed == 9
    with pytest.raises(ValueError, match="batch_size"):
        dataclasses.replace(train, batch_size=2)  # a direct construction checks as well


def test_walk_options_read_values_as_overrides_do() -> None:
    options, cfg = parse_args(["goal=[1e-1,0]", "start=[0, 0.05]", "trial=2", "models=a b/c"])
    assert options.goal == (0.1, 0.0) and options.start == (0.0, 0.05)
    assert options.trial == 2 and options.models == "a b/c" and options.method == "cm"
    assert options.epochs == 400 and cfg.exp == "default"  # the milestone nearest eval.epochs
    for args, text in [
        (["goal=[0,"], "cannot parse override 'goal=[0,'"),
        (["method=cm,pm"], "override 'method=cm,pm': sweeps are not supported"),
        (["gui=1"], "gui=1: expected a boolean"),
        (["epochs=4.0"], "epochs=4.0: expected an integer in [1, 100000]"),
    ]:
        with pytest.raises(ConfigError) as info:
            parse_args(args)
        assert str(info.value).startswith(text) and "\n" not in str(info.value)


def test_the_scip_trials_setup_replaces_the_solver_and_the_trial_count() -> None:
    cfg = compose()
    setup = eval_setup(cfg, miqp_solver="scip", trials=cfg.eval.scip_trials)
    assert setup.planner.miqp.solver == "scip" and setup.eval.trials == cfg.eval.scip_trials
    assert setup.planner.gait == cfg.planner.gait and setup.eval.seed == cfg.eval.seed
    assert eval_setup(cfg) == EvalSetup(cfg.robot, cfg.planner, cfg.sim, cfg.eval, cfg.datagen)
    with pytest.raises(ConfigError, match=r"planner\.miqp\.solver.*'enumerate'.*'scip'"):
        compose(["planner.miqp.solver=gurobi"])


def test_the_decisions_pages_alternatives_compose(cfg: Config) -> None:
    # docs/decisions.md's one-page table: every override in its last column composes as
    # written (the keys of a cell's one code span together), and every key it names exists.
    table = DECISIONS.read_text().split("## On one page", 1)[1].split("\n## ", 1)[0]
    rows = [row for row in table.splitlines() if row.startswith("| ") and "---" not in row][1:]
    assert len(rows) >= 20
    composed = named = 0
    for row in rows:
        for code in re.findall(r"`([^`]+)`", row.rstrip(" |").rsplit(" | ", 1)[1]):
            words = code.split()
            if all(re.fullmatch(r"[a-z_][a-z0-9_.]*=\S+", word) for word in words):
                compose(words)  # raises ConfigError on a bad one
                composed += 1
            elif re.fullmatch(r"[a-z_]+(\.[a-z0-9_]+)+", code):
                node = cfg
                for part in code.split("."):
                    node = getattr(node, part)  # AttributeError: no such key
                named += 1
    assert composed >= 10 and named >= 5
