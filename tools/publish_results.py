"""Copy an experiment's small outputs into the repository: ``python tools/publish_results.py
results/NAME docs/results/NAME --command "snakemake -c2 all --config profile=NAME"
--wall-seconds S [--commit SHA] [--machine TEXT] [--note TEXT]``.

Copies the report, tables, figures (the GIF among them), the resolved ``config.yaml``, the
dataset's ``summary.json`` and every training ``metrics.json`` (``models/joint{j}/epochs{E}/``),
never models, states, runs or walks, and writes ``README.md`` beside them: the commit, the
command, the wall time, the machine and what is there (a run still going or stopped is
published as what it has, and says so: ``--note``). The commit is the one the report names
(``Made by this repository's code at commit ...``); a report made before reports named
their commit gets that line from ``--commit``, and the README says it was added here. The
report's links into the repository are rewritten for its new folder.
``tests/test_results.py`` checks that the published config is the repository's.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
from datetime import UTC, datetime
from pathlib import Path

COMMIT = re.compile(r"Made by this repository's code at commit ([0-9a-f]{40})")
SMALL = ("report.md", "config.yaml", "dataset/summary.json")
FOLDERS = ("tables", "figures")


def _duration(seconds: float) -> str:
    minutes = round(seconds / 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min" if hours else f"{minutes} min"


def _rmse_table(metrics: list[Path], milestones: list[int]) -> list[str]:
    """Held-out RMSE (rad), mean +- sd over folds, per joint and milestone, from metrics.json."""
    cells: dict[tuple[int, int], str] = {}
    for path in metrics:
        record = json.loads(path.read_text())
        rmse = record["test_rmse_rad"]
        cells[record["joint"], record["epochs"]] = f"{rmse['mean']:.4f} +- {rmse['std']:.4f}"
    joints = range(max(12, 1 + max(j for j, _ in cells)))  # the twelve joints, trained or not
    head = "| joint | " + " | ".join(f"{e} epochs" for e in milestones) + " |"
    rows = [
        "Held-out RMSE (rad) per joint, mean +- sd over its folds (`metrics.json`):",
        "",
        head,
        "|---" * (len(milestones) + 1) + "|",
    ]
    for j in joints:
        rows.append(f"| {j} | " + " | ".join(cells.get((j, e), "-") for e in milestones) + " |")
    return rows


def publish(
    results: Path,
    dest: Path,
    command: str,
    wall_seconds: float | None,
    commit: str | None,
    machine: str,
    note: str,
) -> list[str]:
    """Copy and describe; returns the copied files (relative to ``dest``)."""
    if not (results / "config.yaml").is_file():
        raise SystemExit(f"{results}: no config.yaml: expected an experiment's results folder")
    dest.mkdir(parents=True, exist_ok=True)
    copied: list[str] = []
    for rel in SMALL:
        if (results / rel).is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(results / rel, dest / rel)
            copied.append(rel)
    for folder in FOLDERS:
        if (results / folder).is_dir():
            for path in sorted((results / folder).rglob("*")):
                if path.is_file():
                    rel = str(path.relative_to(results))
                    (dest / rel).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(path, dest / rel)
                    copied.append(rel)
    metrics = sorted(results.glob("models/joint*/epochs*/metrics.json"))
    for path in metrics:
        rel = str(path.relative_to(results))
        (dest / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, dest / rel)
        copied.append(rel)

    added = False
    report = dest / "report.md"
    if report.is_file():
        # links to the repository, relative to results/NAME/, one folder deeper here
        text = report.read_text().replace("](../../", "](../../../")
        report.write_text(text)
        named = COMMIT.search(text)
        if named and commit and named.group(1) != commit:
            raise SystemExit(f"{report}: names commit {named.group(1)}, not --commit {commit}")
        if named:
            commit = named.group(1)
        elif commit:
            lines = text.split("\n\n")
            lines.insert(2, f"Made by this repository's code at commit {commit}.")
            report.write_text("\n\n".join(lines))
            added = True
    if not commit or not re.fullmatch(r"[0-9a-f]{40}", commit):
        raise SystemExit(f"--commit {commit!r}: expected the 40-digit commit the run started at")

    joints = sorted({p.parent.parent.name for p in metrics})
    milestones = sorted({int(p.parent.name.removeprefix("epochs")) for p in metrics})
    lines = [
        f"# Results of `{results.name}`",
        "",
        f"- Commit: `{commit}`"
        + (" (named in report.md by tools/publish_results.py)" if added else ""),
        f"- Command: `{command}`, from a clean clone",
        f"- Wall time: {_duration(wall_seconds)} ({wall_seconds:,.0f} s)"
        if wall_seconds is not None
        else "- Wall time: not finished (see the note)",
        f"- Machine: {machine}",
        f"- Published: {datetime.now(UTC):%Y-%m-%d %H:%M} UTC by `tools/publish_results.py`",
        f"- Training metrics: {len(metrics)} `metrics.json` files, {len(joints)} joints, "
        f"milestones {milestones}",
        "",
        "The small outputs only (report, tables, figures, config, dataset summary, training "
        "metrics); the models, states, runs and walks stay in `results/`.",
    ]
    if metrics:
        lines += ["", *_rmse_table(metrics, milestones)]
    if note:
        lines += ["", note]
    (dest / "README.md").write_text("\n".join(lines) + "\n")
    return copied


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("dest", type=Path)
    parser.add_argument("--command", required=True)
    parser.add_argument("--wall-seconds", type=float)
    parser.add_argument("--commit")
    parser.add_argument("--machine", default="2 cores, 24 GiB, no GPU, Python 3.11")
    parser.add_argument("--note", default="")
    args = parser.parse_args(argv)
    copied = publish(
        args.results,
        args.dest,
        args.command,
        args.wall_seconds,
        args.commit,
        args.machine,
        args.note,
    )
    print(f"{len(copied)} files into {args.dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
