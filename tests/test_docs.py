"""The documentation's sources are complete, without building them (the build is CI's last step).

* every name of the packages' ``__all__`` (``lmpc_cvx``, its public subpackages, ``solvers``) is
  documented by the API reference that ``docs/_ext/apigen.py`` writes, under one name only;
* every guide is in the table of contents, and every example in the gallery's order;
* the README keeps what the documentation and CI rely on.
"""

from __future__ import annotations

import importlib
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


@pytest.fixture(scope="module")
def apigen() -> Iterator[ModuleType]:
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        yield importlib.import_module("apigen")
    finally:
        sys.path.remove(str(DOCS / "_ext"))


def test_every_exported_name_is_in_the_api_reference(apigen: ModuleType, tmp_path: Path) -> None:
    modules = apigen.write(tmp_path)
    sources = "\n".join(p.read_text() for p in tmp_path.glob("*.rst"))
    documented = apigen.documented_names(modules)
    missing = []
    for package in apigen.PACKAGES:
        module = importlib.import_module(package)
        for name in module.__all__:
            if name == "__version__":
                ok = f".. py:data:: {name}" in sources
            else:
                obj = getattr(module, name)
                entries = [
                    e
                    for info in modules.values()
                    for e in info.entries
                    if e.name == name and getattr(info.module, e.name, None) is obj
                ]
                # documented once, and listed (by its last component) on the package's page
                ok = len(entries) == 1 and entries[0].documented_as in documented
                page = (tmp_path / f"{package}.rst").read_text()
                ok = ok and re.search(rf"^\s+~?[\w.]*\b{re.escape(name)}$", page, re.MULTILINE) is not None
            if not ok:
                missing.append(f"{package}.{name}")
    assert not missing, f"not in the API reference: {missing}"
    assert "lmpc_cvx.LMPC" in documented and "lmpc_cvx.control.lmpc.LMPC" not in documented  # under its public name


def test_every_public_module_has_a_page(apigen: ModuleType, tmp_path: Path) -> None:
    modules = apigen.write(tmp_path)
    for name in (
        "lmpc_cvx.formulation",
        "lmpc_cvx.formulation.condensed",
        "lmpc_cvx.control.certify",
        "lmpc_cvx.control.nmpc",
        "lmpc_cvx.theory",
        "solvers.qp",
    ):
        assert name in modules
    for name in modules:
        assert f".. automodule:: {name}" in (tmp_path / f"{name}.rst").read_text()
    listing = (tmp_path / "modules.rst").read_text()
    assert all(f"   {m}\n" in listing for m in modules if m not in apigen.PACKAGES)


def test_every_guide_is_in_the_table_of_contents() -> None:
    index = (DOCS / "index.md").read_text()
    for page in DOCS.glob("*.md"):
        if page.stem != "index":
            assert re.search(rf"^{page.stem}$", index, re.MULTILINE), f"{page.name} is not in docs/index.md's toctree"


def test_every_example_is_in_the_gallery_order() -> None:
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        order = importlib.import_module("gallery_order").ORDER
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    assert sorted(order) == sorted(p.name for p in (ROOT / "examples").glob("*.py"))
    for script in order:
        text = (ROOT / "examples" / script).read_text()
        title = text.split('"""')[1].strip().splitlines()
        assert len(title) >= 2 and set(title[1]) == {"="} and len(title[1]) >= len(title[0]), script


def test_readme_keeps_the_commands_and_the_speed_block() -> None:
    readme = (ROOT / "README.md").read_text()
    assert 'pip install ".[all]" && lmpc-cvx reproduce --out results' in readme
    assert 'pip install ".[test]" && python -m pytest -q' in readme
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'pip install ".[test]" && python -m pytest -q' in ci  # CI runs the README's test command
    assert readme.count("<!-- speed-table:start -->") == 1 and readme.count("<!-- speed-table:end -->") == 1
    start, end = readme.index("<!-- speed-table:start -->"), readme.index("<!-- speed-table:end -->")
    assert start < end and "## Speed" in readme[:start] and "lmpc-cvx bench" in readme[start:end]
    assert "<!-- speed-table:start -->" in (DOCS / "performance.md").read_text()  # included there


def test_readme_keeps_the_horizon_block_and_its_figure() -> None:
    """The block ``bench-table`` fills from a ``bench --horizons`` file, once, under the speed section."""
    readme = (ROOT / "README.md").read_text()
    assert readme.count("<!-- horizon-table:start -->") == 1 and readme.count("<!-- horizon-table:end -->") == 1
    start, end = readme.index("<!-- horizon-table:start -->"), readme.index("<!-- horizon-table:end -->")
    assert readme.index("<!-- speed-table:end -->") < start < end
    performance = (DOCS / "performance.md").read_text()
    assert "<!-- horizon-table:start -->" in performance  # included there
    for text, figure in ((readme, "docs/figures/bench_horizons.png"), (performance, "figures/bench_horizons.png")):
        assert f"({figure})" in text
    assert (DOCS / "figures" / "bench_horizons.png").read_bytes()[:4] == b"\x89PNG"


#: the widest code line that the documentation's HTML shows without scrolling
CODE_COLUMNS = 88


def _code_lines(path: Path) -> Iterator[tuple[int, str]]:
    """``(line number, line)`` of the code blocks of a Markdown or reST file: fenced blocks
    (MyST directives such as ``{include}`` or ``{toctree}`` are not code, ``{code-block}``
    is) and reST ``.. code-block::`` directives."""
    lines = path.read_text().splitlines()
    fence: str | None = None  # the fence of the block the line is in
    code = False  # whether that block is code
    indent: int | None = None  # the directive's indentation, inside a reST code block
    for number, line in enumerate(lines, 1):
        stripped = line.strip()
        if fence is not None:
            if stripped.startswith(fence) and set(stripped) == {fence[0]}:
                fence = None
            elif code:
                yield number, line
            continue
        opening = re.match(r"\s*(`{3,}|~{3,})\s*(\S*)", line)
        if opening:
            fence, info = opening.group(1), opening.group(2)
            code = not info.startswith("{") or info.startswith(("{code-block}", "{code}"))
            continue
        if indent is not None:
            if stripped and len(line) - len(line.lstrip()) <= indent:
                indent = None
            else:
                if stripped and not stripped.startswith(":"):
                    yield number, line
                continue
        if re.match(r"\s*\.\. (code-block|code|sourcecode)::", line):
            indent = len(line) - len(line.lstrip())


def test_code_blocks_and_examples_fit_the_html_width() -> None:
    """No line of a code block of the README and the guides, and no line of an example,
    is wider than :data:`CODE_COLUMNS` (the HTML cuts wider ones; prose lines may be long)."""
    sources = [ROOT / "README.md", *sorted(DOCS.glob("*.md")), *sorted(DOCS.glob("*.rst"))]
    wide = [
        f"{path.relative_to(ROOT)}:{number}: {len(line)} columns"
        for path in sources
        for number, line in _code_lines(path)
        if len(line) > CODE_COLUMNS
    ]
    wide += [
        f"{path.relative_to(ROOT)}:{number}: {len(line)} columns"
        for path in sorted((ROOT / "examples").glob("*.py"))
        for number, line in enumerate(path.read_text().splitlines(), 1)
        if len(line) > CODE_COLUMNS
    ]
    assert not wide, "\n".join(wide)
    assert any(True for _ in _code_lines(ROOT / "README.md"))  # the README's blocks are read


def test_the_code_block_reader_finds_the_blocks(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    page.write_text(
        "prose " * 30
        + "\n\n```bash\nlmpc-cvx reproduce\n```\n\n```{toctree}\nusage\n```\n\n"
        + "````{code-block} python\nx = 1\n````\n\n```{eval-rst}\n.. code-block:: text\n\n   out\n\nafter\n```\n"
    )
    assert [line for _, line in _code_lines(page)] == ["lmpc-cvx reproduce", "x = 1"]
    rst = tmp_path / "page.rst"
    rst.write_text("Title\n\n.. code-block:: python\n   :caption: c\n\n   y = 2\n\n   z = 3\nprose\n")
    assert [line for _, line in _code_lines(rst)] == ["   y = 2", "   z = 3"]


def _conf_value(name: str) -> object:
    """A literal assigned in ``docs/conf.py`` (read, not run: running it writes the API pages)."""
    import ast

    for node in ast.parse((DOCS / "conf.py").read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == name for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f"docs/conf.py assigns no {name}")


def test_the_top_navigation_fits_one_row() -> None:
    """The theme's top bar shows the first guides' titles before its "More" menu: short
    titles keep them on one row next to the search button (at 1280 px, 60 characters)."""
    index = (DOCS / "index.md").read_text()
    toctree = re.search(r"```\{toctree\}\n(.*?)```", index, re.DOTALL)
    assert toctree is not None
    pages = [line.strip() for line in toctree.group(1).splitlines() if line.strip() and not line.startswith(":")]
    titles = [(DOCS / f"{page}.md").read_text().splitlines()[0].removeprefix("# ") for page in pages]
    shown = _conf_value("html_theme_options")["header_links_before_dropdown"]  # type: ignore[index]
    assert sum(len(title) for title in titles[:shown]) <= 60, titles[:shown]
    assert max(len(title) for title in titles) <= 16, titles


def test_gallery_figures_are_shown_at_the_article_width() -> None:
    """An example that shows several figures in one block has them one a row (not as
    thumbnails side by side), and the examples' pages leave the left sidebar out."""
    for path in (ROOT / "examples").glob("*.py"):
        text = path.read_text()
        if "def show(" in text:  # shows the PNG files it wrote, in a loop
            assert 'sphinx_gallery_multi_image = "single"' in text, path.name
    assert _conf_value("html_sidebars") == {"*": [], "auto_examples/*": []}
