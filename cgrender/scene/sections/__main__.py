"""``python -m cgrender.scene.sections [DOC]``: regenerate the parameter tables of
docs/scene-format.md (or DOC) from the section modules, in place."""
from __future__ import annotations

import sys
from pathlib import Path

from . import update_doc


def main(argv: list[str]) -> int:
    repo = Path(__file__).resolve().parents[3]
    doc = Path(argv[0]) if argv else repo / "docs" / "scene-format.md"
    text = doc.read_text(encoding="utf-8")
    new = update_doc(text)
    if new != text:
        doc.write_text(new, encoding="utf-8")
        print(f"updated {doc}")
    else:
        print(f"{doc} is up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
