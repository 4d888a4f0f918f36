"""The one parser of the command lines: ``KEY=VALUE`` arguments, read like Hydra overrides.

A command's own options are a frozen pydantic dataclass (:class:`~paperrepro.apps.walk.
WalkOptions`, :class:`~paperrepro.apps.campaign.CampaignOptions`) checked by the config's
:func:`~paperrepro.config.build`, in the config's units (m, s, rad); every other argument is
a Hydra override of the experiment's config. Every bad argument is a :class:`ConfigError`
with one line, ``KEY=VALUE: what was expected``.
"""

from __future__ import annotations

import sys
import typing
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

from paperrepro.config import Config, ConfigError, build, compose, override_value

T = TypeVar("T")


def split(argv: Sequence[str], options: type | None = None) -> tuple[dict[str, Any], list[str]]:
    """``argv`` as (this command's own values by key, the config overrides in order).

    A value is typed by Hydra's grammar, as an override is (``[1e-1,0]`` is two numbers),
    except for a text option (annotated ``str``, e.g. a path), which is kept as given.
    """
    hints = typing.get_type_hints(options) if options is not None else {}
    own: dict[str, Any] = {}
    overrides = []
    for arg in argv:
        key, sep, value = arg.partition("=")
        if not sep:
            raise ConfigError(f"argument '{arg}': expected KEY=VALUE")
        if key in hints:
            own[key] = value if hints[key] is str else override_value(arg)
        else:
            overrides.append(arg)
    return own, overrides


def parse(
    argv: Sequence[str], options: type[T], defaults: Callable[[Config], Mapping[str, Any]]
) -> tuple[T, Config, list[str]]:
    """The options (``defaults(cfg)`` updated by the arguments), the composed config, and
    the overrides it was composed with."""
    own, overrides = split(argv, options)
    cfg = compose(overrides)
    return build(options, {**defaults(cfg), **own}), cfg, overrides


def usage(doc: str, options: type | None = None, defaults: bool = True) -> str:
    """A command's ``-h`` text: its module docstring, then its own options from the
    dataclass's field descriptions (and defaults, unless the config gives them)."""
    text = doc.strip()
    if options is None:
        return text
    fields = options.__pydantic_fields__
    width = max(len(name) for name in fields)
    lines = []
    for name, info in fields.items():
        default = f" (default {info.default})" if defaults and not info.is_required() else ""
        lines.append(f"  {name:<{width}}  {info.description}{default}")
    return text + "\n\noptions:\n" + "\n".join(lines)


def help_asked(argv: Sequence[str]) -> bool:
    """Whether ``-h`` or ``--help`` is among the arguments (those before a ``--``, which
    belong to the command rather than to a program it runs)."""
    own = argv[: argv.index("--")] if "--" in argv else argv
    return any(arg in ("-h", "--help") for arg in own)


def refuse(prog: str, exc: Exception) -> int:
    """Bad input: one line ``prog: message`` on stderr, and exit code 2."""
    print(f"{prog}: {exc}", file=sys.stderr)
    return 2
