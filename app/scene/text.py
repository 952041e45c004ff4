"""User text made inert for viser's markdown.

viser 1.1.1 renders its markdown with react-markdown and GFM, and passes raw HTML through
unsanitized (its rehypeRawDom): a waypoint label ``<style>button{visibility:hidden}</style>``
hid every button of every operator's panel, the EMERGENCY STOP among them. So every piece of
text an operator, a mission file or a run record supplies goes through ``md_text`` on its way
into markdown: labels, mission names, reasons, event and fault messages, violations.

``md_text`` backslash-escapes every ASCII punctuation character, which CommonMark allows for
each of them: no tag, entity, link, image, autolink, emphasis, code span, table cell break or
block marker can start, and the text renders exactly as written. Line breaks and other
control characters become spaces, so a text cannot start a new block. Put its output in
markdown text or a GFM table cell, never inside a code span (backslashes show there).

Notifications, 3D labels and GUI values are not markdown: viser shows them as text (React text
nodes, a glyph atlas), so they take the text as it is.
"""

from __future__ import annotations

import string

_ESCAPES: dict[int, str] = {ord(ch): "\\" + ch for ch in string.punctuation}
_ESCAPES.update({code: " " for code in (*range(0x20), 0x7F, 0x85, 0x2028, 0x2029)})


def md_text(text: object) -> str:
    """``text`` as markdown that renders as exactly that text, and nothing else."""
    return str(text).translate(_ESCAPES)
