"""What the docs say about the suite and regress is what they do (issue 33)."""

import re
from pathlib import Path

from hil.report.suite_file import load_suite

REPO = Path(__file__).resolve().parents[2]
RELEASE = REPO / "fixtures" / "suites" / "release.toml"


def doc_texts():
    return {p: p.read_text(encoding="utf-8") for p in [REPO / "README.md", *REPO.glob("docs/*.md")]}


def test_the_release_suites_item_count_in_the_docs_is_what_the_plugin_collects():
    suite = load_suite(RELEASE)
    items = len(list(suite.jobs()))  # what hil.pytest_plugin yields, one per job
    text = (REPO / "docs" / "suites.md").read_text(encoding="utf-8")
    said = re.search(r"\((\d+) scenarios × (\d+) seeds\) collects (\d+) items", text)
    assert said is not None, "docs/suites.md names the release suite's item count"
    assert tuple(map(int, said.groups())) == (len(suite.scenarios), len(suite.seeds), items)
    assert f"release.toml: {items}`" in text
    for path, body in doc_texts().items():
        for n in re.findall(r"(\d+) (?:pytest )?items", body):
            assert int(n) == items, f"{path.name} says {n} items, the release suite has {items}"


def test_no_doc_says_golden_replay_waits_for_the_replay_engine():
    for path, body in doc_texts().items():
        assert "waits for the replay engine" not in body, path.name
    text = (REPO / "docs" / "suites.md").read_text(encoding="utf-8")
    assert "hil regress --golden MANIFEST` replays each log" in text
