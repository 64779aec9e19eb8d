"""Self-contained HTML pages: a template from ``outlinebake/web`` with its CSS,
JavaScript and data inlined, so the page opens from disk with no network and
no other file.

Binary arrays travel as base64 strings (little-endian float32 / uint32) inside
one JSON document in a ``<script type="application/json">`` element; the page's
JavaScript decodes them into typed arrays. Nothing here reads the clock, so the
same inputs give the same bytes.
"""

from __future__ import annotations

import base64
import html
import json
import re
from importlib import resources

import numpy as np

__all__ = ["web_asset", "b64", "page"]


def web_asset(name: str) -> str:
    """The text of one file of ``outlinebake/web`` (JavaScript, CSS, a template)."""
    return resources.files("outlinebake").joinpath("web", name).read_text("utf-8")


def b64(array: np.ndarray, dtype) -> str:
    """``array`` as little-endian ``dtype`` bytes, base64 encoded."""
    a = np.ascontiguousarray(np.asarray(array).reshape(-1), dtype=np.dtype(dtype).newbyteorder("<"))
    return base64.b64encode(a.tobytes()).decode("ascii")


def _inline_script(code: str) -> str:
    # "</script" would end the element early; "<!--" may switch the parser's mode
    return code.replace("</", "<\\/").replace("<!--", "<\\!--")


def page(template: str, *, title: str, data: dict, scripts: list[str], styles: list[str]) -> str:
    """Fill ``template`` (a file of ``outlinebake/web``): ``{{TITLE}}``, ``{{STYLE}}``,
    ``{{DATA}}`` and ``{{SCRIPT}}`` get the title, the CSS files, the JSON data and
    the JavaScript files (inlined in the order given)."""
    text = web_asset(template)
    css = "\n".join(web_asset(s) for s in styles)
    js = "\n".join(f"// ---- {s}\n" + web_asset(s) for s in scripts)
    if "</script" in js.lower():
        raise ValueError("a web asset holds '</script', which cannot be inlined")
    blob = json.dumps(data, separators=(",", ":"), allow_nan=False, sort_keys=False)
    parts = {
        "{{TITLE}}": html.escape(title),
        "{{STYLE}}": css.replace("</", "<\\/"),
        "{{DATA}}": _inline_script(blob),
        "{{SCRIPT}}": js,
    }
    # one pass, so that a placeholder inside the data is left as it is
    return re.sub(r"\{\{(TITLE|STYLE|DATA|SCRIPT)\}\}", lambda m: parts[m.group(0)], text)
