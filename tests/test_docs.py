"""The documentation site (mkdocs.yml, docs/): it builds with no warning, shows every example
and every public package, has no dead link or anchor, and its commands are valid.

The strict build (``mkdocs build --strict``) already fails on a broken Markdown link or anchor,
a missing included file and a docstring griffe cannot read; these tests add what it does not
check: the links that the API pages make from docstrings (mkdocstrings/autorefs) and the
generated pages, that nothing was left out, and that the command lines the pages show parse.
The docs extra is required, not optional: ``make test`` installs it (``.[docs]``).
"""

from __future__ import annotations

import html
import importlib
import importlib.util
import os
import re
import shlex
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))

# API page (site folder under api/) of every public package and of the two documented modules
SUBPACKAGES = sorted(p.parent.name for p in (ROOT / "jaxpivot").glob("*/__init__.py")
                     if p.parent.name != "cli")  # fmt: skip
API = {"jaxpivot": "jaxpivot", "jaxpivot.cache": "cache", "jaxpivot.errors": "errors",
       **{f"jaxpivot.{name}": name for name in SUBPACKAGES}}  # fmt: skip


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The site, built strictly into a temporary folder; the build's output must be clean."""
    assert importlib.util.find_spec("mkdocs") is not None, (
        "mkdocs is not installed: pip install '.[docs]' (make test installs it)"
    )
    out = tmp_path_factory.mktemp("site")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)  # fmt: skip
    log = done.stdout + done.stderr
    assert done.returncode == 0, log[-5000:]
    assert "WARNING" not in log and "ERROR" not in log, log[-5000:]
    return out


class _Page(HTMLParser):
    """The ids, the links and the text of one HTML page."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.hrefs: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if attrs.get("id"):
            self.ids.add(attrs["id"])
        if tag == "a" and attrs.get("href"):
            self.hrefs.append(attrs["href"])

    def handle_data(self, data):
        self.text.append(data)


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def _squash(text: str) -> str:
    return re.sub(r"\s+", " ", text).strip()


def test_every_example_is_shown_verbatim(site):
    text = _squash("".join(_parse(site / "examples.html").text))
    assert EXAMPLES, "no examples found"
    for script in EXAMPLES:
        assert _squash(script.read_text()) in text, f"{script.name} is not on the examples page"


def test_every_public_package_has_its_api_page(site):
    for package, folder in API.items():
        page = site / "api" / f"{folder}.html"
        assert page.exists(), f"no API page for {package}"
    nav = _parse(site / "index.html").hrefs
    for folder in API.values():  # and each is in the navigation
        assert any(h.endswith(f"api/{folder}.html") for h in nav), folder


def _exports(package: str) -> dict[str, str]:
    """Public name -> defining module: the export table, ``__all__``, or the classes defined."""
    module = importlib.import_module(package)
    if hasattr(module, "_EXPORTS"):
        return dict(module._EXPORTS)
    if hasattr(module, "__all__"):
        return {name: package for name in module.__all__}
    return {name: package for name, value in vars(module).items()
            if isinstance(value, type) and value.__module__ == package}  # fmt: skip


def test_every_exported_name_is_rendered_once(site):
    """Each name of a package's export table is on the page of the package that defines it
    (a heading whose id is the defining module's path), and the others link to it."""
    seen: dict[str, str] = {}
    for package, folder in API.items():
        page = _parse(site / "api" / f"{folder}.html")
        for name, where in _exports(package).items():
            anchor = f"{where}.{name}"
            if anchor in page.ids:
                assert anchor not in seen, (anchor, seen.get(anchor), folder)
                seen[anchor] = folder
            else:  # a re-export: a link to the page that renders it
                assert any(h.endswith(f"#{anchor}") for h in page.hrefs), (package, name)
    assert seen["jaxpivot.pivot.dynamics.swing"] == "pivot"
    assert seen["jaxpivot.errors.InvalidInputError"] == "errors"
    assert len(seen) >= 150, len(seen)


def dead_links(site: Path) -> list[str]:
    """Links of the built ``site`` to a page or an anchor (``id``) that is not there."""
    pages = {p.resolve(): _parse(p) for p in site.rglob("*.html")}
    bad = []
    for path, page in pages.items():
        for href in page.hrefs:
            parts = urlsplit(href)
            if parts.scheme or parts.netloc or href.startswith(("mailto:", "javascript:")):
                continue
            if not parts.path:
                target = path
            elif parts.path.startswith("/"):  # site-absolute (the 404 page's links)
                target = (site / unquote(parts.path).lstrip("/")).resolve()
            else:
                target = (path.parent / unquote(parts.path)).resolve()
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                bad.append(f"{path.relative_to(site.resolve())}: {href} (no such file)")
            elif parts.fragment and target.suffix == ".html":
                if unquote(parts.fragment) not in pages[target].ids:
                    bad.append(f"{path.relative_to(site.resolve())}: {href} (no such anchor)")
    return bad


def test_no_link_points_to_a_missing_page_or_anchor(site):
    assert len(list(site.rglob("*.html"))) > 20
    bad = dead_links(site)
    assert not bad, "\n".join(bad[:30])


def test_the_link_check_finds_a_dead_anchor_and_page(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "index.html").write_text(
        '<h1 id="top">x</h1><a href="a/#here">ok</a>'
        '<a href="#top">ok</a><a href="a/#gone">no</a>'
        '<a href="b/">no</a><a href="https://x.org/#y">ext</a>'
    )
    (tmp_path / "a" / "index.html").write_text('<p id="here">y</p><a href="../#top">ok</a>')
    assert sorted(dead_links(tmp_path)) == [
        "index.html: a/#gone (no such anchor)",
        "index.html: b/ (no such file)",
    ]


def test_docstring_roles_became_links_or_code(site):
    """No Sphinx role (``:class:`X```) shows as text; a role naming a rendered object links."""
    page = (site / "api" / "task.html").read_text(encoding="utf-8")
    assert not re.search(r":(class|func|meth|mod|attr):", html.unescape(page))
    sim = (site / "api" / "sim.html").read_text(encoding="utf-8")
    assert re.search(r'<a class="autorefs autorefs-(internal|external)"[^>]*href="[^"]*#', sim)


def _commands(text: str) -> list[str]:
    """Every ``jaxpivot ...`` command line in the ``sh`` code blocks of a Markdown text."""
    out = []
    for block in re.findall(r"^```sh\n(.*?)^```", text, re.S | re.M):
        joined = block.replace("\\\n", " ")
        for line in joined.splitlines():
            line = line.split("#", 1)[0].strip()
            if line.startswith("cd ") and "&&" in line:
                line = line.split("&&", 1)[1].strip()
            if line.startswith("jaxpivot "):
                out.append(line)
    return out


def test_the_commands_the_pages_show_parse():
    """Each ``jaxpivot`` command in the docs and the README is accepted by the parser."""
    from jaxpivot.cli.app import build_parser

    sources = [ROOT / "README.md", *DOCS.rglob("*.md")]
    commands = [c for s in sources for c in _commands(s.read_text(encoding="utf-8"))]
    assert len(commands) >= 15, commands
    for command in commands:
        argv = shlex.split(command)[1:]
        try:
            build_parser().parse_args(argv)
        except SystemExit as exc:
            pytest.fail(f"{command!r} does not parse (exit {exc.code})")


def test_a_broken_anchor_fails_the_build(tmp_path):
    """The strict build's own net, with this site's validation settings: a page linking to a
    missing anchor fails it."""
    import yaml

    validation = yaml.safe_load((ROOT / "mkdocs.yml").read_text())["validation"]
    assert validation["anchors"] == "warn"
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text("# Home\n\n[there](other.md#nowhere)\n")
    (docs / "other.md").write_text("# Other\n\n## Somewhere\n")
    config = tmp_path / "mkdocs.yml"
    config.write_text(yaml.safe_dump({"site_name": "t", "validation": validation}))
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(config),
         "--site-dir", str(tmp_path / "site")],
        capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode != 0
    assert "nowhere" in done.stdout + done.stderr


def test_make_demo_can_run_again():
    """The Makefile's demo recipe writes into its own demo_out/ with --force, so a second
    `make demo` replaces the first one's files instead of stopping on "not empty"; the
    command it runs parses."""
    import re
    import shlex

    from jaxpivot.cli.app import build_parser

    recipe = re.search(r"^demo:.*\n\t(.+)$", (ROOT / "Makefile").read_text(), re.M)
    assert recipe, "the Makefile has no demo target"
    argv = shlex.split(recipe.group(1).replace("$(VENV)/bin/", ""))
    assert argv[0] == "jaxpivot" and argv[1] == "demo", argv
    args = build_parser().parse_args(argv[1:])
    assert args.force and args.out == "demo_out", vars(args)
