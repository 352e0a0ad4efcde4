"""Loading ``robot.dbc`` (or another DBC) with one-line errors."""
from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import cantools

DEFAULT_DBC_PATH = Path(__file__).with_name("robot.dbc")

_LINE_RE = re.compile(r"line (\d+)")


def load(path: str | Path | None = None, strict: bool = True) -> cantools.database.can.Database:
    """Load a DBC file; ``path=None`` loads the shipped ``robot.dbc``.

    Raises ``ValueError`` with a single line ``"<file>: line N: <reason>"`` (cantools' parser
    reports the line of a syntax error; semantic errors found with ``strict`` carry no line, the
    message then names the offending message or signal instead).
    """
    import cantools   # here, not at import: `import dbc` for its profiles stays light (the CLI's help)

    file = Path(DEFAULT_DBC_PATH if path is None else path)
    try:
        db = cantools.database.load_file(str(file), database_format="dbc", strict=strict)
    except FileNotFoundError:
        raise ValueError(f"{file}: no such DBC file") from None
    except (cantools.database.Error, OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(_one_line(file, exc)) from None
    if not isinstance(db, cantools.database.can.Database):
        raise ValueError(f"{file}: not a CAN database")
    return db


def _one_line(file: Path, exc: Exception) -> str:
    text = " ".join(str(exc).split())
    # cantools wraps parser errors as 'DBC: "Invalid syntax at line 14, column 19: ..."'.
    text = text.removeprefix("DBC: ").strip('"')
    match = _LINE_RE.search(text)
    if match:
        return f"{file}: line {match.group(1)}: {text}"
    return f"{file}: {text}"
