"""The package's data, read through importlib.resources (so it works from a wheel as from the
checkout): the shipped scene files, the committed trade tables and the MD runs kept in the
repository (the last only in a checkout: the wheel leaves them out)."""

from __future__ import annotations

from importlib.resources import files
from importlib.resources.abc import Traversable
from pathlib import Path

from stickslip.core.validation import ParameterError

TRADE_TABLE = "tradeoff.csv"
MD_TRADE_TABLE = "md_tradeoff.csv"
TRADE_FOLDER = Path("data") / "tradeoff"
"""Where ``stickslip tradeoff`` writes by default: ``data/tradeoff`` of the current folder (the
repository's, when run from its root)."""


def shipped_table(name: str = TRADE_TABLE) -> Traversable:
    """A trade table shipped with the package (``tradeoff.csv`` or ``md_tradeoff.csv``)."""
    return files("stickslip.data") / "tradeoff" / name


def shipped_branched() -> list[Traversable]:
    """The committed records of the branched-pairs studies (``md_branched_*.json`` beside the
    trade tables: :func:`stickslip.campaigns.branched.study_table`'s, with their scene)."""
    folder = files("stickslip.data") / "tradeoff"
    return sorted(
        (f for f in folder.iterdir() if f.name.startswith("md_branched_")), key=lambda f: f.name
    )


def shipped_crosscheck() -> Traversable:
    """The committed cross-check of the theory against the MD (``crosscheck.json``)."""
    return files("stickslip.data") / "crosscheck" / "crosscheck.json"


def shipped_scenes() -> dict[str, Traversable]:
    """The shipped scene files by name (file name without ``.toml``)."""
    found = files("stickslip.scenes").iterdir()
    return {f.name.removesuffix(".toml"): f for f in found if f.name.endswith(".toml")}


def scene_file(name_or_path: str) -> Traversable | Path:
    """A scene file: a path that exists, else a shipped scene of that name."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    shipped = shipped_scenes()
    found = shipped.get(path.name.removesuffix(".toml"))
    if found is None:
        raise ParameterError(
            [
                f"scene = {name_or_path!r} is neither a file nor a shipped scene (shipped: "
                f"{', '.join(sorted(shipped))})"
            ]
        )
    return found


def kept_md_run(name: str) -> Path | None:
    """An MD run file kept in the repository's ``data/md`` (None in a wheel, or if absent)."""
    entry = files("stickslip.data") / "md" / name
    return Path(str(entry)) if entry.is_file() else None
