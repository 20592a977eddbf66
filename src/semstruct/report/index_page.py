"""``reports/index.html``: ``reports/README.md`` as a page that opens in a browser with no network."""

from __future__ import annotations

import html
from pathlib import Path

import mistune

from semstruct.core.atomic import atomic_outputs
from semstruct.report.readme import render_readme

__all__ = ["render_index", "write_index"]

_STYLE = """
body { font: 15px/1.45 system-ui, sans-serif; max-width: 1400px; margin: 2em auto; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 1em 0; font-size: 13px; }
th, td { border: 1px solid #ccc; padding: 4px 6px; vertical-align: top; text-align: left; }
th { background: #f3f3f3; }
code { font-size: 12px; background: #f6f6f6; padding: 0 2px; }
details code { display: block; white-space: pre-wrap; word-break: break-word; max-width: 40em; }
img { border: 1px solid #ddd; margin: 2px; }
h2 { border-bottom: 1px solid #ddd; padding-bottom: 0.2em; margin-top: 2em; }
"""


def render_index(root: Path) -> str:
    """The HTML of ``reports/index.html``: the report's Markdown rendered, styles inline, no script.

    Parameters
    ----------
    root : Path
        the repository root.

    Returns
    -------
    str
        a complete HTML document; its links are relative to ``reports/``, as the README's.
    """
    to_html = mistune.create_markdown(escape=False, plugins=["table"])
    body = to_html(render_readme(root))
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        f"<title>{html.escape('semstruct reports')}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n{body}\n</body>\n</html>\n"
    )


def write_index(root: str | Path = ".") -> Path:
    """Write ``<root>/reports/index.html`` (whole or not at all) and return its path.

    Parameters
    ----------
    root : str or Path, optional
        the repository root.

    Returns
    -------
    Path
        the page.
    """
    root = Path(root)
    path = root / "reports" / "index.html"
    with atomic_outputs(path) as (partial,):
        partial.write_text(render_index(root), encoding="utf-8")
    return path
