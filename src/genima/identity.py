"""Is this output folder the same run? One check for every stage that resumes into an existing folder.

A stage records what identifies its outputs (settings, inputs, checkpoints) beside them. On a rerun,
:func:`changes` compares the recorded identity with the current one, key by key (nested keys flattened to
``a.b.c``), ignoring the keys a resume may change (``free``: worker counts, output paths, step budgets).
When something differs, :func:`resolve_stale` applies the policy: refuse with a message naming the keys
(``error``, the default: a person decides), delete and redo (``replace``: what pipelines want, where outputs
are DVC-managed; ``--on-stale replace`` or ``GENIMA_ON_STALE``), or move the old outputs aside (``keep``:
training checkpoints, which are expensive to lose).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from genima.errors import GenimaError

#: How a stage treats outputs left by a run with other settings: "error" or "replace".
ON_STALE_ENV = "GENIMA_ON_STALE"
POLICIES = ("error", "replace", "keep")


class StaleOutputs(GenimaError):
    """An output folder that holds another run's outputs; the message names what differs."""

    exit_code = 2


#: The source packages whose code the outputs of each resuming command depend on: at least the code deps of its
#: stages in dvc.yaml (tested). Their digest is part of the outputs' identity, so outputs a persistent
#: DVC stage keeps across a change of its code are redone, not resumed (docs/decisions.md, "Results pipeline").
STAGE_CODE: dict[str, tuple[str, ...]] = {
    "collect": ("genima.sim",),
    "render": ("genima.targets",),
    "train diffusion": ("genima.diffusion", "genima.training"),
    "draw": ("genima.diffusion",),
    "train controller": ("genima.control", "genima.training"),
    "eval": ("genima.evaluate", "genima.agents", "genima.sim"),
}


@functools.cache
def source_digest(*packages: str) -> str:
    """SHA-256 (16 hex digits) of every file of ``packages`` (relative paths and bytes; caches left out)."""
    h = hashlib.sha256()
    for name in packages:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.submodule_search_locations:
            raise ValueError(f"source_digest: {name!r} is not a package")
        root = Path(next(iter(spec.submodule_search_locations)))
        for path in sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
            h.update(f"{name}/{path.relative_to(root).as_posix()}\0".encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


#: The key under which an identity holds :func:`code_identity`.
CODE_KEY = "code"
#: The key of a training's recorded config under which it keeps its data's identity
#: (:meth:`genima.data.store.EpisodeStore.identity`): a resume onto other data starts afresh instead.
DATA_IDENTITY_KEY = "data_identity"


def code_identity(command: str) -> str:
    """The digest of the code ``command`` (a key of :data:`STAGE_CODE`) makes its outputs with, stored in an
    identity under :data:`CODE_KEY`."""
    return source_digest(*STAGE_CODE[command])


def flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}``; lists and scalars are leaves."""
    if not isinstance(d, Mapping):
        return {prefix: d}
    out: dict[str, Any] = {}
    for k, v in d.items():
        out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    if not d and prefix:
        out[prefix] = {}
    return out


def _is_free(key: str, free: Iterable[str]) -> bool:
    return any(key == f or key.startswith(f + ".") for f in free)


def changes(recorded: Mapping[str, Any], current: Mapping[str, Any], free: Iterable[str] = (),
            defaults: Mapping[str, Any] | None = None) -> list[str]:
    """The flattened keys whose values differ between ``recorded`` and ``current``, except ``free`` ones (and
    their sub-keys). A key ``recorded`` lacks (an option added since) counts as unchanged when ``current``
    holds that option's value in ``defaults``, which reproduces the old behaviour."""
    free = tuple(free)
    a, b = flatten(recorded), flatten(current)
    d = flatten(defaults) if defaults is not None else {}
    return [k for k in sorted(set(a) | set(b))
            if a.get(k) != b.get(k) and not _is_free(k, free) and not (k not in a and k in d and d[k] == b.get(k))]


def describe(keys: list[str], recorded: Mapping[str, Any], current: Mapping[str, Any], limit: int = 4) -> str:
    """``"K was 20, now 10; seed was 0, now 1"`` for the first ``limit`` changed keys."""
    a, b = flatten(recorded), flatten(current)
    shown = "; ".join(f"{k} was {a.get(k)!r}, now {b.get(k)!r}" for k in keys[:limit])
    return shown + (f"; and {len(keys) - limit} more" if len(keys) > limit else "")


def on_stale_policy() -> str:
    policy = os.environ.get(ON_STALE_ENV, "error")
    if policy not in ("error", "replace"):
        raise StaleOutputs(f"{ON_STALE_ENV}={policy!r}: expected 'error' or 'replace'")
    return policy


def resolve_stale(path: str | Path, reason: str, policy: str | None = None) -> Path | None:
    """Outputs at ``path`` belong to another run (``reason`` says how). ``error`` (default: the environment's
    policy) raises :class:`StaleOutputs`; ``replace`` deletes them; ``keep`` moves them aside to
    ``<path>.stale-N`` and returns that path."""
    from genima.log import get_logger

    policy = policy or on_stale_policy()
    if policy not in POLICIES:
        raise ValueError(f"on-stale policy {policy!r}: expected one of {POLICIES}")
    path = Path(path)
    if policy == "error":
        raise StaleOutputs(f"{path} {reason}; use another out_dir, delete it, or pass --on-stale replace")
    log = get_logger(__name__)
    if policy == "keep":
        n = 0
        while path.with_name(f"{path.name}.stale-{n}").exists():
            n += 1
        aside = path.with_name(f"{path.name}.stale-{n}")
        os.replace(path, aside)
        log.warning(f"{path} {reason}; starting fresh, the old outputs moved to {aside.name}")
        return aside
    log.warning(f"{path} {reason}; replacing it ({ON_STALE_ENV}=replace)")
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()
    return None


def check_same_run(path: str | Path, recorded: Mapping[str, Any] | None, current: Mapping[str, Any], what: str,
                   free: Iterable[str] = (), defaults: Mapping[str, Any] | None = None,
                   policy: str | None = None) -> bool:
    """True when the outputs at ``path`` (identified by ``recorded``; None: there are none) belong to the run
    ``current`` describes, so the stage may resume into them; False when there were none or they were replaced
    or moved aside (the stage starts afresh). Refuses under the ``error`` policy. Outputs recorded before code
    digests were (no :data:`CODE_KEY`) are taken as made by the current code."""
    if recorded is None:
        return False
    if CODE_KEY in current:
        defaults = {**(defaults or {}), CODE_KEY: current[CODE_KEY]}
    changed = changes(recorded, current, free, defaults)
    if not changed:
        return True
    resolve_stale(path, f"holds {what} of another run ({describe(changed, recorded, current)})", policy)
    return False
