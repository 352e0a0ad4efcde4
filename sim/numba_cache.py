"""Keep numba's on-disk cache honest across files.

numba keys a ``cache=True`` function's cache on its own source file only: a change to a compiled
function it calls from another file (the firmware's current ISR, the actuator bank, the posture
plant) goes unnoticed and the old code keeps running (numba issue #1833, open). So a module
that compiles in functions from other files stamps its cache with a hash of those files' sources
and flushes it whenever they change.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path
from types import SimpleNamespace


def compiled_in(namespace: dict) -> tuple:
    """The numba dispatchers defined in a module (pass its ``globals()``)."""
    name = namespace["__name__"]
    return tuple(v for v in namespace.values()
                 if hasattr(v, "_cache") and getattr(getattr(v, "py_func", None), "__module__", None) == name)


def data_file(path) -> SimpleNamespace:
    """A data file that compiled code takes constants from (e.g. the DBC's bit values), in the
    form ``source_hash`` reads: anything with a ``__file__``."""
    return SimpleNamespace(__file__=str(path))


def source_hash(modules) -> str:
    digest = hashlib.sha256()
    for module in modules:
        digest.update(Path(module.__file__).read_bytes())
    return digest.hexdigest()


def stamp_path(dispatchers, stamp_name: str) -> Path | None:
    try:
        return Path(dispatchers[0]._cache._cache_path) / stamp_name
    except AttributeError:   # no on-disk cache in use
        return None


def flush_if_sources_changed(dispatchers, modules, stamp_name: str) -> bool:
    """Flush the on-disk cache of ``dispatchers`` unless its stamp ``stamp_name`` (next to the
    cache) matches the sources of ``modules``; returns True when it flushed."""
    marker = stamp_path(dispatchers, stamp_name)
    if marker is None:
        return False
    stamp = source_hash(modules)
    try:
        if marker.read_text() == stamp:
            return False
    except OSError:
        pass
    for dispatcher in dispatchers:
        dispatcher._cache.flush()
    try:
        fd, tmp = tempfile.mkstemp(dir=marker.parent, prefix=".stamp.")
        with os.fdopen(fd, "w") as fh:
            fh.write(stamp)
        os.replace(tmp, marker)
    except OSError:
        pass
    return True
