"""What a store's run was made from, so a different input never resumes it silently.

A run's identity is its kind (one system, or the thrusters of a vessel), its source
(for a file: its path, size and a hash of its head; for a simulation: its settings)
and the hashes of its configuration and models. A store remembers the identity of
the run it holds; :func:`check_continuation` refuses to continue it with another
unless the operator says ``resume`` (the new input continues the old run) or
``new-run`` (a second run in the same store, after the first one's records).
A file that only grew — same path, same head, larger — is the same source.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from dpfdi.errors import ConfigError, InputDataError
from dpfdi.store.sqlite import StoreError

__all__ = ["HEAD_BYTES", "check_continuation", "file_hash", "run_identity", "source_identity"]

#: Bytes of a source file hashed to recognise it (its head: a file that grows keeps it).
HEAD_BYTES = 1 << 20

#: Continuation modes: ``auto`` refuses a different input, ``resume`` and ``new-run`` accept.
MODES = ("auto", "resume", "new-run")


def file_hash(path: Path, limit: int | None = None) -> str:
    """SHA-256 of a file (of its first ``limit`` bytes), as 16 hexadecimal digits."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as handle:
            digest.update(handle.read() if limit is None else handle.read(limit))
    except OSError as error:
        raise InputDataError(str(path), f"cannot read: {error.strerror}") from None
    return digest.hexdigest()[:16]


def source_identity(spec: str, simulation: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Identity of ``csv:PATH``/``parquet:PATH`` (path, size, head hash) or of a simulation.

    A CSV whose head is not UTF-8 text is refused here, before any store is touched.
    """
    kind, _, target = spec.partition(":")
    if kind not in ("csv", "parquet"):
        return {"source": spec, "simulation": dict(simulation or {})}
    path = Path(target)
    if not path.is_file():
        problem = "is a directory, expected a file" if path.is_dir() else "no such file"
        raise InputDataError(target, f"cannot read: {problem}")
    head_hash = file_hash(path, HEAD_BYTES)
    if kind == "csv":
        with open(path, "rb") as handle:
            head = handle.read(1 << 16)
        try:
            head.decode("utf-8")
        except UnicodeDecodeError as error:
            if error.start < len(head) - 4:  # not a character cut at the end of the head
                line = head[: error.start].count(b"\n") + 1
                raise InputDataError(target, "not a text file (expected UTF-8 CSV)",
                                     row=line) from None
    size = os.path.getsize(path)
    return {"source": spec, "path": str(path.resolve()), "size": size,
            "head_sha256": head_hash, "head_bytes": min(size, HEAD_BYTES)}


def run_identity(
    source: Mapping[str, Any], thrusters: Sequence[str], configuration: Path | None,
    models: Sequence[str],
) -> dict[str, Any]:
    """The identity a store records for a run (see the module's description)."""
    model_hashes: dict[str, str] = {}
    for spec in models:
        name, equals, path = spec.partition("=")
        key, target = (name, path) if equals and not Path(spec).exists() else ("", spec)
        model_hashes[key or "*"] = file_hash(Path(target))
    return {
        "kind": "vessel" if thrusters else "system",
        "thrusters": list(thrusters),
        **dict(source),
        "configuration": file_hash(configuration) if configuration is not None else "default",
        "models": model_hashes,
    }


def describe(identity: Mapping[str, Any]) -> str:
    """One line naming a run's input.

    >>> describe({"kind": "system", "source": "csv:a.csv", "path": "/d/a.csv", "size": 10,
    ...           "head_sha256": "ab", "configuration": "default", "models": {}})
    'one system from csv:a.csv (/d/a.csv, 10 bytes, head sha256 ab), configuration default'
    """
    if identity.get("kind") == "vessel":
        what = f"the thrusters {', '.join(identity.get('thrusters', []))}"
    else:
        what = "one system"
    text = f"{what} from {identity.get('source', '?')}"
    if "path" in identity:
        text += (f" ({identity['path']}, {identity['size']} bytes, "
                 f"head sha256 {identity['head_sha256']})")
    elif identity.get("simulation"):
        settings = ", ".join(f"{k} {v}" for k, v in identity["simulation"].items())
        text += f" ({settings})"
    if "configuration" in identity:
        text += f", configuration {identity['configuration']}"
    models = identity.get("models") or {}
    if list(models) == ["*"]:
        text += f", model {models['*']}"
    elif models:
        text += ", models " + ", ".join(f"{k} {v}" for k, v in sorted(models.items()))
    return text


def _differences(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """The parts of the input that changed; a file that only grew is the same file."""
    changed = []
    for key in ("kind", "thrusters", "source", "path", "simulation", "configuration", "models"):
        if old.get(key) != new.get(key):
            changed.append(key)
    if "path" in new and "path" in old and old.get("head_sha256") != new.get("head_sha256"):
        grown = int(new["size"]) > int(old.get("size", 0)) and "head_bytes" in old and (
            file_hash(Path(new["path"]), int(old["head_bytes"])) == old["head_sha256"])
        if not grown:
            changed.append("head")
    if "size" in new and "size" in old and int(new["size"]) < int(old["size"]):
        changed.append("size")
    return changed


def check_continuation(
    store_path: str, saved: Mapping[str, Any] | None, current: Mapping[str, Any], mode: str,
    checkpoint: Mapping[str, Any] | None,
) -> bool:
    """Whether the run continues the store's (``True``) or starts a new one (``False``).

    ``saved`` is the identity the store recorded (``None`` for a store written before
    identities were recorded: its kind is read from ``checkpoint``). Raises
    :class:`~dpfdi.store.sqlite.StoreError` when the input differs and ``mode`` is ``auto``,
    or when ``resume`` asks to continue a run of another kind.
    """
    if mode not in MODES:
        raise ConfigError(f"continuation mode {mode!r}: expected one of {', '.join(MODES)}")
    if checkpoint is None:  # nothing to resume
        return mode != "new-run"
    if mode == "new-run":
        return False
    if saved is None:
        state = checkpoint.get("supervisor", {})
        kind = "vessel" if isinstance(state, Mapping) and "thrusters" in state else "system"
        saved = {"kind": kind, "source": "an unrecorded source"}
        if kind == current.get("kind") and kind == "system":
            return True
    changed = _differences(saved, current)
    if not changed:
        return True
    kinds = {saved.get("kind"), current.get("kind")}
    other_kind = len(kinds) > 1 or saved.get("thrusters", []) != current.get("thrusters", [])
    if other_kind:
        raise StoreError(f"{store_path} holds the run of {describe(saved)}, a store of another "
                         f"kind than this run of {describe(current)}: give another --db, or "
                         "--new-run to start a new run in this store")
    if mode == "resume":
        return True
    raise StoreError(f"{store_path} holds the run of {describe(saved)}; this run is of "
                     f"{describe(current)} ({', '.join(changed)} differ): give --resume to "
                     "continue that run with this input, --new-run to start a new run in "
                     "this store, or another --db")
