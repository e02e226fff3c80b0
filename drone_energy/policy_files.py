"""Versioned JSON policy documents (an (s,S) table, an actor manifest): read and checked once.

Both `policies.TablePolicy.load` and `actor_runtime.load_actor` read their files through
these two functions, so a defect gives the same one-line `PolicyFileError` for either.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from drone_energy.errors import PolicyFileError
from drone_energy.model import ModelParams


def read_document(path: Path, fmt: str, version: int, what: str, kind: str) -> dict[str, Any]:
    """A versioned JSON policy document (a table, an actor manifest); any defect is a PolicyFileError."""
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise PolicyFileError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PolicyFileError(f"{path}: corrupted {what} (not JSON: {exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        raise PolicyFileError(f"{path}: not a drone_energy {kind} (format must be {fmt!r})")
    if doc.get("version") != version:
        raise PolicyFileError(f"{path}: {kind} format version {doc.get('version')!r}, this build reads {version}")
    return doc


def document_params(doc: dict[str, Any], where: str, expect: ModelParams | None, what: str, verb: str) -> ModelParams:
    """The `model` of a policy document, checked against its `model_hash` and, if given, `expect`."""
    try:
        params = ModelParams.from_mapping(doc["model"], where=f"{where}: model")
    except (KeyError, TypeError, ValueError) as exc:
        raise PolicyFileError(f"{where}: corrupted {what} ({type(exc).__name__}: {exc})") from None
    if params.hash() != doc.get("model_hash"):
        raise PolicyFileError(f"{where}: corrupted {what} (model_hash does not match its parameters)")
    if expect is not None and expect.hash() != params.hash():
        diff = [k for k, val in expect.to_dict().items() if params.to_dict()[k] != val]
        raise PolicyFileError(f"{where}: {verb} for other model parameters (differ in: {', '.join(diff)})")
    return params
