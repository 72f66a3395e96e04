"""CSV tables written atomically (temporary name, then rename) and read back with numbers as
floats: the shared mechanics of the sweep table and the trade table."""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable
from pathlib import Path


def write_csv(path: str | os.PathLike, columns: tuple[str, ...], rows: Iterable[dict]) -> None:
    """Write ``rows`` (in the order given) under ``columns``, atomically."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=columns)
            writer.writeheader()
            writer.writerows(rows)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def read_csv(path: str | os.PathLike, text: set[str]) -> list[dict]:
    """The rows of a table, the columns in ``text`` as strings and the others as floats."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [{k: (v if k in text else float(v)) for k, v in r.items()} for r in rows]
