"""Usage errors, help texts and start-up imports of the whole CLI, as a user meets them.

Usage errors are the toolkit's one ``error:`` line with exit code 1 (never Typer's box, never
exit 2); flags show as flags; every check runs before any announcement or progress bar; every
option has help; ``--help`` imports none of the heavy libraries.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.main import get_command
from typer.testing import CliRunner

from tactilecli.cli.main import app
from tactilecli.policy.act.configuration import PRESETS as POLICY_PRESETS
from tactilecli.train.config import PRESETS as REP_PRESETS
from tests.train.synth import make_dataset

TACTILECLI = Path(sys.executable).with_name("tactilecli")
ROOT = Path(__file__).resolve().parents[2]
runner = CliRunner()


def _run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "COLUMNS": "100"}
    return subprocess.run([str(TACTILECLI), *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=300)


def _one_error_line(r: subprocess.CompletedProcess[str]) -> str:
    assert r.returncode == 1, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and "╭" not in r.stderr and "Usage:" not in r.stderr, r.stderr
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    return lines[0]


def _all_commands() -> list[tuple[list[str], object]]:
    root = get_command(app)
    out = []
    for name, cmd in root.commands.items():  # type: ignore[attr-defined]
        subs = getattr(cmd, "commands", None)
        if subs:
            out += [([name, sub], c) for sub, c in subs.items()]
        else:
            out.append(([name], cmd))
    return out


@pytest.mark.parametrize("args, expected", [
    (["evaluate", "r", "d", "--split", "test"], "error: --split 'test': expected one of seen, unseen, train"),
    (["train-rep", "d", "-o", "r", "--preset", "tniy"], "error: --preset 'tniy': expected one of " + ", ".join(REP_PRESETS)),
    (["train-rep", "d", "-o", "r", "--epochs", "0"], "error: --epochs '0': expected an integer >= 1"),
    (["capture", "--out", "{tmp}"], "error: --out '{tmp}': file '{tmp}' is a directory"),
    (["train-policy", "d", "--context", "none", "-o", "r", "--preset", "huge"],
     "error: --preset 'huge': expected one of " + ", ".join(POLICY_PRESETS)),
    (["train-rep", "d"], "error: missing option --out: Run folder"),
    (["evaluate", "r", "d", "--jsn"], "error: no option --jsn; did you mean --json?"),
    (["evaluate", "r", "d", "--json", "true"], "--json is a flag and takes no value"),
    (["world", "benchmark", "-o", "b", "--jobs", "0"], "error: --jobs '0': expected an integer >= 1"),
    (["frobnicate"], "error: no such command 'frobnicate'; expected one of inspect, ingest,"),
])
def test_usage_error_is_one_line_exit_1(tmp_path: Path, args: list[str], expected: str) -> None:
    line = _one_error_line(_run(*[a.format(tmp=tmp_path) for a in args], cwd=tmp_path))
    assert expected.format(tmp=tmp_path) in line


def test_no_command_prints_help_and_exits_1() -> None:
    r = _run()
    assert r.returncode == 1 and "Commands" in r.stdout and "Traceback" not in r.stdout + r.stderr
    assert _run("--help").returncode == 0


def test_checks_come_before_announcements_and_bars(tmp_path: Path) -> None:
    # capture: a wrong driver is one line, not "capturing ... 25 procedures" and a bar first
    line = _one_error_line(_run("capture", "--driver", "frank", "--object", "jar-01", "--out", str(tmp_path / "x.mcap")))
    assert line == "error: --driver 'frank': expected one of sim, franky"
    line = _one_error_line(_run("capture", "--driver", "franky", "--out", str(tmp_path / "x.mcap")))
    assert "--driver franky needs --robot HOST" in line
    # evaluate / decode / embed: the inputs are opened before the 0/1 bar is drawn
    for cmd in ("evaluate", "decode", "embed"):
        line = _one_error_line(_run(cmd, str(tmp_path / "norun"), str(tmp_path / "nods")))
        assert "norun" in line
    # world demos: the task is checked before the bar
    line = _one_error_line(_run("world", "demos", "juggle", "-o", str(tmp_path / "d")))
    assert "juggle" in line


def test_flags_show_as_flags_and_every_option_has_help() -> None:
    for path, cmd in _all_commands():
        res = runner.invoke(app, [*path, "--help"], env={"COLUMNS": "200"})
        assert res.exit_code == 0, (path, res.output)
        assert "<bool>" not in res.output, path
        for p in cmd.params:  # type: ignore[attr-defined]
            if p.name != "help":
                assert (getattr(p, "help", None) or "").strip(), (path, p.name)
            if "--out" in getattr(p, "opts", ()):
                assert "-o" in p.opts, (path, "--out without -o")


def test_help_texts_name_what_exists() -> None:
    from tactilecli.policy.act.configuration import PRESETS, preset_config
    from tactilecli.scenes.tasks import TASKS

    out = runner.invoke(app, ["evaluate-policy", "--help"], env={"COLUMNS": "200"}).output
    assert "open_box" not in out and all(t in out for t in TASKS)
    assert "tiny" in PRESETS and preset_config("tiny", context="none").train.epochs <= 2
    def help_text(*args: str) -> str:  # wrapped help, whitespace folded
        return " ".join(runner.invoke(app, [*args, "--help"], env={"COLUMNS": "200"}).output.split())

    policy_help = help_text("train-policy")
    assert all(name in policy_help for name in PRESETS) and "tiny (a smoke test" in policy_help
    assert "tiny: a smoke test" in help_text("train-rep")
    decode = help_text("decode")
    assert "!true after a wrong one" in decode and "--json" in decode


def test_help_imports_no_heavy_library() -> None:
    """``tactilecli --help``, every command's ``--help`` and ``inspect FILE`` leave torch & co. unimported;
    ``--help`` loads neither pydantic nor Typer's rich help (a third of a second each)."""
    probe = f"""
import json, sys
from typer.main import get_command
from tactilecli.cli.main import app
def run(args):
    try:
        app(args, prog_name="tactilecli")
    except SystemExit:
        pass
run(["--help"])
root = get_command(app)
for name, cmd in root.commands.items():
    run([name, "--help"])
    for sub in (getattr(cmd, "commands", None) or {{}}):
        run([name, sub, "--help"])
framework = [m for m in ("pydantic", "typer.rich_utils", "markdown_it") if m in sys.modules]
run(["inspect", {str(ROOT / "fixtures" / "recordings" / "tactilecli_trial.mcap")!r}])
heavy = ("torch", "pandas", "matplotlib", "sklearn", "sentence_transformers", "pyarrow", "mujoco", "umap")
print(json.dumps([[m for m in heavy if m in sys.modules], framework]), file=sys.__stdout__)
"""
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    heavy, framework = json.loads(r.stdout.strip().splitlines()[-1])
    assert heavy == []
    assert framework == []  # plain help, and no pydantic adapter for a flag (cli/main.py)


def test_train_rep_selection_implies_its_settings(tmp_path: Path) -> None:
    """`train-rep DATASET --preset tiny --selection mean_per_ep` trains (a top-K preset with the no-grad path): the option turns nograd_unselected off."""
    from tactilecli.errors import ConfigError
    from tactilecli.train import resolve_config

    model = resolve_config("tiny", {"model.selection": "mean_per_ep"}).model
    assert model.selection == "mean_per_ep" and model.nograd_unselected is False
    assert resolve_config("tiny", {}).model.nograd_unselected is True
    with pytest.raises(ConfigError, match="applies to model.selection 'topk' only"):
        resolve_config("tiny", {"model.selection": "mean_per_ep", "model.nograd_unselected": True})
    ds = make_dataset(tmp_path / "ds", per_config={"train": 2, "seen": 1, "unseen": 1}, windows_per_ep=2)
    r = _run("train-rep", str(ds), "-o", str(tmp_path / "run"), "--preset", "tiny", "--selection", "mean_per_ep",
             "--epochs", "1", "--json")
    assert r.returncode == 0, r.stderr
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["model"]["selection"] == "mean_per_ep" and config["model"]["nograd_unselected"] is False
