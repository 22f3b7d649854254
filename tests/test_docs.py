"""Every code block of the README and the docs pages runs, and the site builds.

A page's blocks run in order in a fresh working directory that holds what the pages take as
given: ``outputs/paper`` (a small model directory of the station, written by
:func:`tests._models.write_model_dir` as the training job writes one) and ``beam.xml`` (the
cantilever of docs/own-structure.md). Python blocks share one namespace per page, as a
reader's session would; bash blocks run line by line (``torchreal realize`` and ``simulate``
through the console script's ``main`` in this process, the rest in bash); YAML and XML blocks
are files, written to their ``title``. Training (``torchreal train``, ``torchreal.train``) and
the blocks marked ``<!-- test: slow -->`` run under the slow marker, the slow test running the
page's fast blocks too, in order; a ``text`` block is output and is not run. Installation
lines (``pip install``) are CI's first step, and the checks CI runs (pytest, ruff, mypy,
lint-imports) are compared with ``.ci/run`` instead of being run from inside the test suite.
"""

from __future__ import annotations

import contextlib
import importlib
import inspect
import io
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

import torchreal

ROOT = Path(__file__).resolve().parents[1]
PAGES = ["README.md", *sorted(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md"))]
LANGUAGES = {"python", "bash", "yaml", "xml", "text"}
SLOW_MARK = "<!-- test: slow -->"
FENCE = re.compile(r"^```(?P<info>[^\n`]*)\n(?P<body>.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)
CI_CHECKS = ("python -m pytest", "ruff ", "mypy", "lint-imports", "pre-commit")
TRAIN = "train" in torchreal.__all__
NO_TRAIN = "torchreal train and torchreal.train (issue 17) are not in this checkout yet"
COMMAND_TIMEOUT = 1800  # seconds: a paper-scale job on 2 shared cores, under slow only

# model.pt is TorchScript as well; torch 2.10+ warns on every jit call.
pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")


@dataclass(frozen=True)
class Block:
    page: str
    line: int
    language: str
    title: str | None
    body: str
    marked_slow: bool

    @property
    def trains(self) -> bool:
        if self.language == "bash":
            return any(_command(line).startswith("torchreal train") for line in self.lines)
        return self.language == "python" and "torchreal.train(" in self.body

    @property
    def slow(self) -> bool:
        return self.marked_slow or self.trains

    @property
    def lines(self) -> list[str]:
        """The bash block's commands, continuation lines joined, comments and blanks dropped."""
        text = self.body.replace("\\\n", " ")
        return [line.strip() for line in text.splitlines() if line.strip() and line[0] != "#"]


def _blocks(page: str) -> list[Block]:
    text = (ROOT / page).read_text()
    found = []
    for match in FENCE.finditer(text):
        info = match["info"].strip()
        language = info.split()[0] if info else ""
        title = re.search(r'title="([^"]+)"', info)
        before = text[: match.start()].rstrip("\n").rsplit("\n", 1)[-1].strip()
        found.append(
            Block(
                page,
                text.count("\n", 0, match.start()) + 1,
                language,
                title[1] if title else None,
                match["body"],
                before == SLOW_MARK,
            )
        )
    return found


BLOCKS = {page: _blocks(page) for page in PAGES}


def _command(line: str) -> str:
    """A bash line without its leading ``pip install`` steps (CI's installation)."""
    steps = [step.strip() for step in line.split("&&")]
    while steps and steps[0].startswith("pip install"):
        steps.pop(0)
    return " && ".join(steps)


def _runnable(block: Block) -> bool:
    if block.language == "text":
        return False
    return block.language != "bash" or any(_command(line) for line in block.lines)


def _readme_test_command() -> str:
    block = (ROOT / "README.md").read_text().split("## Quick start", 1)[1].split("```")[1]
    return [line for line in block.splitlines()[1:] if line.strip()][1]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    env["MPLBACKEND"] = "Agg"
    return env


def _run_bash(block: Block, workdir: Path) -> None:
    ci = (ROOT / ".ci" / "run").read_text() + "\n" + _readme_test_command()
    for line in block.lines:
        command = _command(line)
        if not command:
            continue  # installation only: CI's first step
        if command.startswith(CI_CHECKS):
            for step in command.split("&&"):
                assert step.strip() in ci, f"{block.page}:{block.line}: CI does not run {step!r}"
            continue
        words = shlex.split(command)
        if (
            words[:1] == ["torchreal"]
            and words[1:2] in (["realize"], ["simulate"])
            and not (set(command) & set("|;&<>$"))
        ):
            _run_cli(block, command, words[1:])
            continue
        done = subprocess.run(
            ["bash", "-c", f"set -euo pipefail; {command}"],
            cwd=workdir,
            env=_env(),
            capture_output=True,
            text=True,
            timeout=COMMAND_TIMEOUT,
        )
        assert done.returncode == 0, (
            f"{block.page}:{block.line}: `{command}` exited {done.returncode}\n"
            f"{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
        )


def _run_cli(block: Block, command: str, argv: list[str]) -> None:
    """``torchreal realize`` or ``simulate`` in this process: the console script's own ``main``.

    The same entry point as the ``torchreal`` script (``[project.scripts]``), without a fresh
    interpreter importing torch for every line.
    """
    from torchreal.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    assert status == 0, (
        f"{block.page}:{block.line}: `{command}` exited {status}\n"
        f"{out.getvalue()[-3000:]}\n{err.getvalue()[-3000:]}"
    )


def _run(block: Block, workdir: Path, namespace: dict) -> None:
    if block.language not in LANGUAGES:
        raise AssertionError(
            f"{block.page}:{block.line}: fence language {block.language!r}; use one of "
            f"{sorted(LANGUAGES)} (text for output that is not a command)"
        )
    if block.language in ("yaml", "xml"):
        assert block.title, (
            f"{block.page}:{block.line}: a {block.language} block is a file: title it"
        )
        path = workdir / block.title
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(block.body)
    elif block.language == "python":
        exec(compile(block.body, f"{block.page}:{block.line}", "exec"), namespace)
    elif block.language == "bash":
        _run_bash(block, workdir)


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    import torch

    from tests._models import write_model_dir
    from torchreal.sim import StructureDescription

    directory = tmp_path_factory.mktemp("docs-model") / "paper"
    torch.set_num_threads(1)
    write_model_dir(directory, StructureDescription.station(duration=10.0), regions=4, samples=8)
    return directory


@pytest.fixture
def workdir(tmp_path, model_dir, monkeypatch):
    """A reader's working directory: the paths the pages take as given, the repo's scripts."""
    shutil.copytree(model_dir, tmp_path / "outputs" / "paper")
    beam = next(b for b in BLOCKS["docs/own-structure.md"] if b.title == "beam.xml")
    (tmp_path / "beam.xml").write_text(beam.body)
    for folder in ("benchmarks", "scripts"):  # `python benchmarks/...` as from a checkout
        (tmp_path / folder).symlink_to(ROOT / folder)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    return tmp_path


def _pages(slow: bool) -> list[str]:
    return [
        page
        for page, blocks in BLOCKS.items()
        if any(_runnable(b) and (b.slow if slow else not b.slow) for b in blocks)
    ]


@pytest.mark.parametrize("page", _pages(slow=False))
def test_the_fast_blocks_run(page, workdir):
    namespace: dict = {"__name__": "__docs__"}
    for block in BLOCKS[page]:
        if not block.slow:
            _run(block, workdir, namespace)


@pytest.mark.slow
@pytest.mark.parametrize("page", _pages(slow=True))
def test_every_block_runs(page, workdir):
    if not TRAIN and any(b.trains for b in BLOCKS[page]):
        pytest.skip(NO_TRAIN)
    namespace: dict = {"__name__": "__docs__"}
    for block in BLOCKS[page]:
        _run(block, workdir, namespace)


def test_every_block_has_a_known_language_and_no_fence_hides():
    for page, blocks in BLOCKS.items():
        for block in blocks:
            assert block.language in LANGUAGES, f"{page}:{block.line}: {block.language!r}"
            if block.language in ("yaml", "xml"):
                assert block.title, f"{page}:{block.line}: a file block needs a title"
        text = (ROOT / page).read_text()
        # Fences indented under a list item would escape FENCE; so would a marker set apart.
        assert not re.search(r"^[ \t]+```", text, re.MULTILINE), page
        assert text.count(SLOW_MARK) == sum(b.marked_slow for b in blocks), page
    api = [p for p in (ROOT / "docs" / "api").glob("*.md") if "```" in p.read_text()]
    assert not api, f"the API pages hold only mkdocstrings directives: {api}"


def test_the_block_parser_sees_fences_markers_and_titles():
    page = ROOT / "README.md"
    blocks = BLOCKS["README.md"]
    assert blocks[0].language == "bash" and blocks[0].line == 5  # the Quick start
    assert any(b.title == "my_beam.yaml" for b in blocks)
    assert sum(b.marked_slow for b in blocks) == page.read_text().count(SLOW_MARK)
    assert _command("pip install a && pip install . && torchreal train") == "torchreal train"
    assert _command("pip install torch==2.13.0 && pip install .") == ""
    assert Block("p", 1, "bash", None, "torchreal train --config quick\n", False).slow
    assert not Block("p", 1, "bash", None, "torchreal realize r.csv --model m\n", False).slow


# -- commands cited in the prose ----------------------------------------------------------------


def _prose(page: str) -> str:
    return FENCE.sub("", (ROOT / page).read_text())


def _cited(prefixes: tuple[str, ...]) -> list[tuple[str, str]]:
    spans = []
    for page in PAGES:
        for span in re.findall(r"`([^`]+)`", _prose(page)):
            span = " ".join(span.split())  # a span may wrap over lines
            if span.startswith(prefixes):
                spans.append((page, span))
    return spans


def _options(command: str) -> list[str]:
    return [word.split("=")[0] for word in command.split() if word.startswith("--")]


def test_the_cited_scripts_exist_and_take_the_cited_options():
    cited = _cited(("python benchmarks/", "python scripts/"))
    assert cited, "the pages cite the benchmarks that made their tables"
    for page, command in cited:
        script = ROOT / command.split()[1]
        assert script.is_file(), f"{page}: {command}: no {script.name}"
        source = script.read_text()
        if "add_model_arguments(parser)" in source:  # benchmarks/_peers/paper.py's options
            source += (ROOT / "benchmarks" / "_peers" / "paper.py").read_text()
        for option in _options(command):
            assert f'"{option}"' in source, f"{page}: {command}: {script.name} has no {option}"


def _train_options() -> dict[str, set[str]]:
    from lightning.pytorch import Trainer

    from torchreal.lightning import RealizationModule, ResponseDataModule

    def names(cls):
        return set(inspect.signature(cls.__init__).parameters) - {"self"}

    return {
        "data": names(ResponseDataModule),
        "model": names(RealizationModule),
        "trainer": names(Trainer),
    }


def test_the_cited_commands_take_the_cited_options():
    cli = (ROOT / "torchreal" / "cli" / "__init__.py").read_text()
    groups = _train_options()
    job = {"--config", "--output-dir", "--ckpt-path", "--repeats", "--help"}
    cited = _cited(("torchreal realize", "torchreal simulate", "torchreal train"))
    assert cited
    for page, command in cited:
        for option in _options(command):
            if command.startswith("torchreal train"):
                group, _, key = option[2:].partition(".")
                known = key.split(".")[0] in groups[group] if group in groups else option in job
                assert known, f"{page}: {command}: the training job has no {option}"
            else:
                assert f'"{option}"' in cli, f"{page}: {command}: the CLI has no {option}"


# -- the site -------------------------------------------------------------------------------------


def test_an_api_page_that_lists_its_members_lists_every_exported_name():
    """The fast half of the site's coverage check: a page with a members list names all of
    ``__all__`` (a page without one documents the whole module)."""
    for page in (ROOT / "docs" / "api").glob("*.md"):
        module = "torchreal" if page.stem == "index" else f"torchreal.{page.stem}"
        text = page.read_text()
        lists = re.findall(r"members: \[([^\]]*)\]", text)
        if not lists:
            continue
        listed = {name.strip() for names in lists for name in names.split(",")}
        listed |= {path.rsplit(".", 1)[-1] for path in re.findall(r"^::: (\S+)", text, re.M)}
        exported = importlib.import_module(module).__all__
        missing = [n for n in exported if n not in listed]
        assert not missing, f"{page.name} lists no {missing}"


@pytest.mark.slow  # CI builds the site with .ci/docs as well; this adds the API's coverage
def test_the_site_builds_strict_and_documents_every_public_name(tmp_path):
    pytest.importorskip("mkdocs", reason="the docs extra is not installed")
    site = tmp_path / "site"
    done = subprocess.run(
        ["bash", str(ROOT / ".ci" / "docs"), str(site)],
        env=_env(),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    home = (site / "index.html").read_text()
    assert "Quick start" in home and 'href="getting-started/' in home  # the README, relinked
    assert len(list((ROOT / "docs" / "api").glob("*.md"))) == 12  # the top level, 11 layers
    for page in (ROOT / "docs" / "api").glob("*.md"):
        module = "torchreal" if page.stem == "index" else f"torchreal.{page.stem}"
        html = site / "api" / ("" if page.stem == "index" else page.stem) / "index.html"
        anchors = set(re.findall(r'id="(torchreal[\w.]*)"', html.read_text()))
        names = {anchor.rsplit(".", 1)[-1] for anchor in anchors}
        exported = importlib.import_module(module).__all__
        if module == "torchreal":  # the top level links to each name's home page
            links = set(re.findall(r"<code>torchreal\.(\w+)</code>", html.read_text()))
            missing = [n for n in exported if n != "__version__" and n not in links]
        else:
            missing = [n for n in exported if n not in names]
        assert not missing, f"{page.name} does not document {missing}"
