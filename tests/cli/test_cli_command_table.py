"""The command table of cli/app.py: ``meshseq --help`` lists it without importing a command module, a run
imports the module of its command only, and the table's help lines are the modules' own."""

from __future__ import annotations

import importlib
import subprocess
import sys

import typer
import typer.main

from meshseq.cli import app as cli_app


def _run(code: str) -> list[str]:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout.strip().splitlines()[-1].split(",")


def test_table_matches_the_modules():
    seen = {}
    for module in cli_app.COMMAND_MODULES:
        one = typer.Typer()
        one.callback()(lambda: None)
        importlib.import_module(f"meshseq.cli.{module}").register(one)
        for name, cmd in typer.main.get_command(one).commands.items():
            seen[name] = (module, " ".join((cmd.help or "").split("\n\n")[0].split()))
    assert sorted(seen) == sorted(cli_app.COMMANDS)  # the same commands
    for name, (module, help_line) in cli_app.COMMANDS.items():
        assert seen[name] == (module, help_line), name


_MODULES = "print(','.join(sorted(m for m in sys.modules if m.startswith(('meshseq.cli.cmd_', 'meshseq.spacetime', 'meshseq.advanced', 'meshseq.correspond', 'meshseq.render')))) or '-')"


def test_help_imports_no_command_module():
    code = ("import sys, contextlib, io\nfrom meshseq.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()) as out:\n    assert main(['--help']) == 0\n"
            "assert 'correspond' in out.getvalue() and 'footprints' in out.getvalue()\n" + _MODULES)
    assert _run(code) == ["-"]


def test_a_run_imports_its_command_module_only(tmp_path):
    code = ("import sys, contextlib, io\nfrom meshseq.cli import main\n"
            f"with contextlib.redirect_stdout(io.StringIO()):\n    assert main(['example', 'twist_bar', '-o', {str(tmp_path / 'b.npz')!r}]) == 0\n"
            + _MODULES)
    assert _run(code) == ["meshseq.cli.cmd_example", "meshseq.cli.cmd_io", "meshseq.render", "meshseq.render.camera",
                          "meshseq.render.output", "meshseq.render.scene"]  # cmd_example takes parse_param from cmd_io


def test_unknown_command_is_one_error_line(capsys):
    assert cli_app.main(["nosuch"]) == 2
    assert capsys.readouterr().err.strip() == "error: No such command 'nosuch'."
