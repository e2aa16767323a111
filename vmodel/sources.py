"""The project files a report cites, for its links: where a traced block is defined, and each
cited file rendered as a highlighted HTML page with an anchor per line.

A report links a requirement to the line of its YAML file, to the lines of the generated C that
implement it, and to the ``add`` call in the model that defines each traced block. Links into the
project tree break when the report folder is archived or moved, so :func:`write_source_pages`
copies each cited file into the report as ``src/<path>.html``: the file's text, highlighted by
Pygments, every line numbered and anchored as ``#L<n>`` (the anchor GitHub uses), the cited lines
marked. A file outside the project root is cited as text only.
"""
from __future__ import annotations

import html
import os
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Callable, Iterable

from mbd.diagram import Diagram
from mbd.scenario import build_scenario, scenarios_of

__all__ = ["block_sources", "SourcePages", "write_source_pages", "SOURCE_DIR"]

#: the report's folder of rendered source files
SOURCE_DIR = "src"


def block_sources(module: ModuleType, paths: Iterable[str], relative: Callable[[Path], str]) -> dict[str, str]:
    """Block path (relative to a scenario diagram's root, as requirements trace them) ->
    ``"<file>:<line>"`` of the ``add`` call that put the block into its diagram (recorded by
    :meth:`mbd.diagram.Diagram.add`), searched in the module's scenario diagrams in their order;
    ``relative`` makes the file name relative to the project. A path no scenario has is left out."""
    wanted = list(dict.fromkeys(paths))
    found: dict[str, str] = {}
    for sc in scenarios_of(module).values():
        if len(found) == len(wanted):
            break
        root = build_scenario(module, sc)
        for path in wanted:
            if path in found:
                continue
            where = _source_of(root, path)
            if where is not None:
                found[path] = f"{relative(Path(where[0]))}:{where[1]}"
    return found


def _source_of(root: Diagram, path: str) -> tuple[str, int] | None:
    *parents, name = path.split("/")
    d: object = root
    for part in parents:
        d = d.children.get(part) if isinstance(d, Diagram) else None
    if not isinstance(d, Diagram) or name not in d.children:
        return None
    return d.source_of(name)


@dataclass
class SourcePages:
    """The project files a report cites (relative to ``root``) and the lines of each it cites."""

    root: Path
    lines: dict[str, set[int]] = field(default_factory=dict)

    def cite(self, file: str, line: int | None) -> str | None:
        """Record a citation of ``file`` (at ``line``); the report's relative path of its page,
        ``src/<file>.html``, or None when the file is not a readable file inside the root."""
        path = (self.root / file).resolve()
        try:
            rel = path.relative_to(self.root.resolve()).as_posix()
        except ValueError:
            return None
        if not path.is_file():
            return None
        cited = self.lines.setdefault(rel, set())
        if line is not None:
            cited.add(line)
        return page_name(rel)


def page_name(rel: str) -> str:
    """The report-relative name of the page of the project file ``rel``."""
    return f"{SOURCE_DIR}/{rel}.html"


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; font: 13px/1.5 ui-monospace, SFMono-Regular, Menlo, Consolas, monospace; color: #1f2328; }}
header {{ position: sticky; top: 0; background: #f6f8fa; border-bottom: 1px solid #d0d7de; padding: 8px 16px;
          font-family: system-ui, sans-serif; font-size: 14px; }}
header a {{ color: #0969da; text-decoration: none; }}
table.src {{ border-collapse: collapse; width: 100%; }}
table.src td {{ padding: 0 12px; vertical-align: top; white-space: pre; }}
td.n {{ text-align: right; color: #8c959f; user-select: none; width: 1%; border-right: 1px solid #d0d7de; }}
td.n a {{ color: inherit; text-decoration: none; }}
tr {{ scroll-margin-top: 48px; }}     /* a #L<n> target is not hidden under the sticky header */
tr.cited td {{ background: #fff8c5; }}
tr:target td {{ background: #ffd33d; }}
tr:target td.n {{ color: #1f2328; font-weight: 700; }}
{css}
</style>
</head>
<body>
<header><a href="{back}">&larr; report</a> &middot; <strong>{title}</strong>
 &middot; <span style="color:#57606a">a copy made when the report was written; cited lines are highlighted</span></header>
<table class="src"><tbody>
{rows}
</tbody></table>
</body>
</html>
"""


def _highlighted_lines(text: str, filename: str) -> list[str]:
    """The text as HTML, one string per line, highlighted by the lexer Pygments picks for the
    file name (plain when it knows none)."""
    from pygments import highlight
    from pygments.formatters import HtmlFormatter
    from pygments.lexers import get_lexer_for_filename
    from pygments.util import ClassNotFound

    suffix = Path(filename).suffix
    try:
        # the lexers of the files a report cites, by name: finding one by file name first loads
        # Pygments' table of every lexer it has (most of a second)
        if suffix in (".c", ".h"):
            from pygments.lexers.c_cpp import CLexer as lexer_class
        elif suffix == ".py":
            from pygments.lexers.python import PythonLexer as lexer_class
        elif suffix in (".yaml", ".yml"):
            from pygments.lexers.data import YamlLexer as lexer_class
        else:
            lexer_class = type(get_lexer_for_filename(filename))
        lexer = lexer_class(stripnl=False, ensurenl=False)
    except ClassNotFound:
        return [html.escape(line) for line in text.split("\n")]
    # nowrap: bare <span>s, no <pre>; a token spanning lines (a block comment) is closed and
    # reopened at each line break below, so every line is valid HTML on its own
    body = highlight(text, lexer, HtmlFormatter(nowrap=True))
    lines: list[str] = []
    open_spans: list[str] = []
    for raw in body.split("\n"):
        line = "".join(open_spans) + raw
        for tag in _tags(raw):
            if tag.startswith("</"):
                if open_spans:
                    open_spans.pop()
            else:
                open_spans.append(tag)
        lines.append(line + "</span>" * len(open_spans))
    return lines


def _tags(fragment: str) -> list[str]:
    import re

    return re.findall(r"<span[^>]*>|</span>", fragment)


def write_source_pages(pages: SourcePages, out: Path) -> list[Path]:
    """Render every cited file into ``out/src/<file>.html`` (module docstring); the pages written."""
    from pygments.formatters import HtmlFormatter

    css = HtmlFormatter().get_style_defs("table.src")
    written = []
    for rel, cited in sorted(pages.lines.items()):
        text = (pages.root / rel).read_text(encoding="utf-8", errors="replace")
        if text.endswith("\n"):
            text = text[:-1]
        rows = []
        for n, line in enumerate(_highlighted_lines(text, rel), 1):
            cls = ' class="cited"' if n in cited else ""
            rows.append(f'<tr id="L{n}"{cls}><td class="n"><a href="#L{n}">{n}</a></td><td>{line}</td></tr>')
        target = out / page_name(rel)
        target.parent.mkdir(parents=True, exist_ok=True)
        back = Path(os.path.relpath(out / "index.html", target.parent)).as_posix()
        target.write_text(_PAGE.format(title=html.escape(rel), css=css, back=html.escape(back), rows="\n".join(rows)),
                          encoding="utf-8")
        written.append(target)
    return written
