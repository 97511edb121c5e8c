"""MkDocs hook: the user guide page is the README, with its links made relative to docs/."""

from __future__ import annotations

import re
from pathlib import Path

MARKER = "<!-- README -->"


def on_page_markdown(markdown: str, page, config, **kwargs) -> str:
    """Put the README, less its title, in place of the guide's marker; its ``docs/`` links
    point into the docs folder, which is the site's root."""
    if MARKER not in markdown:
        return markdown
    readme = (Path(config["config_file_path"]).parent / "README.md").read_text(encoding="utf-8")
    readme = re.sub(r"\A# .*\n", "", readme)
    readme = re.sub(r"\]\(docs/", "](", readme)
    return markdown.replace(MARKER, readme)
