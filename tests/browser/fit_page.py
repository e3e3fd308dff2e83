"""Measures how HTML reports fit the page in headless Chromium, at the widths a user opens
them at (1280 and 900 px), and saves a screenshot of each.

Driven by Playwright for Python with Debian's chromium (no browser download):

    python fit_page.py CHROMIUM ARTEFACT_DIR NAME=REPORT.html [NAME=REPORT.html ...]

Prints one JSON object: per report and width, the page's width against the viewport, every
table (columns, its width against its scroll box, whether the box stays inside the page's
main column) and every figure (its right edge and its drawing's against the main column).
`tests/tests/it/browser.rs` runs it and judges the numbers.
"""

import json
import sys
from pathlib import Path

from playwright.sync_api import sync_playwright

WIDTHS = (1280, 900)
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]

MEASURE = """() => {
  const main = document.querySelector('main');
  const right = main ? main.getBoundingClientRect().right : window.innerWidth;
  const mainStyle = main ? getComputedStyle(main) : null;
  const contentRight = mainStyle ? right - parseFloat(mainStyle.paddingRight) : right;
  const out = {
    page_width: document.documentElement.scrollWidth,
    viewport: window.innerWidth,
    main_right: contentRight,
    tables: [],
    figures: [],
  };
  document.querySelectorAll('table').forEach(t => {
    const box = t.closest('.table-wrap');
    const head = t.querySelector('thead tr');
    out.tables.push({
      id: t.id,
      columns: head ? head.children.length : 0,
      width: t.scrollWidth,
      box_width: box ? box.clientWidth : null,
      box_right: box ? box.getBoundingClientRect().right : t.getBoundingClientRect().right,
    });
  });
  document.querySelectorAll('figure').forEach(f => {
    const svg = f.querySelector('svg');
    out.figures.push({
      name: f.dataset.plot || '',
      right: f.getBoundingClientRect().right,
      drawing_right: svg ? svg.getBoundingClientRect().right : null,
    });
  });
  return out;
}"""


def main():
    chromium, artefacts = sys.argv[1], Path(sys.argv[2])
    reports = [arg.split("=", 1) for arg in sys.argv[3:]]
    artefacts.mkdir(parents=True, exist_ok=True)
    results = {}
    console = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=ARGS)
        for name, path in reports:
            for width in WIDTHS:
                page = browser.new_page(viewport={"width": width, "height": 900})
                page.on("console", lambda m, n=name: console.append(f"{n}: {m.text}"))
                page.goto(Path(path).resolve().as_uri())
                results[f"{name}@{width}"] = page.evaluate(MEASURE)
                page.screenshot(path=str(artefacts / f"{name}-{width}.png"), full_page=True)
                page.close()
        browser.close()
    print(json.dumps({"reports": results, "console": console}))


if __name__ == "__main__":
    main()
