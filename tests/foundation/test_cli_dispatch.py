"""`vag COMMAND ...` builds only that command's part of the application: the same CLI."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from vag.cli.main import COMMAND_MODULES, _application, _modules_for, app

runner = CliRunner()


@pytest.mark.parametrize(("args", "modules"), [
    (["process", "S.h5", "--no-report"], ("process",)),
    (["-v", "--debug", "import", "x.csv"], ("import_",)),
    (["model", "bifurcation", "--help"], ("model",)),
    (["--help"], COMMAND_MODULES),
    (["--debug", "--help", "process"], COMMAND_MODULES),
    (["--version"], COMMAND_MODULES),
    ([], COMMAND_MODULES),
    (["proces", "S.h5"], COMMAND_MODULES),  # mistyped: the full list to suggest from
    (["import_"], COMMAND_MODULES),  # a module's name is no command
])
def test_the_command_named_alone_or_all(args, modules):
    assert _modules_for(args) == modules


@pytest.mark.parametrize("module", COMMAND_MODULES)
@pytest.mark.parametrize("extra", [["--help"], ["--no-such-option"]])
def test_one_command_behaves_as_in_the_whole_application(module, extra):
    args = [module.rstrip("_"), *extra]
    alone, whole = runner.invoke(_application((module,)), args), runner.invoke(app, args)
    assert (alone.exit_code, alone.output) == (whole.exit_code, whole.output)
    assert alone.output
