"""The documentation site builds with warnings as errors, and every internal link resolves."""

from __future__ import annotations

import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


class _Links(HTMLParser):
    """The ``href``/``src`` targets and the ``id`` (and ``name``) anchors of one HTML page."""

    def __init__(self) -> None:
        super().__init__()
        self.targets: list[str] = []
        self.anchors: set[str] = set()

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for key, value in attrs:
            if value is None:
                continue
            if key in ("id", "name"):
                self.anchors.add(value)
            elif (key == "href" and tag in ("a", "link")) or (key == "src" and tag == "img"):
                self.targets.append(value)


def _parse(page: Path) -> _Links:
    parser = _Links()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser


def broken_links(site: Path) -> list[str]:
    """Every relative link of the HTML pages under ``site`` whose file or #anchor is missing."""
    pages = {p: _parse(p) for p in site.rglob("*.html")}
    broken = []
    for page, links in pages.items():
        for target in links.targets:
            url = urlsplit(target)
            if url.scheme or url.netloc or target.startswith(("mailto:", "javascript:")):
                continue  # external: not checked (no network in the test)
            dest = page if not url.path else (page.parent / unquote(url.path)).resolve()
            if dest.is_dir():
                dest = dest / "index.html"
            where = f"{page.relative_to(site)}: {target}"
            if not dest.is_file():
                broken.append(f"{where} (no file)")
                continue
            if url.fragment and dest.suffix == ".html":
                anchors = pages[dest].anchors if dest in pages else _parse(dest).anchors
                if unquote(url.fragment) not in anchors:
                    broken.append(f"{where} (no anchor #{url.fragment})")
    return broken


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("docs_html")
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html", "-q",
         "-d", str(out / ".doctrees"), str(DOCS), str(out)],
        capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    return out


def test_docs_build_without_warnings(site: Path) -> None:
    pages = {p.stem for p in site.glob("*.html")}
    assert {"index", "getting-started", "experiment", "controller-file", "campaigns", "plants",
            "fmi-both-ways", "own-vehicle", "failure-behaviour", "performance", "method",
            "baselines", "api", "changelog"} <= pages


def test_every_internal_link_resolves(site: Path) -> None:
    assert broken_links(site) == []


def test_api_reference_comes_from_the_docstrings(site: Path) -> None:
    html = (site / "api.html").read_text(encoding="utf-8")
    assert 'id="cosim.api.simulate"' in html
    assert 'id="cosim.api.Result"' in html
    assert "and return the record." in html  # simulate's docstring, rendered


def test_changelog_page_includes_the_changelog(site: Path) -> None:
    html = (site / "changelog.html").read_text(encoding="utf-8")
    headings = [line[3:].strip() for line in (ROOT / "CHANGELOG.md").read_text().splitlines()
                if line.startswith("## ")]
    assert headings
    for heading in headings:
        assert heading in html


def test_the_checker_finds_a_broken_link(tmp_path: Path) -> None:
    (tmp_path / "a.html").write_text('<a href="b.html#here">b</a><a href="#top">t</a>'
                                     '<a href="https://example.org/x">x</a>')
    (tmp_path / "b.html").write_text('<h1 id="elsewhere">b</h1><a href="c.html">c</a>')
    assert sorted(broken_links(tmp_path)) == ["a.html: #top (no anchor #top)",
                                              "a.html: b.html#here (no anchor #here)",
                                              "b.html: c.html (no file)"]
