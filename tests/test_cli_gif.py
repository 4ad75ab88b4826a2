"""One rule for ``--gif`` across the commands (README, Conventions).

A command that writes into an output folder (``--out DIR``) takes the switch ``--gif/--no-gif``
and writes a fixed file name that its help text names; a command that writes single files
(``fleet --json FILE``) takes ``--gif FILE``.
"""

from __future__ import annotations

import re

import pytest

from cli_run import command_tree, run_cli

#: command -> the fixed GIF names its help must name (folder commands).
FOLDER_COMMANDS = {
    "simulate": ["animation.gif"],
    "terminal": ["schedule.gif", "terminal.gif"],  # terminal.gif: terminal --lifelong
    "demo": ["fleet.gif"],
}
#: commands that write single files given by name.
FILE_COMMANDS = ["fleet"]


def _commands() -> dict[str, object]:
    """Every leaf command of the app by its space-joined path (``vda5050 run``, ...)."""
    return {" ".join(path): cmd for path, cmd in command_tree().items()
            if not isinstance(getattr(cmd, "commands", None), dict)}


def _gif_option(cmd):
    opts = [p for p in cmd.params if "--gif" in getattr(p, "opts", [])]
    return opts[0] if opts else None


def test_every_command_with_gif_is_classified():
    with_gif = {name for name, cmd in _commands().items() if _gif_option(cmd) is not None}
    assert with_gif == set(FOLDER_COMMANDS) | set(FILE_COMMANDS)


@pytest.mark.parametrize("name", sorted(FOLDER_COMMANDS))
def test_folder_commands_take_a_gif_switch_and_name_the_file(name, capsys):
    cmd = _commands()[name]
    assert "--out" in {o for p in cmd.params for o in getattr(p, "opts", [])}
    opt = _gif_option(cmd)
    assert opt.is_flag and opt.secondary_opts == ["--no-gif"]
    for gif in FOLDER_COMMANDS[name]:
        assert gif in opt.help
    code, out, _ = run_cli([name, "--help"], capsys)
    text = " ".join(re.sub(r"[│╭╮╰╯─]", " ", out).split())  # rich boxes wrap long help
    assert code == 0 and "--no-gif" in text
    for gif in FOLDER_COMMANDS[name]:
        assert gif in text


@pytest.mark.parametrize("name", FILE_COMMANDS)
def test_file_commands_take_a_gif_file(name, capsys):
    cmd = _commands()[name]
    opt = _gif_option(cmd)
    assert not opt.is_flag and opt.metavar == "FILE" and opt.secondary_opts == []
    json_opt = [p for p in cmd.params if "--json" in getattr(p, "opts", [])][0]
    assert json_opt.metavar == "FILE"
    code, out, _ = run_cli([name, "--help"], capsys)
    assert code == 0 and re.search(r"--gif\s+FILE", out)


def test_fleet_gif_needs_a_file_name(tmp_path, capsys):
    yaml = tmp_path / "f.yaml"
    yaml.write_text("map: builtin:classic\nagents: []\n")
    code, _, err = run_cli(["fleet", yaml, "--gif"], capsys)  # the switch form is a usage error
    assert code == 2 and "--gif" in err and "Traceback" not in err
    code, _, err = run_cli(["fleet", yaml, "--gif", tmp_path], capsys)  # a folder, not a file
    assert code == 2 and err.startswith("agvplan: error: --gif must end in .gif")

