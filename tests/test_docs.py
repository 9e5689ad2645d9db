"""The documentation: generated pages match the code, the strict build catches broken links, the
README points only inside the repository, and the MAVLink page's command table is what a real
vehicle answers."""

from __future__ import annotations

import importlib.util
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mavlink_fixtures import Gcs, ServerProcess, mavlink

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"


def _load_docs_gen():
    spec = importlib.util.spec_from_file_location("docs_gen", REPO / "tools" / "docs_gen.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


docs_gen = _load_docs_gen()


@pytest.fixture(scope="module")
def generated() -> dict[str, str]:
    return docs_gen.generate()


def test_generated_pages_match_the_code(generated):
    stale = docs_gen.stale_pages(REPO, generated)
    assert not stale, f"out of date: {stale}; run python tools/docs_gen.py and commit the pages"


def test_drift_check_names_a_page_that_differs(tmp_path, generated):
    for rel in docs_gen.PAGES:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(generated[rel])
    assert docs_gen.stale_pages(tmp_path, generated) == []
    page = tmp_path / "docs/reference/can.md"
    page.write_text(page.read_text().replace("| `Thrust0` | 0-15 |", "| `Thrust0` | 0-11 |"))
    assert docs_gen.stale_pages(tmp_path, generated) == ["docs/reference/can.md"]
    (tmp_path / "docs/reference/parameters.md").unlink()
    assert docs_gen.stale_pages(tmp_path, generated) == ["docs/reference/can.md", "docs/reference/parameters.md"]


def test_generated_pages_cover_every_dbc_signal_and_parameter():
    import cantools

    from autopilot.links.can.protocol import DBC_PATH
    from autopilot.parameters import PARAMETERS

    can_page = (DOCS / "reference/can.md").read_text()
    for message in cantools.database.load_file(str(DBC_PATH)).messages:
        section = can_page.split(f"\n### {message.name}\n", 1)[1].split("\n### ", 1)[0]
        for signal in message.signals:
            row = re.search(rf"^\| `{signal.name}` \| (\d+)-(\d+) \|.*$", section, re.MULTILINE)
            assert row, f"{message.name}.{signal.name} missing"
            assert (int(row[1]), int(row[2]) - int(row[1]) + 1) == (signal.start, signal.length)
    params_page = (DOCS / "reference/parameters.md").read_text()
    for p in PARAMETERS:
        assert re.search(rf"^\| \d+ \| `{p.name}` \| ", params_page, re.MULTILINE), p.name


def _mkdocs_build(root: Path) -> subprocess.CompletedProcess:
    # never --quiet: it drops the warnings before --strict counts them, and a broken build passes
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict",
                           "--site-dir", str(root / "site")], cwd=root, capture_output=True, text=True,
                          timeout=120)


@pytest.fixture
def docs_copy(tmp_path):
    pytest.importorskip("mkdocs")
    shutil.copytree(DOCS, tmp_path / "docs")
    shutil.copy(REPO / "mkdocs.yml", tmp_path / "mkdocs.yml")
    return tmp_path


def test_the_docs_build_strictly(docs_copy):
    built = _mkdocs_build(docs_copy)
    assert built.returncode == 0, built.stderr
    assert "WARNING" not in built.stderr
    assert (docs_copy / "site" / "reference" / "can" / "index.html").exists()


@pytest.mark.parametrize("page, old, new", [
    ("architecture.md", "[The controller](controller.md)", "[The controller](controler.md)"),  # a link
    ("guides/daemon.md", "(../reference/mavlink.md#modes)", "(../reference/mavlink.md#mode)"),  # an anchor
    ("orphan.md", None, "# A page left out of the navigation\n"),
])
def test_strict_build_fails_on_a_broken_link_anchor_or_page(docs_copy, page, old, new):
    f = docs_copy / "docs" / page
    if old is None:
        f.write_text(new)
    else:
        assert old in f.read_text()
        f.write_text(f.read_text().replace(old, new))
    broken = _mkdocs_build(docs_copy)
    assert broken.returncode != 0
    assert "WARNING" in broken.stderr


def test_readme_points_only_inside_the_repository():
    text = (REPO / "README.md").read_text()
    assert "../" not in text and "/work/" not in text
    # no web links either (a Dask scheduler address such as tcp://HOST:8786 in a command is not a link)
    assert not re.search(r"https?://", text)
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    assert any(link.startswith("docs/") for link in links), "the README links into docs/"
    for link in links:
        target = (REPO / link.split("#", 1)[0]).resolve()
        assert target.is_relative_to(REPO) and target.exists(), link


def test_the_docs_home_page_gives_the_readmes_commands():
    readme, index = (REPO / "README.md").read_text(), (DOCS / "index.md").read_text()
    for tag in ("ci:setup", "ci:test"):  # the commands CI runs, read from the README
        block = readme.split(f"<!-- {tag} -->", 1)[1].split(f"<!-- /{tag} -->", 1)[0]
        command = re.search(r"```sh\n(.+?)\n```", block, re.DOTALL).group(1).strip()
        assert command in index, (tag, command)


def test_the_sil_guide_lists_every_file_the_readme_says_a_run_writes():
    readme, guide = (REPO / "README.md").read_text(), (DOCS / "guides/sil.md").read_text()
    files = set(re.findall(r"`([\w]+\.(?:json|csv|png|log|tlog|mcap))`", readme.split("## Documentation")[0]))
    assert {"run.mcap", "summary.json", "can.log"} <= files
    assert [f for f in sorted(files) if f"`{f}`" not in guide] == []


def _documented_commands() -> list[tuple[int, str]]:
    page = (DOCS / "reference/mavlink.md").read_text()
    section = page.split("\n## Commands\n", 1)[1].split("\n## ", 1)[0]
    return [(int(i), name) for i, name in re.findall(r"^\| (\d+) \| `(MAV_CMD_\w+)` \|", section, re.MULTILINE)]


def test_a_real_vehicle_answers_the_documented_commands_and_refuses_others(tmp_path):
    documented = _documented_commands()
    assert len(documented) >= 5
    undocumented = [mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_DO_SET_SERVO, mavlink.MAV_CMD_PREFLIGHT_CALIBRATION]
    assert not set(undocumented) & {i for i, _ in documented}
    with ServerProcess(tmp_path / "state") as server:
        gcs = Gcs(server.url)
        try:
            gcs.connect()
            for cmd, name in documented:
                ack = gcs.command(cmd)
                assert ack is not None, f"{name}: no COMMAND_ACK"
                assert ack.result != mavlink.MAV_RESULT_UNSUPPORTED, f"{name} is documented but unsupported"
            for cmd in undocumented:
                ack = gcs.command(cmd)
                assert ack is not None and ack.result == mavlink.MAV_RESULT_UNSUPPORTED, cmd
        finally:
            gcs.close()


def test_the_parameter_page_follows_the_parameter_table(monkeypatch, generated):
    from dataclasses import replace

    from autopilot.daemon import params_table

    changed = tuple(replace(p, max=p.max * 2) if p.name == "LIM_DEPTH_MAX" else p for p in params_table.PARAMETERS)
    monkeypatch.setattr(params_table, "PARAMETERS", changed)
    page = docs_gen.parameters_page()
    assert page != generated["docs/reference/parameters.md"]
    assert "| `LIM_DEPTH_MAX` | m | 0 .. 12000 |" in page  # the doubled upper bound
