"""The README's command synopses name exactly the flags the parser has."""

import argparse
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[2] / "README.md"


def _synopses() -> dict[str, str]:
    """Each ``socialnav COMMAND ...`` synopsis in the README's code blocks, with the lines that
    continue it (indented under it), by command; the first one of a command counts."""
    out: dict[str, str] = {}
    lines = README.read_text().splitlines()
    in_code = False
    for i, line in enumerate(lines):
        if line.startswith("```"):
            in_code = not in_code
            continue
        m = re.match(r"socialnav ([a-z-]+)\b", line) if in_code else None
        if not m or m.group(1) in out:
            continue
        text = [line]
        for more in lines[i + 1 :]:
            if not more.startswith(" " * 10) or more.startswith("```"):
                break
            text.append(more)
        out[m.group(1)] = " ".join(text)
    return out


def _flags(parser: argparse.ArgumentParser) -> set[str]:
    """Each option's first long name (``--pair-tolerance`` is another name of ``-ms``'s)."""
    names = (
        next((s for s in a.option_strings if s.startswith("--")), None) for a in parser._actions
    )
    return {n for n in names if n is not None and n != "--help"}


def _commands() -> dict[str, argparse.ArgumentParser]:
    from socialnav.cli import _parser

    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


@pytest.mark.parametrize("command", sorted(_commands()))
def test_a_synopsis_names_every_flag_of_its_command_and_no_other(command):
    synopses = _synopses()
    assert command in synopses, f"no `socialnav {command}` synopsis in the README"
    text = synopses[command]
    written = set(re.findall(r"--[a-z][a-z0-9-]*", text))
    flags = _flags(_commands()[command])
    if "pipeline options as for replay" in text:  # live: the replay's pipeline flags too
        written |= flags & set(re.findall(r"--[a-z][a-z0-9-]*", synopses["replay"]))
    assert flags - written == set(), "the parser has flags the README's synopsis misses"
    assert written - flags - {"--ros-args"} == set(), "the README names flags the parser lacks"


def test_the_params_block_lists_every_option_once():
    from socialnav.config import KEYS

    text = README.read_text()
    block = text[text.index("The params file's keys:") :].split("```yaml\n", 1)[1].split("```")[0]
    keys = [m.group(1) for m in re.finditer(r"^([a-z_]+):", block, re.M)]
    assert sorted(keys) == sorted(KEYS)
