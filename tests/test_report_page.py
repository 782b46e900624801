"""report.html as a person reads it, in headless Chromium (issue 24).

At a desktop and at a narrow window: no text covers other text, nothing runs past the
window's right edge (a wide table scrolls in its own box, a figure shrinks to the page and
links to its PNG at full size), no text smaller than 12 px, code in running text the size of
the text around it.
"""

from __future__ import annotations

import asyncio
import base64
from pathlib import Path
from typing import Any

import pytest

from stagedecouple.model.parameters import StageParameters
from stagedecouple.report.html import Page, render_report
from stagedecouple.report.reproduce import SECTIONS
from test_explore import OVERLAPS_JS, DevTools, _browser

SHOWN = ("stage", "fig6", "loop", "robust", "assumptions")
"""Sections with every kind of content: a figure, wide tables, code in running text, lists."""

PAGE_JS = r"""
(() => {
  const px = el => parseFloat(getComputedStyle(el).fontSize);
  const small = [];
  for (const el of document.body.querySelectorAll("*")) {
    const own = [...el.childNodes].some(n => n.nodeType === 3 && n.textContent.trim());
    if (own && el.getClientRects().length && px(el) < 12) small.push(el.textContent.slice(0, 40));
  }
  const code = [...document.querySelectorAll("p code, li code")]
    .map(c => px(c) / px(c.parentElement));
  const linked = [...document.querySelectorAll("figure img")]
    .map(img => img.closest("a") ? img.closest("a").getAttribute("href") : null);
  const page = document.documentElement;
  return {small, code, linked, overflow: page.scrollWidth - page.clientWidth,
          figures: [...document.querySelectorAll("figure")]
            .map(f => f.getBoundingClientRect().right - page.clientWidth)};
})()
"""


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("report_page")
    chosen = [s for s in SECTIONS if s.key in SHOWN]
    assert [s.key for s in chosen] != [] and len(chosen) == len(SHOWN)
    built = [(s, s.build(StageParameters())) for s in chosen]
    page = Page("0.0.0", "stagedecouple reproduce --out r", "2026-01-01T00:00:00Z", "Table I",
                ())
    path = folder / "report.html"
    path.write_text(render_report(page, built), encoding="utf-8")
    path.with_suffix(".figures").write_text(
        " ".join(f.name for _, out in built for f in out.figures), "utf-8")
    return path


@pytest.mark.browser
@pytest.mark.parametrize("width", [1280, 700])
def test_the_report_reads_at_a_desktop_and_a_narrow_window(report: Path, width: int,
                                                            tmp_path: Path) -> None:
    binary = _browser()

    async def scenario() -> tuple[Any, Any, bytes]:
        browser = DevTools(binary, tmp_path / "profile")
        try:
            await browser.open()
            await browser.call("Emulation.setDeviceMetricsOverride", width=width, height=900,
                               deviceScaleFactor=1, mobile=False)
            await browser.navigate(report.as_uri(), report.as_uri())
            seen = await browser.js(PAGE_JS), await browser.js(OVERLAPS_JS)
            shot = await browser.call("Page.captureScreenshot", format="png")
            return (*seen, base64.b64decode(shot["data"]))
        finally:
            browser.close()

    page, text, shot = asyncio.run(scenario())
    assert shot.startswith(b"\x89PNG")
    assert text["count"] > 200, text["count"]  # the tables' cells were found
    assert text["overlaps"] == [] and text["cut"] == [], text
    assert page["overflow"] <= 0 and max(page["figures"]) <= 0, page
    assert page["small"] == [], page["small"]
    assert page["code"] and min(page["code"]) >= 0.9, page["code"]
    figures = report.with_suffix(".figures").read_text("utf-8").split()
    assert sorted(page["linked"]) == sorted(f"{name}.png" for name in figures)
