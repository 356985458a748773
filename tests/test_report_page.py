"""The report's page: Jinja2 templates for Markdown and HTML, Markdown in paragraphs and cells rendered by
markdown-it-py, and the configuration section marking what differs from the default."""

import re

from eptest_drake.app.config_section import config_differences, config_section, line_keys
from eptest_drake.app.page import FAIL, PASS, Page, slug
from eptest_drake.config import default_config, dump_config, load_config


def _page():
    p = Page("T")
    p.h(1, "One's <head>")
    p.p("see [the data](a/b.json) & `code` < 3 and " + PASS)
    p.table(["x", "y"], [[1, FAIL], ["c|d", Page.link("f.csv", "f")]])
    p.image("g.png", "a figure")
    p.links([("h.json", "h", "note")])
    p.pre("a: 1\nb: <2>\nc: 3\n", marked=[1])
    return p


def test_html_escapes_renders_links_and_marks_lines():
    html = _page().html()
    assert "<h2 id='ones-head'>One&#39;s &lt;head&gt;</h2>" in html and "href='#ones-head'" in html
    assert '<a href="a/b.json">the data</a> &amp; <code>code</code> &lt; 3' in html
    assert f"<span class='pass'>{PASS}</span>" in html and f"<span class='fail'>{FAIL}</span>" in html
    assert "<figure><a href='g.png' title='click to enlarge'><img src='g.png'" in html
    assert "<pre>a: 1\n<mark>b: &lt;2&gt;</mark>\nc: 3\n</pre>" in html
    assert "<script" not in html


def test_markdown_has_the_toc_the_table_and_the_text_unchanged():
    md = _page().markdown()
    assert md.startswith("# T\n\n## Contents\n\n- [One's <head>](#ones-head)\n")
    assert "| x | y |\n|---|---|\n| 1 | ✗ FAIL |\n| c/d | [f](f.csv) |\n" in md
    assert "- [h](h.json): note\n" in md and md.endswith("```\na: 1\nb: <2>\nc: 3\n```\n")
    assert slug("One's <head>") == "ones-head"


def test_config_differences_are_the_edited_settings():
    text = dump_config(load_config(text="simulation: {duration_s: 15.0}\ncampaign: {falls: 2}\n"))
    default = dump_config(default_config())
    d = config_differences(text, default)
    assert d == [("simulation.duration_s", 15.0, default_config().simulation.duration_s),
                 ("campaign.falls", 2, default_config().campaign.falls)]
    assert config_differences(default, default) == []


def test_every_line_of_the_yaml_belongs_to_its_dotted_key():
    text = "a:\n  b: 1\n  c:\n  - [1, 2]\n  - [3, 4]\n  d:\n    e: x\nf: 2\n"
    assert line_keys(text) == ["a", "a.b", "a.c", "a.c", "a.c", "a.d", "a.d.e", "f"]


def test_config_section_tables_and_highlights_only_the_differences():
    text = dump_config(load_config(text="campaign: {falls: 3}\nsweep: {cm_offset_directions: [[1.0, 0.0, 0.0]]}"))
    page = Page("T")
    assert [k for k, _, _ in config_section(page, text)] == ["sweep.cm_offset_directions", "campaign.falls"]
    html = page.html()
    assert re.findall(r"<mark>([^<]*)</mark>", html) == ["  cm_offset_directions:", "  - [1.0, 0.0, 0.0]",
                                                          "  falls: 3"]
    assert "<td><code>campaign.falls</code></td><td><code>3</code></td>" in html
