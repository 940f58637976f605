"""A minimal HTML report that ties a run's files together (images inline, tables, links)."""

from __future__ import annotations

import html
import os
from collections.abc import Sequence
from pathlib import Path

from firebot._io import atomic_write_text


def html_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    def fmt(v: object) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return html.escape(str(v))

    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{fmt(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def write_report(
    path: str | os.PathLike,
    title: str,
    sections: Sequence[tuple[str, str]],
) -> Path:
    """Write ``path`` (HTML). ``sections`` are (heading, html body) pairs; use ``image()`` and
    ``html_table()`` to build bodies. Image paths are relative to the report's folder."""
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px;"
        "text-align:right}img{max-width:100%}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
    ]
    for heading, body in sections:
        parts.append(f"<h2>{html.escape(heading)}</h2>{body}")
    parts.append("</body></html>")
    return atomic_write_text(path, "\n".join(parts))


def image(src: str, alt: str = "") -> str:
    return f"<p><img src='{html.escape(src)}' alt='{html.escape(alt)}'></p>"
