"""A document built once and rendered both as Markdown and as one standalone HTML page (the report).

Headings get anchors and a table of contents; figures are links to the full-size file (click to enlarge) with
a caption; :meth:`Page.link` and :meth:`Page.links` point at files beside the page (data, the animation, the
docs); table cells may carry a pass/fail mark (:data:`PASS`, :data:`FAIL`); a preformatted block may mark some
of its lines (the report's configuration marks what differs from the default).  Every link is relative to the
page, so the output directory can be moved or zipped whole.

Both renderings are Jinja2 templates (``templates/page.html.j2``, ``templates/page.md.j2``); the Markdown of
paragraphs and table cells is rendered into the HTML by markdown-it-py (CommonMark, raw HTML off).
"""

import re
from functools import lru_cache

from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape
from markdown_it import MarkdownIt
from markupsafe import Markup, escape

__all__ = ["Page", "slug", "PASS", "FAIL"]

PASS = "✓ pass"
FAIL = "✗ FAIL"

_CSS = ("body{font-family:sans-serif;max-width:1150px;margin:auto;padding:1em;line-height:1.4}"
        "table{border-collapse:collapse;font-size:90%;margin:.5em 0}td,th{border:1px solid #bbb;padding:3px 6px;"
        "vertical-align:top}th{background:#f0f0f0}figure{margin:1em 0}figure img{max-width:100%;border:1px solid "
        "#ddd}figcaption{font-size:90%;color:#333}pre{background:#f4f4f4;padding:.5em;overflow:auto;font-size:80%}"
        "nav{background:#f8f8f8;border:1px solid #ddd;padding:.3em 1em;margin:1em 0}nav ul{margin:.2em 0}"
        ".pass{color:#176117;font-weight:bold}.fail{color:#b00;font-weight:bold}code{background:#f4f4f4}"
        "pre mark{background:#ffe58a}")


def slug(text: str) -> str:
    """The anchor of a heading (GitHub's Markdown rule: lower case, punctuation dropped, spaces to '-')."""
    s = re.sub(r"[^\w\- ]", "", text.strip().lower())
    return s.replace(" ", "-")


@lru_cache(maxsize=1)
def _markdown() -> MarkdownIt:
    return MarkdownIt("commonmark", {"html": False})


def _inline(text) -> Markup:
    """HTML of one line of Markdown (links, emphasis, code; escaped otherwise), pass/fail marks styled."""
    s = _markdown().renderInline(str(text))
    for mark, cls in ((PASS, "pass"), (FAIL, "fail")):
        s = s.replace(mark, f"<span class='{cls}'>{mark}</span>")
    return Markup(s)


@lru_cache(maxsize=1)
def _env() -> Environment:
    env = Environment(loader=PackageLoader("eptest_drake.app", "templates"), autoescape=select_autoescape(["html.j2"]),
                      undefined=StrictUndefined, keep_trailing_newline=False)
    env.filters["inline"] = _inline
    return env


def _toc_html(toc: list) -> Markup:
    """Nested lists of the headings (a level-2 heading opens a list inside its level-1 one)."""
    out, level = [], 0
    for lvl, text, a in toc:
        while level < lvl:
            out.append("<ul>")
            level += 1
        while level > lvl:
            out.append("</ul>")
            level -= 1
        out.append(f"<li><a href='#{escape(a)}'>{escape(text)}</a></li>")
    out.append("</ul>" * level)
    return Markup("\n".join(out))


class Page:
    """Blocks added in order (:meth:`h`, :meth:`p`, :meth:`table`, :meth:`image`, :meth:`links`, :meth:`pre`),
    rendered by :meth:`markdown` and :meth:`html`."""

    def __init__(self, title: str):
        self.title = title
        self.blocks = []

    def h(self, level: int, text: str):
        self.blocks.append({"kind": "h", "level": level, "text": text, "anchor": slug(text)})

    def p(self, text: str):
        """A paragraph of Markdown; ``[text](href)`` inside it becomes a link."""
        self.blocks.append({"kind": "p", "text": text})

    def table(self, header: list, rows: list):
        self.blocks.append({"kind": "table", "header": [str(c) for c in header], "rows": rows})

    def image(self, path: str, caption: str, full: str | None = None):
        """A figure shown from ``path`` and linked to ``full`` (default ``path``: the same file, full size)."""
        self.blocks.append({"kind": "img", "path": path, "caption": caption, "full": full or path})

    def links(self, items: list):
        """A list of links: [(href, text, note)]."""
        self.blocks.append({"kind": "links", "entries": items})

    def pre(self, text: str, marked=()):
        """Preformatted text; the lines whose 0-based indices are in ``marked`` are highlighted in the HTML."""
        self.blocks.append({"kind": "pre", "lines": text.rstrip().split("\n"), "marked": set(marked)})

    @staticmethod
    def link(href: str, text: str) -> str:
        """Inline link markup for :meth:`p` and table cells."""
        return f"[{text}]({href})"

    def toc(self) -> list:
        """(level, text, anchor) of every heading."""
        return [(b["level"], b["text"], b["anchor"]) for b in self.blocks if b["kind"] == "h"]

    def markdown(self) -> str:
        return _env().get_template("page.md.j2").render(title=self.title, toc=self.toc(),
                                                        blocks=self.blocks).rstrip("\n") + "\n"

    def html(self) -> str:
        return _env().get_template("page.html.j2").render(title=self.title, css=_CSS, blocks=self.blocks,
                                                          toc_html=_toc_html(self.toc()))
