"""The parser and the error handling of ``viscompass.cli.main``: exit codes, one-line messages,
``-q`` anywhere before ``--``."""

from __future__ import annotations

import errno

import pytest

import viscompass.cli as cli
from tests.support.cli import assert_user_error
from viscompass import __version__
from viscompass.errors import ViscompassError


@pytest.fixture
def probe(monkeypatch: pytest.MonkeyPatch) -> list:
    """A ``probe [REST...]`` command added to the real parser: it records what it was given and
    raises ``REST[0]`` when that names an exception below (``user``, ``os``, ``pipe``, ``interrupt``)."""
    seen: list = []
    raises = {
        "user": ViscompassError("the map is from the future"),
        "os": PermissionError(errno.EACCES, "Permission denied", "/nowhere/out.csv"),
        "pipe": BrokenPipeError(),
        "interrupt": KeyboardInterrupt(),
    }

    def run(args, ctx) -> int:
        seen.append((list(args.rest), ctx.quiet))
        if args.rest and args.rest[0] in raises:
            raise raises[args.rest[0]]
        return 7

    real = cli.build_parser

    def build_parser():
        parser = real()
        (sub,) = [a for a in parser._actions if a.dest == "command"]
        command = sub.add_parser("probe")
        command.add_argument("rest", nargs="*")
        command.set_defaults(func=run)
        return parser

    monkeypatch.setattr(cli, "build_parser", build_parser)
    return seen


def test_version(capsys) -> None:
    with pytest.raises(SystemExit) as stop:
        cli.main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"viscompass {__version__}"


@pytest.mark.parametrize(("argv", "phrase"), [([], "required"), (["nonsense"], "invalid choice"), (["map"], "required")])
def test_usage_errors_exit_2_with_the_usage_and_one_error_line(capsys, argv, phrase) -> None:
    with pytest.raises(SystemExit) as stop:
        cli.main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: viscompass") and "Traceback" not in err
    errors = [line for line in err.splitlines() if ": error: " in line]
    assert len(errors) == 1 and phrase in errors[0]


def test_the_command_s_exit_code_is_returned_and_quiet_is_taken_anywhere_before_double_dash(probe) -> None:
    assert cli.main(["probe", "a"]) == 7
    assert cli.main(["probe", "a", "-q"]) == 7
    assert cli.main(["--quiet", "probe"]) == 7
    assert cli.main(["probe", "--", "-q"]) == 7
    assert probe == [(["a"], False), (["a"], True), ([], True), (["-q"], False)]


def test_a_user_error_is_one_line_and_exit_2(probe, capsys) -> None:
    code = cli.main(["probe", "user"])
    assert_user_error(code, capsys.readouterr().err, "the map is from the future")


def test_a_file_system_error_names_the_file_and_the_fix(probe, capsys) -> None:
    code = cli.main(["probe", "os"])
    message = assert_user_error(code, capsys.readouterr().err, "cannot access /nowhere/out.csv", "Permission denied")
    assert message.endswith("check the path and permissions")


def test_a_closed_pipe_is_a_quiet_success(probe, capsys) -> None:
    assert cli.main(["probe", "pipe"]) == 0
    assert capsys.readouterr().err == ""


def test_an_interrupt_exits_130(probe, capsys) -> None:
    assert cli.main(["probe", "interrupt"]) == 130
    assert capsys.readouterr().err == "viscompass: interrupted\n"
