"""The PM's joint models: loading, the stacked forward pass, fold choice and stance."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from paperrepro.learning.joint_models import (
    FINAL,
    JointModels,
    ModelFileError,
    choose_folds,
    joint_dir,
    load_joint_models,
)
from paperrepro.learning.model import table4_model
from paperrepro.planning.planner import CrawlPlanner
from paperrepro.robot.model import N_JOINTS
from paperrepro.sim.policies import commanded_stance

EPOCHS = 7


@pytest.fixture(scope="module")
def saved_models(tmp_path_factory) -> tuple[Path, list]:
    """Twelve seeded Table-4 models saved as fold 1 of milestone 7, biases made non-zero."""
    root = tmp_path_factory.mktemp("models")
    rng = np.random.default_rng(3)
    models = []
    for j in range(N_JOINTS):
        model = table4_model(100 + j)
        model.set_weights([w + 0.05 * rng.standard_normal(w.shape) for w in model.get_weights()])
        path = joint_dir(root, j, EPOCHS) / "fold1.keras"
        path.parent.mkdir(parents=True)
        model.save(path)
        models.append(model)
    return root, models


def test_stacked_forward_pass_equals_each_models_predict(saved_models) -> None:
    root, models = saved_models
    pm = load_joint_models(root, EPOCHS, [1] * N_JOINTS)
    x = np.array([[0.0, 0.0, 0.0, -0.25], [0.4, -0.7, -0.2, 0.3], [1.0, 1.0, -1.0, -1.0]])
    expected = np.stack([m.predict(x, verbose=0) for m in models], axis=2)  # (3, 240, 12)
    got = pm.predict(x)
    assert got.shape == (3, 240, 12)
    np.testing.assert_allclose(got, expected, atol=2e-6, rtol=1e-5)
    np.testing.assert_allclose(pm.cycle(x[1, :2], x[1, 2:]), got[1], rtol=0, atol=1e-12)
    assert pm.sources[5].endswith("joint5/epochs7/fold1.keras")


def test_a_missing_model_names_the_joint_and_the_file(saved_models, tmp_path) -> None:
    root, _ = saved_models
    with pytest.raises(ModelFileError) as err:
        load_joint_models(root, EPOCHS, [1] * 11 + [0])
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith("joint 11 (leg4_tibia): no model file ")
    assert "joint11/epochs7/fold0.keras" in message
    damaged = joint_dir(tmp_path, 0, EPOCHS) / "fold1.keras"
    damaged.parent.mkdir(parents=True)
    damaged.write_bytes(b"not a zip")
    with pytest.raises(ModelFileError, match=r"^joint 0 \(leg1_coxa\): unreadable model file"):
        load_joint_models(tmp_path, EPOCHS, [1] * N_JOINTS)


def test_a_truncated_or_damaged_model_file_is_one_clear_line(saved_models, tmp_path) -> None:
    root, _ = saved_models
    real = (joint_dir(root, 0, EPOCHS) / "fold1.keras").read_bytes()
    truncated = bytearray(real[: len(real) // 2])  # a copy cut off mid-write
    flipped = bytearray(real)  # bit rot inside the weights, the zip structure intact
    with zipfile.ZipFile(io.BytesIO(real)) as archive:
        info = archive.getinfo("model.weights.h5")
    offset = (
        info.header_offset + 30 + len(info.filename) + len(info.extra) + info.compress_size // 2
    )
    flipped[offset] ^= 0xFF
    for content, text in (
        (truncated, "not a zip archive, truncated or damaged"),
        (flipped, "model.weights.h5 fails its CRC check"),
    ):
        for j in range(N_JOINTS):
            path = joint_dir(tmp_path, j, EPOCHS) / "fold1.keras"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(real if j else bytes(content))
        with pytest.raises(ModelFileError) as err:
            load_joint_models(tmp_path, EPOCHS, [1] * N_JOINTS)
        message = str(err.value)
        assert "\n" not in message and "File not found" not in message
        assert message.startswith(f"joint 0 (leg1_coxa): unreadable model file {tmp_path}")
        assert text in message and "expected the complete .keras archive of fold 1" in message
    (joint_dir(tmp_path, 0, EPOCHS) / "fold1.keras").write_bytes(real)
    assert load_joint_models(tmp_path, EPOCHS, [1] * N_JOINTS).W1.shape == (12, 4, 16)


def test_bad_inputs_are_refused(saved_models) -> None:
    root, _ = saved_models
    pm = load_joint_models(root, EPOCHS, [1] * N_JOINTS)
    with pytest.raises(ValueError, match=r"inputs of shape \(4,\): expected \(b, 4\)"):
        pm.predict(np.zeros(4))
    with pytest.raises(ValueError, match="11 joint models: expected 12"):
        JointModels.from_weights([[]] * 11, [""] * 11)


def test_fold_rule_all_loads_each_joints_final_model(saved_models, tmp_path) -> None:
    root, _ = saved_models
    for j in range(N_JOINTS):
        src = joint_dir(root, j, EPOCHS) / "fold1.keras"
        joint_dir(tmp_path, j, EPOCHS).mkdir(parents=True)
        (joint_dir(tmp_path, j, EPOCHS) / "final.keras").write_bytes(src.read_bytes())
    pm = load_joint_models(tmp_path, EPOCHS, choose_folds(tmp_path, EPOCHS, "all", 0))
    assert pm.sources[5].endswith("joint5/epochs7/final.keras")
    assert np.array_equal(pm.W3, load_joint_models(root, EPOCHS, [1] * N_JOINTS).W3)
    (joint_dir(tmp_path, 4, EPOCHS) / "final.keras").unlink()
    with pytest.raises(ModelFileError, match=r"^joint 4 .*final\.keras: expected the final model"):
        load_joint_models(tmp_path, EPOCHS, [FINAL] * N_JOINTS)


def test_fold_rule_best_takes_each_joints_lowest_test_rmse(tmp_path) -> None:
    best = []
    for j in range(N_JOINTS):
        rmse = np.roll([0.3, 0.1, 0.2, 0.4], j)
        best.append(int(np.argmin(rmse)))
        path = joint_dir(tmp_path, j, EPOCHS) / "metrics.json"
        path.parent.mkdir(parents=True)
        path.write_text(json.dumps({"folds": [{"test_rmse_rad": r} for r in rmse]}))
    assert choose_folds(tmp_path, EPOCHS, "best", 0) == tuple(best)
    assert best[:4] == [1, 2, 3, 0]
    assert choose_folds(tmp_path, EPOCHS, "fixed", 2) == (2,) * N_JOINTS
    assert choose_folds(tmp_path, EPOCHS, "all", 2) == (FINAL,) * N_JOINTS
    with pytest.raises(ValueError, match="fold rule 'last': expected 'fixed', 'best' or 'all'"):
        choose_folds(tmp_path, EPOCHS, "last", 0)
    (joint_dir(tmp_path, 3, EPOCHS) / "metrics.json").unlink()
    with pytest.raises(ModelFileError, match=r"^joint 3 \(leg2_coxa\): no metrics file"):
        choose_folds(tmp_path, EPOCHS, "best", 0)


def test_commanded_stance_finds_the_planners_swing_legs(cfg, model, robot) -> None:
    stance = robot.stance
    held = np.tile(stance.angles, (240, 1))
    assert commanded_stance(model, held, cfg.planner.gait.swing_height).all()
    planner = CrawlPlanner(cfg.planner, robot, cfg.sim.gravity)
    feet = stance.offsets.copy()
    pose = np.r_[0.0, 0.0, stance.body_height, 0.0, 0.0, 0.0]
    plan = planner.plan_cycle(pose, stance.angles, np.zeros(3), feet, np.array([0.0, -0.25]))
    inferred = commanded_stance(model, plan.joint_targets, cfg.planner.gait.swing_height)
    # Each leg swings once, and the inferred swing lies inside the planned one.
    assert np.all((~inferred).sum(axis=0) > 0)
    assert not np.any(~inferred & plan.stance)
    assert (inferred != plan.stance).mean() < 0.1
