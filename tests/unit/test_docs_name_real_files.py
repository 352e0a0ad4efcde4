"""The docs name files that exist: every ``tests/...``, ``benchmarks/...`` or package path a
reader may open, and every test file named in a path (a stale name sent a newcomer looking)."""
import re
from pathlib import Path

ROOT = Path(__file__).parents[2]
PATH_RE = re.compile(r"(?<![\w/])((?:tests|benchmarks|hil|controllers|docs|sim|examples|mcu_emulator|pdu_model|dbc)"
                     r"/[A-Za-z0-9_/.-]+\.(?:py|md|json|png|toml|dbc|xml))")


def test_every_path_the_docs_name_exists():
    missing = []
    for doc in sorted((ROOT / "docs").glob("*.md")):
        for path in sorted(set(PATH_RE.findall(doc.read_text(encoding="utf-8")))):
            if not (ROOT / path).exists():
                missing.append(f"{doc.name}: {path}")
    assert missing == []
