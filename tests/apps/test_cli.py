"""``paperrepro``: one command line, its subcommands, and the logging the commands set up."""

from __future__ import annotations

import io
import logging
import sys

import pytest

from paperrepro.io import log_to_stderr


@pytest.mark.parametrize(("args", "got"), [([], "no command"), (["walks"], "command 'walks'")])
def test_no_or_an_unknown_command_is_one_line_saying_what_is_accepted(paperrepro, args, got):
    run = paperrepro(*args, timeout=60)
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr.splitlines() == [
        f"paperrepro: {got}: expected one of run, walk, campaign, cost "
        "(paperrepro COMMAND -h for its options)"
    ]


def test_help_names_every_command(paperrepro) -> None:
    run = paperrepro("--help", timeout=60)
    assert run.returncode == 0 and run.stderr == ""
    for command in ("run", "walk", "campaign", "cost"):
        assert f"\n    paperrepro {command} " in run.stdout


@pytest.fixture
def restore_logging():
    root, package = logging.getLogger(), logging.getLogger("paperrepro")
    handlers, level = list(root.handlers), package.level
    yield
    for handler in root.handlers[:]:
        if handler not in handlers:
            root.removeHandler(handler)
    package.setLevel(level)


def test_log_to_stderr_writes_bare_lines_to_the_current_stderr_once(
    restore_logging, monkeypatch
) -> None:
    log_to_stderr(quiet=("paperrepro.sim.walker",))
    log_to_stderr()  # the second call re-sets quiet on the same handler
    assert sum(type(h).__name__ == "_StderrLines" for h in logging.getLogger().handlers) == 1
    stream = io.StringIO()
    monkeypatch.setattr(sys, "stderr", stream)  # as a workflow script points it at its log
    logging.getLogger("paperrepro.sim.walker").info("cycle %d", 1)
    logging.getLogger("paperrepro.experiments.evaluation").debug("not shown")
    logging.getLogger("elsewhere").info("not shown either")
    logging.getLogger("elsewhere").warning("a warning")
    assert stream.getvalue() == "cycle 1\na warning\n"


def test_quiet_loggers_keep_their_warnings(restore_logging, monkeypatch) -> None:
    log_to_stderr(quiet=("paperrepro.sim",))
    stream = io.StringIO()
    monkeypatch.setattr(sys, "stderr", stream)
    logging.getLogger("paperrepro.sim.walker").info("cycle 1")
    logging.getLogger("paperrepro.sim.world").warning("World: no display")
    logging.getLogger("paperrepro.simulated").info("not under paperrepro.sim")
    logging.getLogger("paperrepro.experiments.evaluation").info("cm trials 1/3: reached")
    assert stream.getvalue() == (
        "World: no display\nnot under paperrepro.sim\ncm trials 1/3: reached\n"
    )
