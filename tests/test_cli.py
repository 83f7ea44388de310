"""The command line: show and formulas for builder names and TOML files, errors on bad options."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

import routhlab as rl
from routhlab.cli import app
from conftest import envelope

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
    doc = envelope(res.stdout, "formulas")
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
    # the session-11 tally: an empty entry used to be dropped silently (masses 1,,1 became [1, 1])
    (["show", "chain", "--masses", "1,,1", "--lengths", "0.1,0.1,0.1"], "'1,,1' has an empty entry between ','s"),
    (["equilibria", "hinged-pair", "--radius", "1", "--lock", "alpha+beta+"], "a term of the combination is empty"),
    (["equilibria", "hinged-pair", "--radius", "1", "--lock", "alpha++beta"], "a term of the combination is empty"),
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


def test_equilibria_json_fields():
    res = runner.invoke(app, ["equilibria", "hinged-pair", "--length", "0.005", "--metric", "paper", "--radius", "1",
                              "--json"])
    assert res.exit_code == 0, res.output
    doc = envelope(res.stdout, "equilibria")          # DESIGN.md §6: a list of objects
    need = {"family", "x", "orbital_rate", "momentum", "hessian_eigenvalues", "spectrum", "metric_rank", "verdict",
            "reason"}
    assert all(need <= set(d) for d in doc)
    fams = {d["family"] for d in doc}
    assert fams == {"x1", "x2", "x3", "x4", "x5"}
    x2 = [d for d in doc if d["family"] == "x2"][0]
    assert x2["verdict"] == "nonlinearly stable" and x2["metric_rank"] == 3
    assert all(len(s) == 2 for s in x2["spectrum"])
    assert abs(x2["orbital_rate"] - 1.0000375009) < 1e-9


def test_equilibria_table_and_errors():
    res = runner.invoke(app, ["equilibria", "hinged-pair", "--radius", "1", "--lock", "hinge"])
    assert res.exit_code == 0, res.output
    assert "singular chart" in res.output and "locked (hinge): nonlinearly stable" in " ".join(res.output.split())
    res = runner.invoke(app, ["equilibria", "hinged-pair", "--length", "0.1", "--radius", "0.05"])
    assert res.exit_code == 2 and "no circular orbit exists" in " ".join(res.output.split())
    res = runner.invoke(app, ["equilibria", "hinged-pair"])
    assert res.exit_code == 2 and "exactly one of --radius" in res.output


@pytest.mark.parametrize("columns", [None, "80", "50"])
def test_tables_are_not_cut_off_in_a_pipe(columns):
    """Issue 14: in an 80-column non-terminal the verdicts ended in "degener…". Now every cell is
    whole: wide output in a pipe, and cells folded onto the next line at any COLUMNS."""
    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"} | ({"COLUMNS": columns} if columns else {})
    out = subprocess.run([sys.executable, "-m", "routhlab.cli", "equilibria", "hinged-pair", "--metric", "paper",
                          "--radius", "1"], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "…" not in out.stdout
    text = "".join(ch for ch in out.stdout if ch not in "│┃ \n")
    assert "degenerate" in text and "nonlinearlystable" in text     # folded cells read whole, row by row


def test_continue_command(tmp_path):
    out = tmp_path / "c.csv"
    res = runner.invoke(app, ["continue", "hinged-pair", "--metric", "paper", "--param", "length", "--from", "0.005",
                              "--to", "0.01", "--steps", "10", "--equilibrium", "x2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert out.read_text().splitlines()[0] == "equilibrium,length,r,alpha,beta,orbital_rate,momentum,verdict"
    res = runner.invoke(app, ["continue", "hinged-pair", "--param", "colour", "--from", "0", "--to", "1"])
    assert res.exit_code == 2 and "unknown parameter" in " ".join(res.output.split())


def test_simulate_and_plot(tmp_path):
    out = tmp_path / "run.nc"
    args = ["simulate", "hinged-pair", "--metric", "paper", "--x0", "1,0,3.141592653589793", "--xdot0", "0,0.01,-0.01",
            "--nu-dot0", "1.0000375", "--t-end", "1", "--dt", "0.01", "--method", "composition4", "--out", str(out)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "completed 100 steps" in res.output and out.is_file()
    res = runner.invoke(app, args + ["--resume"])
    assert res.exit_code == 0, res.output
    png = tmp_path / "run.png"
    res = runner.invoke(app, ["plot", str(out), "--out", str(png)])
    assert res.exit_code == 0, res.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    res = runner.invoke(app, ["simulate", "hinged-pair", "--x0", "1,0", "--xdot0", "0,0,0", "--nu-dot0", "1",
                              "--t-end", "1", "--dt", "0.1", "--out", str(tmp_path / "bad.nc")])
    assert res.exit_code == 2 and "x0 must have 3 entries" in " ".join(res.output.split())


def test_analyze_command(tmp_path):
    res = runner.invoke(app, ["analyze", "dumbbell", "--length", "0.01", "--out", str(tmp_path), "--orbits", "0.5"])
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "analysis.json").read_text())
    assert {e["verdict"] for e in doc["equilibria"]} == {"nonlinearly stable", "unstable"}
    res = runner.invoke(app, ["analyze", "dumbbell", "--length", "0.01", "--out", str(tmp_path / "j"), "--orbits",
                              "0.5", "--json"])
    got = envelope(res.stdout, "analyze")
    assert [e["verdict"] for e in got["equilibria"]] == [e["verdict"] for e in doc["equilibria"]]
    assert got["out"] == str(tmp_path / "j")


def test_every_command_answers_json_in_one_envelope(tmp_path, monkeypatch):
    """Issue 14: --json on every command gives one envelope {routhlab_version, schema, command, argv,
    result} (docs/cli.md), strict JSON (complex numbers as [re, im], non-finite numbers as "inf",
    "-inf", "nan"); an error under --json is an envelope too (result null, error), with the exit code.
    formulas, equilibria, normal-form, control lqr and control transfer are checked where their
    results are (test_cli, test_normalform, test_control, test_transfer); analyze above."""
    import numpy as np
    got = envelope(runner.invoke(app, ["models", "--json"]).stdout, "models")
    assert {b["name"] for b in got["builders"]} == {n.replace("_", "-") for n in rl.models.BUILDERS}
    hp = next(b for b in got["builders"] if b["name"] == "hinged-pair")
    assert {"option": "--hinge-mass", "keyword": "hinge_mass", "default": "0.0"} in hp["options"]
    got = envelope(runner.invoke(app, ["show", "hinged-pair", "--hinge-mass", "0.1", "--json"]).stdout, "show")
    assert got["coordinates"] == ["r", "alpha", "beta"] and got["key"] == rl.models.hinged_pair(hinge_mass=0.1).key
    assert rl.Model.from_data(got["model"]).key == got["key"]
    res = runner.invoke(app, ["continue", "hinged-pair", "--metric", "paper", "--param", "length", "--from", "0.005",
                              "--to", "0.01", "--steps", "10", "--equilibrium", "x2", "--json"])
    got = envelope(res.stdout, "continue")
    assert got["parameter"] == "length" and got["branches"][0]["equilibrium"] == "x2"
    run = tmp_path / "run.nc"
    args = ["simulate", "hinged-pair", "--metric", "paper", "--x0", "1,0,3.141592653589793", "--xdot0", "0,0.01,-0.01",
            "--nu-dot0", "1.0000375", "--t-end", "1", "--dt", "0.01", "--out", str(run), "--json"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    got = envelope(res.stdout, "simulate")
    tr = rl.load_trajectory(run)
    assert got["status"] == "ok" and got["saved_states"] == 101 and got["steps_done"] == 100
    np.testing.assert_array_equal(got["final"]["x"], tr.x[-1])
    assert got["energy_error"] == pytest.approx(float(abs(tr.energy - tr.energy[0]).max() / abs(tr.energy[0])))
    got = envelope(runner.invoke(app, ["plot", str(run), "--out", str(tmp_path / "r.png"), "--json"]).stdout, "plot")
    assert got == {"wrote": str(tmp_path / "r.png"), "kind": "trajectory"}
    res = runner.invoke(app, ["sweep", "hinged-pair", "--hinge-mass", "0.1", "--param", "hinge_mass=0.05,0.1",
                              "--scheduler", "serial", "--out", str(tmp_path / "a.nc"), "--json"])
    got = envelope(res.stdout, "sweep")
    assert got["points"] == 2 and got["params"] == {"hinge_mass": [0.05, 0.1]} and got["chunks"] >= 1
    # reproduce: its computation is test_report's; here the command's envelope around it
    import routhlab.report as report

    def fake(out, quick, progress):
        (out / "report.md").parent.mkdir(parents=True, exist_ok=True)
        (out / "report.md").write_text("x")
        return {"errata": [{"statement": "s", "agrees": False, "value": float("inf")}]}
    monkeypatch.setattr(report, "reproduce", fake)
    got = envelope(runner.invoke(app, ["reproduce", "sanyal2004", "--out", str(tmp_path / "rep"), "--quick",
                                       "--json"]).stdout, "reproduce")
    assert got["files"] == ["report.md"] and got["paper_wrong"] == 1 and got["errata"][0]["value"] == "inf"
    # an error: an envelope with result null, the message, the exit code
    res = runner.invoke(app, ["equilibria", "hinged-pair", "--json"])
    assert res.exit_code == 2
    doc = json.loads(res.stdout)
    assert doc["result"] is None and "exactly one of --radius" in doc["error"] and doc["command"] == "equilibria"
    # a usage error (a missing option) under --json: an envelope too (found by review)
    res = subprocess.run([sys.executable, "-m", "routhlab.cli", "simulate", "hinged-pair", "--json"],
                         capture_output=True, text=True, timeout=300)
    doc = json.loads(res.stdout)
    assert res.returncode == 2 and doc["result"] is None and "Missing option '--x0'" in doc["error"]
    assert doc["command"] == "simulate"
    # any other click error, and an abort, under --json: an envelope, never a traceback (second review)
    import routhlab.cli as cli_mod
    try:
        from typer._click import exceptions as cx
    except ImportError:         # pragma: no cover - older typer on PyPI's click
        from click import exceptions as cx
    import typer
    for exc, code, text in ((cx.ClickException("boom"), 1, "boom"), (typer.Abort(), 1, "aborted")):
        def raiser(*a, exc=exc, **k):
            raise exc
        monkeypatch.setattr(cli_mod, "app", raiser)
        monkeypatch.setattr(sys, "argv", ["routhlab", "equilibria", "hinged-pair", "--json"])
        import contextlib
        import io
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf), pytest.raises(SystemExit) as ex:
            cli_mod.main()
        doc = json.loads(buf.getvalue())
        assert ex.value.code == code and doc["result"] is None and doc["error"] == text
        assert doc["command"] == "equilibria"
    monkeypatch.undo()
    # complex numbers as [re, im]
    from routhlab.cli import jsonable
    assert jsonable({"s": 1 + 2j, "v": np.array([np.nan, -np.inf])}) == {"s": [1.0, 2.0], "v": ["nan", "-inf"]}


def test_simulate_bad_steps_and_outputs_fail_first_in_one_line(tmp_path):
    """Issue 17: --dt 0 | nan | 1e-320 and --t-end inf ended in a traceback from the progress bar;
    an --out that is a directory, under a file or unwritable was discovered after the computation."""
    import os
    base = ["simulate", "point-mass", "--x0", "1", "--xdot0", "0", "--nu-dot0", "1"]
    (tmp_path / "afile").write_text("x")
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o500)
    cases = [(["--t-end", "1", "--dt", "0", "--out", str(tmp_path / "a.nc")], "--dt 0.0: must be a finite number > 0"),
             (["--t-end", "1", "--dt", "nan", "--out", str(tmp_path / "a.nc")], "--dt nan: must be a finite number"),
             (["--t-end", "inf", "--dt", "0.1", "--out", str(tmp_path / "a.nc")], "--t-end inf: must be a finite"),
             (["--t-end", "1", "--dt", "1e-320", "--out", str(tmp_path / "a.nc")], "choose a larger --dt"),
             (["--t-end", "1", "--dt", "0.1", "--out", str(tmp_path)], "is a directory"),
             (["--t-end", "1", "--dt", "0.1", "--out", str(tmp_path / "afile" / "a.nc")], "is a file, not a folder"),
             (["--t-end", "1", "--dt", "0.1", "--out", ""], "give a file name")]
    if os.geteuid() != 0:       # root writes anywhere
        cases.append((["--t-end", "1", "--dt", "0.1", "--out", str(ro / "a.nc")], "is not writable"))
    for args, message in cases:
        res = runner.invoke(app, base + args)
        assert res.exit_code == 2, (args, res.output)
        assert message in " ".join(res.output.split()), (args, res.output)
        assert "Traceback" not in res.output
    # non-finite initial data is refused before the compile notice (it said "compiling … 30–60 s" first)
    bad = [(["--x0", "1,0,nan", "--xdot0", "0,0,0", "--nu-dot0", "1"], "--x0 1,0,nan: every entry must be a finite"),
           (["--x0", "1,0,3.1", "--xdot0", "0,inf,0", "--nu-dot0", "1"], "--xdot0 0,inf,0: every entry must be"),
           (["--x0", "1,0,3.1", "--xdot0", "0,0,0", "--nu-dot0", "nan"], "--nu-dot0 nan: must be a finite number"),
           (["--x0", "1,0,3.1", "--xdot0", "0,0,0", "--momentum", "inf"], "--momentum inf: must be a finite number")]
    for args, message in bad:
        res = runner.invoke(app, ["simulate", "hinged-pair", *args, "--t-end", "1", "--dt", "0.1", "--out",
                                  str(tmp_path / "b.nc")])
        assert res.exit_code == 2 and message in " ".join(res.output.split()), (args, res.output)
        assert "compiling" not in res.output and "Traceback" not in res.output
    res = runner.invoke(app, base + ["--t-end", "2", "--dt", "0.1", "--out", str(tmp_path / "ok.nc"),
                                     "--energy-limit", "0.5", "--tol", "1e-14"])
    assert res.exit_code == 0, res.output


def test_version():
    from routhlab import __version__
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.output.strip() == f"routhlab {__version__}"


def test_models_lists_every_builder_and_its_options():
    """Issue 14: the builders' options appeared only in error messages."""
    import inspect

    from routhlab.model import BUILDERS
    res = runner.invoke(app, ["models"])
    assert res.exit_code == 0, res.output
    for name, fn in BUILDERS.items():
        assert name.replace("_", "-") + ":" in res.output
        for p in inspect.signature(fn).parameters:
            assert "--" + p.replace("_", "-") in res.output
    one = runner.invoke(app, ["models", "dumbbell"])
    assert one.exit_code == 0 and "--wheel" in one.output and "hinged-pair" not in one.output
    bad = runner.invoke(app, ["models", "nope"])
    assert bad.exit_code == 2 and "unknown model 'nope'" in bad.output


def test_show_states_how_each_part_feels_gravity():
    res = runner.invoke(app, ["show", "rigid-body", "--moments", "2e-6,5e-7,0", "--wheel", "1e-7"])
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert "MacCullagh expansion to order 2" in text and "first neglected term O(μ m ρ³/R⁴)" in text
    assert "ρ = √((Jxx+Jyy)/m) = 0.00158" in text      # √(2.5e-6)
    assert "wheel: rotational inertia only" in text
    res = runner.invoke(app, ["show", "hinged-pair", "--link-mass", "0.1"])
    assert res.exit_code == 0, res.output
    assert "uniform rod" in res.output and "exact (closed-form potential of a uniform segment)" in res.output
    res = runner.invoke(app, ["show", "rigid-body", "--points", "0.5,1e-3,0;0.5,-1e-3,0"])
    assert res.exit_code == 0, res.output
    assert "point1" in res.output and "point2" in res.output and "gravity: point masses exact\n" in res.output


def test_equilibria_family_member_at_a_value_and_wrapped_ends():
    """--family x4 --at alpha=pi/6 gives the paper's x₄ (ν' = 0.9935351719, DESIGN §4); family ends print
    with angles in (−π, π]."""
    res = runner.invoke(app, ["equilibria", "hinged-pair", "--metric", "paper", "--radius", "1", "--family", "x4",
                              "--at", "alpha=pi/6", "--json"])
    assert res.exit_code == 0, res.output
    (doc,) = envelope(res.stdout, "equilibria")
    assert doc["x"][1] == pytest.approx(3.141592653589793 / 6, abs=1e-12)
    assert doc["orbital_rate"] == pytest.approx(0.9935351719, abs=1e-10)
    res = runner.invoke(app, ["equilibria", "hinged-pair", "--metric", "paper", "--radius", "1"])
    assert res.exit_code == 0, res.output
    import re
    text = " ".join(res.output.split())
    ends = [float(v) for part in re.findall(r"ends at ((?:\([^)]*\);? ?)+)", text)
            for v in re.findall(r"[-+0-9.e]+", part)]
    assert len(ends) == 12 and all(-math.pi - 1e-6 < v <= math.pi for v in ends), ends    # was (−π, −π), (−2π, −2π)
    for args, message in ((["--family", "x4"], "--family and --at go together"),
                          (["--family", "x9", "--at", "alpha=0.5"], "--family 'x9': not a family here"),
                          (["--family", "x4", "--at", "alpha"], "write COORD=VALUE"),
                          (["--family", "x4", "--at", "gamma=0.5"], "unknown coordinate"),
                          (["--family", "x4", "--at", "alpha=1,2"], "one value, not 2")):
        res = runner.invoke(app, ["equilibria", "hinged-pair", "--metric", "paper", "--radius", "1", *args])
        assert res.exit_code == 2 and message in " ".join(res.output.split()), res.output


def test_simulate_lock_runs_the_rigid_model(tmp_path):
    """--lock hinge at the taut straight configuration: the massless hinged pair (singular there) runs as the
    rigid dumbbell; its run file has the locked coordinates and the same energy as the unlocked state."""
    out = tmp_path / "locked.nc"
    res = runner.invoke(app, ["simulate", "hinged-pair", "--lock", "hinge", "--x0", "1,0.1,3.0415926535897931",
                              "--xdot0", "0,0.01,-0.01", "--nu-dot0", "1", "--t-end", "6", "--dt", "0.01",
                              "--method", "gauss8", "--out", str(out)])
    assert res.exit_code == 0, res.output
    tr = rl.load_trajectory(out)
    assert tr.coordinates == ("r", "alpha")
    mech = rl.mechanics(rl.models.hinged_pair())
    E0 = mech.energy([1.0, 0.0, 0.1, 3.0415926535897931], [0.0, 1.0, 0.01, -0.01])
    assert tr.energy[0] == pytest.approx(E0, rel=1e-14)
    assert abs(tr.energy - tr.energy[0]).max() < 1e-12 * abs(E0)
    for args, message in ((["--xdot0", "0,0.01,0"], "a locked joint does not move"),
                          (["--lock", "gamma", "--xdot0", "0,0,0"], "--lock gamma:"),
                          (["--x0", "1,0.1", "--xdot0", "0,0"], "--x0: 2 values for the 3 coordinates")):
        base = ["simulate", "hinged-pair", "--lock", "hinge", "--x0", "1,0.1,3.04", "--xdot0", "0,0.01,-0.01",
                "--nu-dot0", "1", "--t-end", "1", "--dt", "0.01", "--out", str(tmp_path / "x.nc")]
        for k in range(0, len(args), 2):
            i = base.index(args[k])
            base[i + 1] = args[k + 1]
        res = runner.invoke(app, base)
        assert res.exit_code == 2 and message in " ".join(res.output.split()), res.output


def test_show_builder_help_lists_that_builders_options():
    res = runner.invoke(app, ["show", "hinged-pair", "--help"])
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert "What the model is" in text and "--hinge-mass 0.0" in text and "--link-mass 0.0" in text
    assert "--moments" not in text                                  # only this builder's options
    res = runner.invoke(app, ["show", "rigid-body", "--moments", "1e-6,1e-6,0", "--help"])
    assert res.exit_code == 0 and "--moments" in res.output and "--points" in res.output
    res = runner.invoke(app, ["show", "--help"])
    assert res.exit_code == 0 and "What the model is" in res.output and "--link-mass" not in res.output
    res = runner.invoke(app, ["show"])
    assert res.exit_code == 2 and "show needs a MODEL" in " ".join(res.output.split())


def test_every_option_has_help_and_every_command_an_example():
    """Issue 14: every option has help text and each command's help ends with an example."""
    import typer

    def walk(c, path):
        subs = getattr(c, "commands", None)
        if subs:
            for n, sub in subs.items():
                yield from walk(sub, path + [n])
        else:
            yield path, c
    seen = 0
    for path, c in walk(typer.main.get_command(app), []):
        missing = [p.opts[0] for p in c.params if p.param_type_name != "argument" and not getattr(p, "help", None)]
        assert not missing, (path, missing)
        assert "Example: routhlab " + " ".join(path) in c.help, path
        seen += 1
    assert seen == 13


def test_outputs_of_plot_sweep_and_continue_are_checked_first(tmp_path):
    """Found by the session-11 tally (533 cases): `plot run.nc --out run.nc` replaced the run by its PNG;
    `sweep --resume --out RUN.nc` replaced a simulate run by an atlas; plot, sweep and continue with an
    --out that is a folder or under a file ended in IsADirectoryError / NotADirectoryError tracebacks."""
    run = tmp_path / "run.nc"
    res = runner.invoke(app, ["simulate", "point-mass", "--x0", "1", "--xdot0", "0", "--nu-dot0", "1", "--t-end", "1",
                              "--dt", "0.1", "--out", str(run)])
    assert res.exit_code == 0, res.output
    before = run.read_bytes()
    (tmp_path / "afile").write_text("x")
    cases = [(["plot", str(run), "--out", str(run)], "that is the file being plotted"),
             (["plot", str(run), "--out", str(tmp_path)], "is a directory"),
             (["plot", str(run), "--out", str(tmp_path / "afile" / "x.png")], "is a file, not a folder"),
             (["sweep", "point-mass", "--scheduler", "serial", "--param", "mass=1:2:2", "--out", str(run), "--resume"],
              "is not a routhlab atlas (trajectory)"),
             (["sweep", "point-mass", "--scheduler", "serial", "--param", "mass=1:2:2", "--out", str(tmp_path)],
              "is a directory"),
             (["continue", "hinged-pair", "--metric", "paper", "--param", "radius", "--from", "1", "--to", "2",
               "--steps", "3", "--out", str(tmp_path / "afile" / "b.csv")], "is a file, not a folder")]
    for args, message in cases:
        res = runner.invoke(app, args)
        assert res.exit_code == 2 and message in " ".join(res.output.split()), (args, res.output)
        assert "Traceback" not in res.output
    assert run.read_bytes() == before             # the run is untouched


def test_a_trailing_comma_is_refused_and_a_leading_sign_parses():
    """The session-12 tally: "--masses 1," became a one-link chain (the trailing entry dropped); builder
    options name themselves in their errors (they said only "expected a number")."""
    res = runner.invoke(app, ["show", "chain", "--masses", "1,1,", "--lengths", "0.1,0.1"])
    assert res.exit_code == 2 and "'1,1,' has an empty entry" in " ".join(res.output.split())
    res = runner.invoke(app, ["show", "hinged-pair", "--length", "nan"])
    assert res.exit_code == 2 and "--length 'nan' of model 'hinged-pair': must be a finite number" in \
        " ".join(res.output.split())
    res = runner.invoke(app, ["show", "chain", "--masses", "1,nan", "--lengths", "0.1,0.1"])     # lists too
    assert res.exit_code == 2 and "'1,nan': every entry must be a finite number" in " ".join(res.output.split())
    res = runner.invoke(app, ["show", "point-mass", "--mass", "True"])                           # not 1.0
    assert res.exit_code == 2 and "expected a number (got 'True')" in " ".join(res.output.split())
    res = runner.invoke(app, ["show", "point-mass", "--mass", "2**10000"])
    assert res.exit_code == 2 and "--mass '2**10000' of model 'point-mass': expected a number" in \
        " ".join(res.output.split())
    m = rl.models.hinged_pair()
    assert dict(m.lock_angle("-alpha+beta").coefficients) == {"alpha": -1.0, "beta": 1.0}


def test_sweep_options_are_checked_before_the_sweep_and_an_all_failed_sweep_fails(tmp_path):
    """The session-11 tally: --radius nan and --equilibrium x9 ran every point, each failing, and exited 0."""
    base = ["sweep", "hinged-pair", "--param", "hinge_mass=0.01:0.02:2", "--scheduler", "serial"]
    r = runner.invoke(app, base + ["--out", str(tmp_path / "a.nc"), "--radius", "nan"])
    assert r.exit_code == 2 and "sweep(radius=nan): must be a finite number > 0" in " ".join(r.output.split())
    assert not (tmp_path / "a.nc").exists()
    r = runner.invoke(app, base + ["--out", str(tmp_path / "b.nc"), "--task", "ensemble", "--method", "rk4"])
    assert r.exit_code == 2 and "sweep(method='rk4'): unknown method" in " ".join(r.output.split())
    r = runner.invoke(app, base + ["--out", str(tmp_path / "c.nc"), "--task", "ensemble", "--equilibrium", "x9",
                                   "--members", "2", "--orbits", "0.1"])
    out = " ".join(r.output.split())
    assert r.exit_code == 1 and "every one of the 2 grid points failed" in out and "no equilibrium 'x9'" in out
    import xarray as xr
    with xr.open_dataset(tmp_path / "c.nc") as ds:       # the atlas is kept: it records each point's reason
        assert [str(v) for v in ds["status"].values.ravel()] == ["no equilibrium 'x9' at this point"] * 2


def test_at_with_index_is_refused_before_any_work():
    """The session-12 tally: `control lqr ... --at alpha=pi/6 --index 99` ignored --index silently."""
    res = runner.invoke(app, ["control", "lqr", "hinged-pair", "--metric", "paper", "--radius", "1", "--equilibrium",
                              "x4", "--at", "alpha=pi/6", "--index", "99"])
    assert res.exit_code == 2 and "give --at (a point of a family) or --index" in " ".join(res.output.split())
