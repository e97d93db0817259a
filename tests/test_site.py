"""The built documentation site works offline and the Python-analysis page runs."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

DOCS = REPO / "docs"


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    mkdocs = Path(sys.executable).parent / "mkdocs"
    if not mkdocs.is_file():
        pytest.skip("mkdocs is not installed next to this Python")
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    res = subprocess.run([str(mkdocs), "build", "--strict", "--site-dir", str(out), "-q"],
                         cwd=REPO, capture_output=True, text=True, env=env, timeout=900)
    assert res.returncode == 0, res.stderr
    return out


def _pages(site: Path) -> list[Path]:
    return [p for p in site.rglob("*.html") if "assets" not in p.parts]


def test_site_loads_nothing_from_the_network(site: Path) -> None:
    remote = re.compile(r"<(?:script|link|img)\b[^>]*\b(?:src|href)=\"(?:https?:)?//[^\"]*\"", re.I)
    for page in _pages(site):
        html = page.read_text()
        assert not remote.findall(html), (page, remote.findall(html)[:3])
        assert "fonts.googleapis" not in html and "fonts.gstatic" not in html
    for css in (site / "assets").rglob("*.css"):
        assert "@import url(http" not in css.read_text(), css


def test_equations_are_rendered_at_build_time(site: Path) -> None:
    html = (site / "concepts.html").read_text()
    assert html.count("<math") >= 20
    assert "\\(" not in html and "\\frac" not in re.sub(r"<annotation.*?</annotation>", "", html, flags=re.S)


def test_links_work_from_file_urls(site: Path) -> None:
    html = (site / "index.html").read_text()
    hrefs = re.findall(r'href="([^"#?]+)"', html)
    local = [h for h in hrefs if not h.startswith(("http:", "https:", "mailto:"))]
    assert local and all(not h.endswith("/") for h in local), [h for h in local if h.endswith("/")]
    assert any(h.endswith("quickstart.html") for h in local)
    for h in local:
        assert (site / h).resolve().exists(), h


def test_api_pages_link_cross_references(site: Path) -> None:
    roles = re.compile(r":(?:mod|class|func|meth|data|attr|exc):`")
    n_links = 0
    for page in (site / "api").glob("*.html"):
        html = page.read_text()
        text = re.sub(r"<pre.*?</pre>|<code.*?</code>", "", html, flags=re.S)  # the source listings
        assert not roles.findall(text), (page.name, roles.findall(text)[:3])
        n_links += html.count('class="autorefs autorefs-internal"')
    assert n_links >= 50
    env = (site / "api" / "env.html").read_text()
    assert 'href="physics.html#dynrl_cli.world.physics.ContactSpace"' in env


def _python_blocks(page: Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", page.read_text(), flags=re.S | re.M)


def test_analyse_in_python_page_runs_as_written(tmp_path: Path) -> None:
    (tmp_path / "configs").symlink_to(REPO / "configs")
    blocks = _python_blocks(DOCS / "howto" / "analyse-python.md")
    assert len(blocks) == 4  # every snippet of the page runs, in order
    script = tmp_path / "page.py"
    script.write_text("\n\n".join(blocks))
    path = os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    res = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                         text=True, timeout=900, env={**os.environ, "PYTHONPATH": path})
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "results" / "per_seed_curves.png").stat().st_size > 10_000
    assert not list(tmp_path.glob("*.png"))  # the page writes into results/, its scratch folder
    assert "PD - QL after the change:" in res.stdout and "5 seeds" in res.stdout
    detections = float(res.stdout.split("PD detections per run:", 1)[1].split()[0])
    assert detections > 0, res.stdout  # the comparison shows the method, not QL twice
    assert (tmp_path / "results" / "py-compare" / "manifest.jsonl").is_file()


def test_gymnasium_vector_snippet_runs() -> None:
    (block,) = [b for b in _python_blocks(DOCS / "howto" / "gymnasium.md") if "make_vec" in b]
    res = subprocess.run([sys.executable, "-c", block], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("(64, 2)")
