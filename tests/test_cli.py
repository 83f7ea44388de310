"""The command line: show and formulas for builder names and TOML files, errors on bad options."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

import routhlab as rl
from routhlab.cli import app

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
runner = CliRunner()


def test_show_builder_with_options():
    res = runner.invoke(app, ["show", "hinged-pair", "--length", "0.005", "--metric", "paper", "--hinge-mass", "0.1"])
    assert res.exit_code == 0, res.output
    assert "hinged_pair" in res.output and "hinge" in res.output and "coordinate inertia" in res.output
    assert rl.models.hinged_pair(length=0.005, metric="paper", hinge_mass=0.1).key in res.output


def test_show_toml_file():
    res = runner.invoke(app, ["show", str(EXAMPLES / "three_link_chain.toml")])
    assert res.exit_code == 0, res.output
    assert "three_link_chain" in res.output and "tip3" in res.output


def test_formulas_json_is_one_document():
    res = runner.invoke(app, ["formulas", "hinged-pair", "--length", "0.005", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["coordinates"] == ["r", "alpha", "beta"]
    assert set(doc["formulas"]) >= {"M", "V", "p", "A", "h", "B", "V_p"}
    assert doc["parameters"] == {"l": 0.005, "m": 1.0, "mu": 1.0}
    # g_νν = m f(r, α, β) of eq. (66)
    assert doc["formulas"]["g_nunu"]["text"] == "2*m*(l**2 + l*r*cos(alpha) + l*r*cos(beta) + r**2)"


def test_formulas_latex():
    res = runner.invoke(app, ["formulas", "chain", "--masses", "1,2", "--lengths", "0.1,0.2", "--latex"])
    assert res.exit_code == 0, res.output
    assert res.output.startswith("M = \\left[\\begin{matrix}")
    assert "V_p = " in res.output


@pytest.mark.parametrize("args, message", [
    (["show", "hinged-pair", "--lenght", "0.1"], "model 'hinged-pair' has no option --lenght"),
    (["show", "hinged-pair", "--length", "-0.1"], "hinged_pair(length=-0.1): length must be > 0"),
    (["show", "rocket"], "unknown model 'rocket'"),
    (["show", "hinged-pair", "--length"], "option --length of model 'hinged-pair' needs a value"),
    (["show", "hinged-pair", "--length", "abc"], "expected a number (got 'abc')"),
    (["show", "missing.toml"], "no such file"),
])
def test_cli_errors(args, message):
    res = runner.invoke(app, args)
    assert res.exit_code == 2
    assert message in " ".join(res.output.split())


def test_console_script_runs():
    out = subprocess.run([sys.executable, "-m", "routhlab.cli", "show", "point-mass"], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert "point_mass" in out.stdout
