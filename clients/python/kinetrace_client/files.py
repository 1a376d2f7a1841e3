"""The files a job uses, as ``kinetrace submit`` finds them.

The same rules as the Rust side (``jobs::inputs`` and ``server/src/serve/references.rs``):
the job document names the rig (``rig.path``), clip files (``clip.path``; an ``ik`` clip's
``base`` clip, recursively) and an environment map (``render.environment.path`` when the
environment is ``{"type": "map"}``); a ``.gltf`` rig names its buffers and images
(``buffers[i].uri``, ``images[i].uri``; ``data:`` URIs are inline, others are
percent-decoded and resolved against the glTF's folder). Every path must stay inside the
job's folder: no absolute path, drive letter, ``..``, backslash, NUL or URL scheme.
"""

from __future__ import annotations

import json
import os
import urllib.parse
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any, Iterator, List, Optional, Tuple


class JobFileError(ValueError):
    """A job names a file that cannot be uploaded: the message names the document and field."""


@dataclass(frozen=True)
class Reference:
    """A file named by the job: the document naming it (``None``: the job document), the
    field (``clip.path``, ``buffers[0].uri``) and the path as written."""

    file: Optional[str]
    field: str
    path: str


def escape_reason(path: str) -> Optional[str]:
    """Why ``path`` would leave its folder, or ``None`` when it stays below it
    (``jobs::inputs::escape_reason``)."""
    if path == "":
        return "is empty"
    if "\\" in path:
        return "contains a backslash (use '/')"
    if "\0" in path:
        return "contains a NUL character"
    if len(path) >= 2 and path[1] == ":" and path[0].isascii() and path[0].isalpha():
        return "is an absolute path (a drive letter)"
    if path.startswith("/"):
        return "is an absolute path"
    if any(part == ".." for part in path.split("/")):
        return "leaves its folder ('..')"
    return None


def normalize(path: str) -> str:
    """``./a//b`` -> ``a/b``: the name an upload is stored under."""
    return "/".join(p for p in path.split("/") if p not in ("", "."))


def _clip_files(clip: Any, field: str) -> Iterator[Tuple[str, str]]:
    if not isinstance(clip, dict):
        return
    kind = clip.get("kind")
    if kind in ("keyframes", "bvh") and isinstance(clip.get("path"), str):
        yield f"{field}.path", clip["path"]
    elif kind == "ik" and clip.get("base") is not None:
        yield from _clip_files(clip["base"], f"{field}.base")


def job_references(spec: dict) -> List[Reference]:
    """Every file the job document itself names (``jobs::inputs::spec_file_fields``)."""
    out: List[Reference] = []
    rig = spec.get("rig") or {}
    if isinstance(rig, dict) and isinstance(rig.get("path"), str):
        out.append(Reference(None, "rig.path", rig["path"]))
    for field, path in _clip_files(spec.get("clip"), "clip"):
        out.append(Reference(None, field, path))
    env = (spec.get("render") or {}).get("environment")
    if isinstance(env, dict) and env.get("type") == "map" and isinstance(env.get("path"), str):
        out.append(Reference(None, "render.environment.path", env["path"]))
    return out


def gltf_references(gltf_name: str, text: bytes) -> List[Reference]:
    """The external files a ``.gltf`` names, relative to the upload root
    (``jobs::inputs::gltf_uri_list``). Raises :class:`JobFileError` listing every bad URI."""
    try:
        doc = json.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise JobFileError(f"{gltf_name}: not a valid glTF (JSON) document: {e}") from e
    folder = gltf_name[: gltf_name.rfind("/") + 1] if "/" in gltf_name else ""
    refs: List[Reference] = []
    problems: List[str] = []
    for kind in ("buffers", "images"):
        items = doc.get(kind) if isinstance(doc, dict) else None
        if not isinstance(items, list):
            continue
        for i, item in enumerate(items):
            uri = item.get("uri") if isinstance(item, dict) else None
            if not isinstance(uri, str) or uri.startswith("data:"):
                continue
            field = f"{kind}[{i}].uri"
            colon = uri.find(":")
            if colon > 1 and "/" not in uri[:colon]:
                problems.append(f"{gltf_name}: {field}: '{uri}' is a URL; only files beside the glTF can be used")
                continue
            try:
                decoded = urllib.parse.unquote(uri, errors="strict")
            except UnicodeDecodeError:
                problems.append(f"{gltf_name}: {field}: '{uri}' is not UTF-8 once percent-decoded")
                continue
            why = escape_reason(decoded) or ("contains ':'" if ":" in decoded else None)
            if why:
                problems.append(f"{gltf_name}: {field}: '{uri}' {why}; it must name a file of the upload")
                continue
            refs.append(Reference(gltf_name, field, normalize(folder + decoded)))
    if problems:
        raise JobFileError("\n".join(problems))
    return refs


def collect_files(job_path: "os.PathLike[str] | str") -> Tuple[bytes, List[Tuple[str, Path]]]:
    """The job document's bytes and every file it uses as (upload name, file on disk), in
    the order ``kinetrace submit`` sends them. Raises :class:`JobFileError` naming the field
    of a file that is missing or leaves the job's folder."""
    job_path = Path(job_path)
    text = job_path.read_bytes()
    try:
        spec = json.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise JobFileError(f"{job_path}: not valid JSON: {e}") from e
    if not isinstance(spec, dict):
        raise JobFileError(f"{job_path}: a job document is a JSON object")
    base = job_path.parent
    files: List[Tuple[str, Path]] = []
    queue = job_references(spec)
    while queue:
        ref = queue.pop()
        where = ref.file or str(job_path)
        why = escape_reason(ref.path)
        if why:
            raise JobFileError(
                f"{where}: {ref.field}: '{ref.path}' {why}; the service takes only files in the job's folder or below it"
            )
        name = normalize(ref.path)
        if any(n == name for n, _ in files):
            continue
        file = base.joinpath(*PurePosixPath(name).parts)
        if not file.is_file():
            raise JobFileError(f"{where}: {ref.field}: no such file: {file}")
        if name.lower().endswith(".gltf"):
            queue.extend(gltf_references(name, file.read_bytes()))
        files.append((name, file))
    files.reverse()
    return text, files
