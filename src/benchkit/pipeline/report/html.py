"""The report's HTML pieces: tables, embedded PNGs, relative links to the files a section shows."""

from __future__ import annotations

import base64
import html
import io
import os
from pathlib import Path
from urllib.parse import quote

CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;color:#222;line-height:1.4}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #ccc;padding:.25em .6em;text-align:right}
th{background:#f3f3f3}td.l,th.l{text-align:left}img{max-width:100%;border:1px solid #eee;margin:.4em 0}
caption{caption-side:top;text-align:left;font-size:.9em;color:#444;padding:.2em 0;max-width:1000px}
.muted{color:#777;font-size:.9em}.bad{color:#a00}.warn{color:#a60}code{background:#f5f5f5;padding:0 .2em}
.files{font-size:.9em;color:#555}.files a{margin-right:.8em}"""

esc = html.escape


def img(path: Path) -> str:
    """``path`` (a PNG) embedded as a data URI."""
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<img alt="{esc(path.name)}" src="data:image/png;base64,{data}">'


def fig_img(fig, name: str, dpi: int = 100) -> str:
    """A matplotlib figure embedded as a PNG data URI (the figure is closed)."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return f'<img alt="{esc(name)}" src="data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}">'


def table(head: list[str], rows: list[list], left: int = 1, caption: str = "") -> str:
    """A table; the first ``left`` columns left-aligned; ``caption`` as HTML (escape it first)."""
    th = "".join(f'<th class="{"l" if i < left else ""}">{esc(h)}</th>' for i, h in enumerate(head))
    body = "".join(
        "<tr>" + "".join(f'<td class="{"l" if i < left else ""}">{esc(str(c))}</td>' for i, c in enumerate(r)) + "</tr>"
        for r in rows
    )
    cap = f"<caption>{caption}</caption>" if caption else ""
    return f"<table>{cap}<tr>{th}</tr>{body}</table>"


def link(report_dir: Path, target: Path, text: str | None = None) -> str:
    """A relative link from the report's folder to ``target`` (a folder's link ends in /)."""
    rel = Path(os.path.relpath(target, report_dir)).as_posix() + ("/" if target.is_dir() else "")
    return f'<a href="{quote(rel)}">{esc(text or target.name + ("/" if target.is_dir() else ""))}</a>'


def files(report_dir: Path, targets: list[Path]) -> str:
    """The line of links under a section: the files it came from (those that exist), each named by
    its path under the processed root (the report folder's parent)."""
    root = report_dir.parent
    got = [
        link(report_dir, t, Path(os.path.relpath(t, root)).as_posix() + ("/" if t.is_dir() else ""))
        for t in targets
        if t.exists()
    ]
    return f"<p class='files'>Files: {' '.join(got)}</p>" if got else ""


def section(sid: str, title: str, body: list[str]) -> str:
    """A report section: ``<section id=sid>`` with its title as ``<h2>`` and the body.

    Parameters
    ----------
    sid : str
        The section's id (the contents' link target).
    title : str
        Its heading, escaped here.
    body : list of str
        Its HTML parts, joined as they are.

    Returns
    -------
    str
        The section's HTML.
    """
    return f'<section id="{sid}"><h2>{esc(title)}</h2>{"".join(body)}</section>'
