"""What ``hybrid --help`` and ``hybrid --version`` show a new user.

* Every option and positional argument of every subcommand has a help text, and no help
  text (nor a description) carries reStructuredText markup from a docstring (``literal``,
  :mod:`x`, `link`_): argparse prints it as it is.
* ``hybrid --version`` prints the version the package metadata is built with
  (pyproject.toml reads hybrid.__version__: one home).
"""
import argparse
import re

import pytest

import hybrid
from hybrid import cli

#: reStructuredText that argparse would print literally: ``literal``, a role (:mod:`x`),
#: an interpreted or linked `text`, **strong**
RST = re.compile(r"``|:[a-z]+:`|`[^`]*`_?|\*\*")


def _parsers(parser, name="hybrid"):
    """(command name, parser) of the program and of every subcommand, depth first."""
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub, p in action.choices.items():
                yield from _parsers(p, f"{name} {sub}")


def _texts(parser):
    """(what, text) of the parser's description and of each of its arguments' help."""
    yield "description", parser.description or ""
    for action in parser._actions:
        what = "/".join(action.option_strings) or action.dest
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:
                yield f"command {choice.dest}", choice.help
        else:
            yield what, action.help


def test_every_argument_has_help_without_rst_markup():
    walked = list(_parsers(cli.build_parser()))
    assert len(walked) > 10                               # the program and its commands
    missing, markup = [], []
    for name, parser in walked:
        for what, text in _texts(parser):
            if what != "description" and not (text or "").strip():
                missing.append(f"{name} {what}")
            if text and RST.search(text):
                markup.append(f"{name} {what}: {text!r}")
        markup += [f"{name} --help: {m.group()!r}" for m in RST.finditer(parser.format_help())]
    assert not missing, "arguments without a help text: " + ", ".join(missing)
    assert not markup, "reStructuredText in the help: " + "; ".join(markup)


def test_the_rst_detector_sees_docstring_markup():
    """The check above can fail: the markup of this module's docstrings is caught."""
    assert RST.search("Command line: ``hybrid run``") and RST.search("see :mod:`hybrid.cli`")
    assert not RST.search("a results folder (default results/<case>-model<N>), 5%")


def test_version_is_the_package_metadata(capsys):
    from setuptools.config.pyprojecttoml import read_configuration
    built = read_configuration(cli.Path(__file__).parents[1] / "pyproject.toml")
    assert built["project"]["version"] == hybrid.__version__   # what an install records
    with pytest.raises(SystemExit) as stop:
        cli.main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"hybrid {hybrid.__version__}"


def test_ctrl_c_while_the_command_line_is_read_is_one_line_and_exit_130(monkeypatch, capsys):
    """A Ctrl-C that lands while argparse builds the parser or reads sys.argv (before any
    command began) ends with one line and exit 130, never a traceback."""
    def interrupted():
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert cli.main(["run", "cases/quick.toml"]) == cli.EXIT_INTERRUPTED
    err = capsys.readouterr().err
    assert "interrupted while reading the command line" in err and "Traceback" not in err
