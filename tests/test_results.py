"""The results committed under ``docs/results/NAME/`` (tools/publish_results.py) are current:
each names the commit it came from, and the repository's config for its profile is still the
one it was made with (how the work was cut into jobs aside: ``config.EXECUTION_KEYS``)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from paperrepro.config import compose, results_config, to_dict

PUBLISHED = Path(__file__).resolve().parents[1] / "docs" / "results"
NAMES = sorted(p.name for p in PUBLISHED.iterdir() if p.is_dir()) if PUBLISHED.is_dir() else []


def test_the_paper1_run_is_published() -> None:
    assert "paper1" in NAMES, f"no docs/results/paper1 among {NAMES}"


@pytest.mark.parametrize("name", NAMES)
def test_published_results_name_their_commit_and_match_the_config(name: str) -> None:
    folder = PUBLISHED / name
    readme = (folder / "README.md").read_text()
    found = re.search(r"^- Commit: `([0-9a-f]{40})`", readme, re.MULTILINE)
    assert found, f"{folder}/README.md names no commit"
    assert re.search(r"^- Command: `snakemake .+`", readme, re.MULTILINE), readme
    assert re.search(r"^- Wall time: ", readme, re.MULTILINE), readme
    report = folder / "report.md"
    if report.is_file():
        text = report.read_text()
        assert f"Made by this repository's code at commit {found.group(1)}" in text
    else:  # a run published before it finished says so
        assert "Wall time: not finished" in readme, f"{folder}: no report.md"
    recorded = yaml.safe_load((folder / "config.yaml").read_text())
    cfg = compose(profile=recorded["profile"])
    assert results_config(recorded) == results_config(to_dict(cfg)), (
        f"{folder}/config.yaml differs from the repository's profile {recorded['profile']}: "
        "the published results are stale (rerun and publish, or restore the config)"
    )
    for path in folder.glob("models/joint*/epochs*/metrics.json"):
        metrics = json.loads(path.read_text())
        assert metrics["n_repeats"] == cfg.train.n_repeats, path
        assert metrics["epochs"] in cfg.train.epochs, path


def test_the_staleness_check_sees_a_changed_key_but_not_an_execution_key() -> None:
    current = to_dict(compose(profile="paper1"))
    changed = {**current, "train": {**current["train"], "learning_rate": 0.01}}
    assert results_config(changed) != results_config(current)
    recut = {**current, "train": {**current["train"], "folds_per_job": 2}}
    assert results_config(recut) == results_config(current)
    old = {**current, "train": {k: v for k, v in current["train"].items() if k != "folds_per_job"}}
    assert results_config(old) == results_config(current)  # made before the key existed
    # A key added later: a config recorded before it is read at the value that computes what
    # the code did then (ADDED_KEYS), so it is current only while the key keeps that value.
    before = {**current, "datagen": dict(current["datagen"])}
    del before["datagen"]["heading_half_width_deg"]
    whole = {**current, "datagen": {**current["datagen"], "heading_half_width_deg": 180.0}}
    sector = {**current, "datagen": {**current["datagen"], "heading_half_width_deg": 40.0}}
    assert results_config(before) == results_config(whole)
    assert results_config(before) != results_config(sector)
    # Nested keys alike: the planner's MIQP decided from the measured state before its key.
    planner = current["planner"]
    miqp = {k: v for k, v in planner["miqp"].items() if k != "decide_from"}
    older = {**current, "planner": {**planner, "miqp": miqp}}
    as_then = {**current, "planner": {**planner, "miqp": {**miqp, "decide_from": "measured"}}}
    nominal = {**current, "planner": {**planner, "miqp": {**miqp, "decide_from": "nominal"}}}
    assert results_config(older) == results_config(as_then)
    assert results_config(older) != results_config(nominal)
    assert "decide_from" not in older["planner"]["miqp"]  # the input is left as it was


@pytest.mark.parametrize("name", NAMES)
def test_published_links_resolve(name: str) -> None:
    folder = PUBLISHED / name
    for page in folder.glob("*.md"):
        for target in re.findall(r"\]\(([^)#:]+)\)", page.read_text()):
            assert (page.parent / target).exists(), f"{page}: link {target} leads nowhere"
