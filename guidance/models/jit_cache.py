"""numba's on-disk cache, kept in step with the sources it was compiled from.

numba (``cache=True``) decides from a function's own file whether its cached machine code is
current, and a kernel compiles the functions it calls into itself. The planner's search
(``planner/nbo.py``) compiles ``planner/cost.py``'s cost kernel into itself, which compiles
``models/*.py``'s physics into itself; when a file it calls changes, its cached code need not.
Seen here: after a change to ``cost.py`` alone (the lookahead WTP moved to the horizon), a
two-target lookahead mission gave 2.579 Wh from the warm cache and 2.529 Wh from a clean one,
the search running old code beside a cost that ran the new.

``refresh`` hashes the sources of the packages with compiled code and, when the hash is not
the one stamped beside their caches, deletes those caches (numba compiles afresh on the first
call) and stamps the new hash. It runs when ``guidance.models`` is imported, before anything
is compiled. A package whose ``__pycache__`` cannot be written is left alone (numba then
keeps its cache elsewhere; a wheel's install rewrites every file, so every stamp moves).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGES = ("models", "planner")          # guidance's packages with numba-compiled code
STAMP = "jit_sources.sha256"
CACHE_SUFFIXES = (".nbi", ".nbc")         # numba's index and compiled-code files


def sources_hash(root: Path, packages=PACKAGES) -> str:
    """SHA-256 of every ``.py`` file of ``packages`` under ``root``, names and contents."""
    digest = hashlib.sha256()
    for pkg in packages:
        for path in sorted((root / pkg).glob("*.py")):
            digest.update(f"{pkg}/{path.name}\0".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def refresh(root: Path | None = None, packages=PACKAGES) -> bool:
    """Delete the packages' numba caches if their sources changed since they were stamped;
    True when it did. ``root``: the ``guidance`` package's directory (the default)."""
    root = root or Path(__file__).resolve().parent.parent
    want = sources_hash(root, packages)
    caches = [root / pkg / "__pycache__" for pkg in packages]
    stamp = caches[0] / STAMP
    try:
        if stamp.read_text() == want:
            return False
    except OSError:
        pass                                # no stamp yet: a first run, or an older version
    try:
        for cache in caches:
            cache.mkdir(exist_ok=True)
            for path in cache.iterdir():
                if path.suffix in CACHE_SUFFIXES:
                    path.unlink(missing_ok=True)
        tmp = stamp.with_name(f"{STAMP}.{os.getpid()}")
        tmp.write_text(want)
        tmp.replace(stamp)                  # atomic: another process sees one stamp or the other
    except OSError:
        return False                        # not writable: numba's own cache, elsewhere
    return True
