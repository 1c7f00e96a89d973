"""Draw a tree: unicode/ascii text (with statuses), SVG (own layout, no graphviz) and PNG (matplotlib).

All views work on a node table — ``LoadedTree.nodes`` or a snapshot header's ``nodes`` — as dicts
with ``path``, ``parent``, ``id``, ``name``, ``kind``; statuses are ``{path: "RUNNING" | ...}``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

from namo_bt.errors import UserError

GLYPHS = {"Sequence": "→", "ReactiveSequence": "⇢", "Fallback": "?", "ReactiveFallback": "⁇",
          "Parallel": "⇉", "IfThenElse": "if"}
ASCII_GLYPHS = {"Sequence": "->", "ReactiveSequence": "=>", "Fallback": "?", "ReactiveFallback": "??",
                "Parallel": "||", "IfThenElse": "if"}
STATUS_MARK = {"SUCCESS": "✔", "FAILURE": "✘", "RUNNING": "*", "INVALID": "-"}
ASCII_MARK = {"SUCCESS": "[ok]", "FAILURE": "[x]", "RUNNING": "[*]", "INVALID": "[-]"}
KIND_FILL = {"Control": "#dbe8f7", "Decorator": "#efe1f5", "Action": "#e4f4e0", "Condition": "#fbf3d0"}
STATUS_STROKE = {"SUCCESS": "#2e8b3a", "FAILURE": "#c62828", "RUNNING": "#1565c0"}


def node_table(nodes: list[Any]) -> list[dict[str, Any]]:
    """Normalise NodeInfo objects or header dicts to dicts."""
    out = []
    for n in nodes:
        if isinstance(n, dict):
            out.append(n)
        else:
            out.append({"path": n.path, "parent": n.parent, "id": n.node_id, "name": n.name, "kind": n.kind,
                        "impl": n.impl})
    return out


def _children(table: list[dict[str, Any]]) -> tuple[list[dict[str, Any]], dict[str, list[dict[str, Any]]]]:
    kids: dict[str, list[dict[str, Any]]] = {}
    roots = []
    paths = {n["path"] for n in table}
    for n in table:
        if n.get("parent") in paths:
            kids.setdefault(n["parent"], []).append(n)
        else:
            roots.append(n)
    return roots, kids


def label(n: dict[str, Any], ascii_only: bool = False) -> str:
    glyphs = ASCII_GLYPHS if ascii_only else GLYPHS
    g = glyphs.get(n["id"], "")
    name = n["name"]
    text = f"{g} {name}" if g else name
    if name != n["id"]:
        text += f" <{n['id']}>"
    return text


def text_tree(nodes: list[Any], statuses: dict[str, str] | None = None, ascii_only: bool = False,
              show_impl: bool = False) -> str:
    """Indented tree; with ``statuses`` each line carries a status mark."""
    table = node_table(nodes)
    roots, kids = _children(table)
    marks = ASCII_MARK if ascii_only else STATUS_MARK
    tee, last, pipe, blank = ("|-- ", "`-- ", "|   ", "    ") if ascii_only else ("├── ", "└── ", "│   ", "    ")
    lines: list[str] = []

    def walk(n: dict[str, Any], prefix: str, connector: str, child_prefix: str) -> None:
        mark = f"{marks.get(statuses.get(n['path'], 'INVALID'), '?')} " if statuses is not None else ""
        impl = f"  [{n['impl']}]" if show_impl and n.get("impl") not in (None, "default") else ""
        lines.append(f"{prefix}{connector}{mark}{label(n, ascii_only)}{impl}")
        children = kids.get(n["path"], [])
        for i, c in enumerate(children):
            end = i == len(children) - 1
            walk(c, prefix + child_prefix, last if end else tee, blank if end else pipe)

    for r in roots:
        walk(r, "", "", "")
    return "\n".join(lines)


@dataclass
class Box:
    node: dict[str, Any]
    x: float = 0.0  # centre
    y: float = 0.0  # top
    w: float = 0.0
    children: list[Box] = field(default_factory=list)
    span: float = 0.0


CHAR_W, BOX_H, GAP_X, GAP_Y, MARGIN = 7.2, 34.0, 14.0, 36.0, 20.0


def layout(nodes: list[Any]) -> tuple[list[Box], float, float]:
    """Top-down tidy layout: each subtree gets max(own width, children's widths) horizontally."""
    table = node_table(nodes)
    roots, kids = _children(table)

    def make(n: dict[str, Any]) -> Box:
        text = label(n)
        sub = f"{n['kind']}: {n['id']}"
        box = Box(n, w=max(len(text.split(" <")[0]) * CHAR_W, len(sub) * CHAR_W * 0.85) + 16)
        box.children = [make(c) for c in kids.get(n["path"], [])]
        child_span = sum(c.span for c in box.children) + GAP_X * max(0, len(box.children) - 1)
        box.span = max(box.w, child_span)
        return box

    def place(box: Box, left: float, depth: int) -> None:
        box.y = MARGIN + depth * (BOX_H + GAP_Y)
        box.x = left + box.span / 2
        child_span = sum(c.span for c in box.children) + GAP_X * max(0, len(box.children) - 1)
        x = left + (box.span - child_span) / 2
        for c in box.children:
            place(c, x, depth + 1)
            x += c.span + GAP_X

    boxes = [make(r) for r in roots]
    left = MARGIN
    flat: list[Box] = []
    height = 0.0
    for b in boxes:
        place(b, left, 0)
        left += b.span + GAP_X

    def collect(b: Box) -> None:
        nonlocal height
        flat.append(b)
        height = max(height, b.y + BOX_H)
        for c in b.children:
            collect(c)

    for b in boxes:
        collect(b)
    return flat, left - GAP_X + MARGIN, height + MARGIN


def svg_tree(nodes: list[Any], statuses: dict[str, str] | None = None, title: str = "") -> str:
    """SVG text of the tree (statuses colour the box outlines)."""
    flat, width, height = layout(nodes)
    top = 24.0 if title else 0.0
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" height="{height + top:.0f}" '
           f'viewBox="0 0 {width:.0f} {height + top:.0f}" font-family="DejaVu Sans Mono, monospace" font-size="12">',
           '<rect width="100%" height="100%" fill="white"/>']
    if title:
        out.append(f'<text x="{MARGIN}" y="18" font-size="14" font-weight="bold">{escape(title)}</text>')
    out.append(f'<g transform="translate(0,{top})">')
    for b in flat:
        for c in b.children:
            out.append(f'<line x1="{b.x:.1f}" y1="{b.y + BOX_H:.1f}" x2="{c.x:.1f}" y2="{c.y:.1f}" stroke="#888"/>')
    for b in flat:
        n = b.node
        status = (statuses or {}).get(n["path"], "INVALID")
        fill = KIND_FILL.get(n["kind"], "#eeeeee")
        stroke = STATUS_STROKE.get(status, "#555")
        sw = 2.5 if status in STATUS_STROKE else 1
        out.append(f'<g><title>{escape(n["path"])}</title>'
                   f'<rect x="{b.x - b.w / 2:.1f}" y="{b.y:.1f}" width="{b.w:.1f}" height="{BOX_H}" rx="6" '
                   f'fill="{fill}" stroke="{stroke}" stroke-width="{sw}"/>'
                   f'<text x="{b.x:.1f}" y="{b.y + 14:.1f}" text-anchor="middle">{escape(label(n).split(" <")[0])}</text>'
                   f'<text x="{b.x:.1f}" y="{b.y + 28:.1f}" text-anchor="middle" fill="#666" font-size="10">'
                   f'{escape(n["kind"])}: {escape(n["id"])}</text></g>')
    out.append("</g></svg>")
    return "\n".join(out) + "\n"


def png_tree(nodes: list[Any], out: str | Path, statuses: dict[str, str] | None = None, title: str = "") -> None:
    """PNG of the same layout, drawn with matplotlib (Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch

    flat, width, height = layout(nodes)
    dpi = 100
    fig = plt.figure(figsize=(width / dpi, (height + 24) / dpi), dpi=dpi)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, width)
    ax.set_ylim(height + 24, 0)
    ax.axis("off")
    if title:
        ax.text(MARGIN, 14, title, fontsize=11, fontweight="bold", va="center")
    off = 24
    for b in flat:
        for c in b.children:
            ax.plot([b.x, c.x], [b.y + BOX_H + off, c.y + off], color="#888", lw=0.8, zorder=1)
    for b in flat:
        n = b.node
        status = (statuses or {}).get(n["path"], "INVALID")
        ax.add_patch(FancyBboxPatch((b.x - b.w / 2, b.y + off), b.w, BOX_H, boxstyle="round,pad=0,rounding_size=6",
                                    fc=KIND_FILL.get(n["kind"], "#eee"), ec=STATUS_STROKE.get(status, "#555"),
                                    lw=2.0 if status in STATUS_STROKE else 0.8, zorder=2))
        ax.text(b.x, b.y + off + 12, label(n).split(" <")[0], ha="center", va="center", fontsize=8,
                family="monospace", zorder=3)
        ax.text(b.x, b.y + off + 26, f"{n['kind']}: {n['id']}", ha="center", va="center", fontsize=6.5,
                color="#666", family="monospace", zorder=3)
    try:
        fig.savefig(out, dpi=dpi)
    except OSError as exc:
        raise UserError(f"{out}: cannot write PNG: {exc.strerror}") from None
    finally:
        plt.close(fig)


def write_svg(nodes: list[Any], out: str | Path, statuses: dict[str, str] | None = None, title: str = "") -> None:
    try:
        Path(out).write_text(svg_tree(nodes, statuses, title), encoding="utf-8")
    except OSError as exc:
        raise UserError(f"{out}: cannot write SVG: {exc.strerror}") from None
