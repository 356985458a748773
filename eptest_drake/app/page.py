"""A document built once and rendered both as Markdown and as one standalone HTML page (the report).

Headings get anchors and a table of contents; figures are links to the full-size file (click to enlarge) with
a caption; :meth:`Page.link` and :meth:`Page.links` point at files beside the page (data, the animation, the
docs); table cells may carry a pass/fail mark (:data:`PASS`, :data:`FAIL`).  Every link is relative to the page,
so the output directory can be moved or zipped whole.
"""

import html
import re

__all__ = ["Page", "slug", "PASS", "FAIL"]

PASS = "✓ pass"
FAIL = "✗ FAIL"

_CSS = ("body{font-family:sans-serif;max-width:1150px;margin:auto;padding:1em;line-height:1.4}"
        "table{border-collapse:collapse;font-size:90%;margin:.5em 0}td,th{border:1px solid #bbb;padding:3px 6px;"
        "vertical-align:top}th{background:#f0f0f0}figure{margin:1em 0}figure img{max-width:100%;border:1px solid "
        "#ddd}figcaption{font-size:90%;color:#333}pre{background:#f4f4f4;padding:.5em;overflow:auto;font-size:80%}"
        "nav{background:#f8f8f8;border:1px solid #ddd;padding:.3em 1em;margin:1em 0}nav ul{margin:.2em 0}"
        ".pass{color:#176117;font-weight:bold}.fail{color:#b00;font-weight:bold}code{background:#f4f4f4}")


def slug(text: str) -> str:
    """The anchor of a heading (GitHub's Markdown rule: lower case, punctuation dropped, spaces to '-')."""
    s = re.sub(r"[^\w\- ]", "", text.strip().lower())
    return s.replace(" ", "-")


class Page:
    """Blocks added in order (:meth:`h`, :meth:`p`, :meth:`table`, :meth:`image`, :meth:`links`, :meth:`pre`),
    rendered by :meth:`markdown` and :meth:`html`."""

    def __init__(self, title: str):
        self.title = title
        self.blocks = []

    def h(self, level: int, text: str):
        self.blocks.append(("h", level, text))

    def p(self, text: str):
        """A paragraph; ``[text](href)`` inside it becomes a link."""
        self.blocks.append(("p", text))

    def table(self, header: list, rows: list):
        self.blocks.append(("table", header, rows))

    def image(self, path: str, caption: str, full: str | None = None):
        """A figure shown from ``path`` and linked to ``full`` (default ``path``: the same file, full size)."""
        self.blocks.append(("img", path, caption, full or path))

    def links(self, items: list):
        """A list of links: [(href, text, note)]."""
        self.blocks.append(("links", items))

    def pre(self, text: str):
        self.blocks.append(("pre", text))

    @staticmethod
    def link(href: str, text: str) -> str:
        """Inline link markup for :meth:`p` and table cells."""
        return f"[{text}]({href})"

    def toc(self) -> list:
        """(level, text, anchor) of every heading."""
        return [(b[1], b[2], slug(b[2])) for b in self.blocks if b[0] == "h"]

    # ---- Markdown
    def markdown(self) -> str:
        out = [f"# {self.title}", "", "## Contents", ""]
        out += [f"{'  ' * (lvl - 1)}- [{text}](#{a})" for lvl, text, a in self.toc()]
        out.append("")
        for b in self.blocks:
            if b[0] == "h":
                out += ["#" * (b[1] + 1) + " " + b[2], ""]
            elif b[0] == "p":
                out += [b[1], ""]
            elif b[0] == "table":
                out.append("| " + " | ".join(map(str, b[1])) + " |")
                out.append("|" + "---|" * len(b[1]))
                out += ["| " + " | ".join(str(c).replace("|", "/") for c in r) + " |" for r in b[2]]
                out.append("")
            elif b[0] == "img":
                out += [f"[![{b[2]}]({b[1]})]({b[3]})", "", f"*{b[2]}*", ""]
            elif b[0] == "links":
                out += [f"- [{text}]({href})" + (f": {note}" if note else "") for href, text, note in b[1]]
                out.append("")
            elif b[0] == "pre":
                out += ["```", b[1].rstrip(), "```", ""]
        return "\n".join(out)

    # ---- HTML
    @staticmethod
    def _inline(text: str) -> str:
        """Escaped text with ``[text](href)`` links and pass/fail marks styled."""
        parts, pos = [], 0
        for m in re.finditer(r"\[([^\]]+)\]\(([^)\s]+)\)", text):
            parts.append(html.escape(text[pos:m.start()]))
            parts.append(f"<a href='{html.escape(m.group(2))}'>{html.escape(m.group(1))}</a>")
            pos = m.end()
        parts.append(html.escape(text[pos:]))
        s = "".join(parts)
        return s.replace(PASS, f"<span class='pass'>{PASS}</span>").replace(FAIL, f"<span class='fail'>{FAIL}</span>")

    def html(self) -> str:
        e, il = html.escape, self._inline
        out = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
               "<meta name='viewport' content='width=device-width, initial-scale=1'>",
               f"<title>{e(self.title)}</title>", f"<style>{_CSS}</style>", "</head><body>",
               f"<h1>{e(self.title)}</h1>", "<nav><strong>Contents</strong>"]
        level = 0
        for lvl, text, a in self.toc():
            while level < lvl:
                out.append("<ul>")
                level += 1
            while level > lvl:
                out.append("</ul>")
                level -= 1
            out.append(f"<li><a href='#{a}'>{e(text)}</a></li>")
        out += ["</ul>" * level, "</nav>"]
        for b in self.blocks:
            if b[0] == "h":
                out.append(f"<h{b[1] + 1} id='{slug(b[2])}'>{e(b[2])}</h{b[1] + 1}>")
            elif b[0] == "p":
                out.append(f"<p>{il(b[1])}</p>")
            elif b[0] == "table":
                out.append("<table><tr>" + "".join(f"<th>{e(str(c))}</th>" for c in b[1]) + "</tr>")
                out += ["<tr>" + "".join(f"<td>{il(str(c))}</td>" for c in r) + "</tr>" for r in b[2]]
                out.append("</table>")
            elif b[0] == "img":
                out.append(f"<figure><a href='{e(b[3])}' title='click to enlarge'><img src='{e(b[1])}' "
                           f"alt='{e(b[2])}'></a><figcaption>{e(b[2])}</figcaption></figure>")
            elif b[0] == "links":
                out.append("<ul>" + "".join(f"<li><a href='{e(href)}'>{e(text)}</a>" + (f": {il(note)}" if note
                                            else "") + "</li>" for href, text, note in b[1]) + "</ul>")
            elif b[0] == "pre":
                out.append(f"<pre>{e(b[1])}</pre>")
        out.append("</body></html>")
        return "\n".join(out)
