"""Every code block of README.md and docs/*.md is true (issue 14): the Python blocks of a file run as
written, in order, in a fresh interpreter (as a reader would paste them); the TOML blocks load as
models; the JSON blocks parse; every `routhlab …` line of a synopsis block names a command that
exists and only options that command (or the model builder it names) has; the set-up block names
scripts that exist and parse (CI itself runs `bash test.sh`)."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import routhlab as rl

ROOT = Path(__file__).resolve().parents[1]
FILES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.M | re.S)


def blocks(path: Path, lang: str | None = None) -> list[str]:
    return [body for tag, body in FENCE.findall(path.read_text()) if lang is None or tag == lang]


def test_every_block_is_of_a_kind_this_file_checks():
    kinds = {tag for f in FILES for tag, _ in FENCE.findall(f.read_text())}
    assert kinds <= {"python", "toml", "json", "bash", ""}, kinds


PY = [f for f in FILES if blocks(f, "python")]


@pytest.mark.parametrize("path", PY, ids=[f.name for f in PY])
def test_python_blocks_run_as_written(path, tmp_path):
    code = "\n".join(blocks(path, "python"))
    (tmp_path / "examples").symlink_to(ROOT / "examples")     # the paths the blocks use, relative to a checkout
    script = tmp_path / "blocks.py"
    script.write_text(code)
    res = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, f"{path.name}:\n{res.stderr[-3000:]}"


def test_toml_blocks_load(tmp_path):
    n = 0
    for f in FILES:
        for body in blocks(f, "toml"):
            n += 1
            (tmp_path / f"{n}.toml").write_text(body)
            assert isinstance(rl.load_model(tmp_path / f"{n}.toml"), rl.Model), f.name
    assert n >= 1


def test_json_blocks_parse():
    n = 0
    for f in FILES:
        for body in blocks(f, "json"):
            json.loads(body)
            n += 1
    assert n >= 1


def _synopsis_lines(body: str) -> list[str]:
    joined = re.sub(r"\\\n\s*", " ", body)
    return [ln.split("#")[0].strip() for ln in joined.splitlines() if ln.strip().startswith("routhlab ")]


def _help(cmd: list[str]) -> str:
    from typer.testing import CliRunner

    from routhlab.cli import app
    res = CliRunner().invoke(app, [*cmd, "--help"], env={"COLUMNS": "300"})
    assert res.exit_code == 0, (cmd, res.output)
    return res.output


def test_synopsis_lines_name_real_commands_and_options():
    from routhlab.cli import _builder_data
    builders = {n.replace("_", "-"): {o["option"] for o in _builder_data(n)["options"]} for n in rl.models.BUILDERS}
    checked = 0
    for f in FILES:
        for body in blocks(f, ""):
            for line in _synopsis_lines(body):
                words = line.split()[1:]
                cmd = words[:2] if words[0] == "control" else words[:1]
                text = _help(cmd)
                rest = words[len(cmd):]
                model_opts = builders.get(rest[0], set()) if rest else set()
                for w in rest:
                    for opt in re.findall(r"--[a-z][a-z0-9-]*", w):
                        assert opt in text or opt in model_opts, f"{f.name}: `{line}`: {opt} is not an option"
                checked += 1
    assert checked >= 15, checked


def test_setup_block_names_scripts_that_exist_and_parse():
    (setup,) = blocks(ROOT / "README.md", "bash")
    scripts = re.findall(r"bash (\S+\.sh)", setup)
    assert scripts == ["run.sh", "test.sh"]
    for s in scripts:
        assert subprocess.run(["bash", "-n", str(ROOT / s)]).returncode == 0
