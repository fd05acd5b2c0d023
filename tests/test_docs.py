"""What the documentation promises about itself: every servo model's control table cites the
ROBOTIS e-Manual page it was taken from, and docs/commands.md is what the parsers say."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from gaitrun.cli import COMMANDS, build_parser
from gaitrun.driver.models import MODELS
from gaitrun.reference import REGENERATE, render

COMMANDS_MD = Path(__file__).resolve().parents[1] / "docs" / "commands.md"


@pytest.mark.parametrize("model", MODELS.values(), ids=list(MODELS))
def test_every_servo_model_cites_its_own_e_manual_page(model):
    """The page's last path segment is the model's name (``xl320`` for the XL-320), so a model
    derived from another (the AX-18A from the AX-12A) cannot keep the other's page."""
    base = "https://emanual.robotis.com/docs/en/dxl/"
    assert model.e_manual.startswith(base) and model.e_manual.endswith("/"), model.e_manual
    page = model.e_manual.rstrip("/").rsplit("/", 1)[1]
    assert page in (model.name.lower(), model.name.lower().replace("-", "")), (model.name, model.e_manual)


def test_docs_commands_md_is_what_the_parsers_say():
    assert COMMANDS_MD.read_text(encoding="utf-8") == render(), f"docs/commands.md is out of date: run {REGENERATE}"


def test_the_regenerate_command_writes_that_file(tmp_path):
    out = subprocess.run([sys.executable, "-m", "gaitrun.reference"], capture_output=True, check=True,
                         env={"PATH": "", "LC_ALL": "C", "COLUMNS": "40"}).stdout  # no UTF-8 locale, a narrow terminal
    assert out.decode("utf-8") == COMMANDS_MD.read_text(encoding="utf-8")


def _parsers(parser: argparse.ArgumentParser):
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _parsers(sub)


@pytest.mark.parametrize("name", COMMANDS)
def test_the_reference_has_every_command_and_option(name):
    """Each (sub-)command has its section and each of its option spellings is in it (--help aside)."""
    text = render()
    root, _ = build_parser(name)
    command = next(a for a in root._actions if isinstance(a, argparse._SubParsersAction)).choices[name]
    for parser in _parsers(command):
        heading = f"`{parser.prog}`\n"
        assert heading in text, parser.prog
        section = text.split(heading, 1)[1].split("\n#", 1)[0]
        for action in parser._actions:
            for option in action.option_strings:
                if option not in ("-h", "--help"):
                    assert f"`{option}" in section, (parser.prog, option)


RUN_LOG_MD = COMMANDS_MD.with_name("run-log.md")


def test_run_log_doc_names_every_key_column_and_event_a_run_writes(tmp_path, simulated_runs):
    """docs/run-log.md against a real dry run's files, and against every event kind the runner's
    source can log (a dry run that goes well writes only some of them)."""
    import json
    import re

    from gaitrun.cli import main

    assert main(["quadruped", "--dry-run", "--cycles", "1", "--freq", "2", "--rate", "50", "--readback", "10",
                 "--allow-fast", "--quiet", "--log-dir", str(tmp_path)]) == 0
    (run,) = tmp_path.iterdir()
    doc = RUN_LOG_MD.read_text(encoding="utf-8")
    meta = json.loads((run / "meta.json").read_text())
    names = [*meta, *meta["gait"], *meta["ticks"], *meta["versions"]]
    for name in names:
        assert f"`{name}`" in doc, name
    ticks_header = (run / "ticks.csv").read_text().splitlines()[0].split(",")
    assert [c for c in ticks_header if c in ("t", "stage", "phase_c", "phase_b", "ok")] == \
        ["t", "stage", "phase_c", "phase_b", "ok"]
    assert (run / "present.csv").read_text().splitlines()[0].split(",") == ["t", *meta["joints"]]
    runner = Path(__file__).resolve().parents[1] / "runner"
    kinds = {json.loads(line)["kind"] for line in open(run / "events.jsonl")}
    kinds |= {k for f in runner.glob("*.py") for k in re.findall(r'\.event\(\s*"(\w+)"', f.read_text())}
    assert len(kinds) > 20
    for kind in kinds:
        assert f"| `{kind}`" in doc or f", `{kind}` |" in doc, kind
