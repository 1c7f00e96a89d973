"""Mission trees (BehaviorTree.CPP v4 XML), installed as package data of ``namo_bt.trees``."""

from pathlib import Path

TREES_DIR = Path(__file__).resolve().parent


def tree_path(name: str) -> Path:
    """Path of a built-in tree file by stem (``"mission"``) or file name (``"mission.xml"``)."""
    stem = name[:-4] if name.endswith(".xml") else name
    return TREES_DIR / f"{stem}.xml"
