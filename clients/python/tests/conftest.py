"""Fixtures: the real ``kinetrace serve`` (``target/debug/kinetrace``, or ``KINETRACE_BIN``)
on a loopback port with a temporary data folder and a token, and small jobs made from the
repository's leg-walk example."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
TOKEN = "python-client-token-0123456789"


def kinetrace_bin() -> Path:
    given = os.environ.get("KINETRACE_BIN")
    if given:
        return Path(given)
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return target / "debug" / "kinetrace"


class Server:
    def __init__(self, data: Path, token: str):
        binary = kinetrace_bin()
        if not binary.is_file():
            pytest.fail(f"{binary} is missing: build it first (cargo build -p kinetrace-server)")
        env = dict(os.environ, KINETRACE_TOKEN=token, KINETRACE_LOG="warn")
        self.proc = subprocess.Popen(
            [str(binary), "serve", "--addr", "127.0.0.1:0", "--data", str(data), "--threads", "2"],
            stdout=subprocess.PIPE, env=env, text=True,
        )
        line = self.proc.stdout.readline().strip()
        prefix = "kinetrace: listening on "
        if not line.startswith(prefix):
            self.proc.kill()
            pytest.fail(f"unexpected first line from kinetrace serve: {line!r}")
        self.url = line[len(prefix):]
        self.token = token

    def stop(self) -> None:
        self.proc.kill()
        self.proc.wait()


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("data"), TOKEN)
    yield s
    s.stop()


def make_job(folder: Path, frames: str = "1-3", name: str = "tiny", spp: int = 2, **checks) -> Path:
    """The bundled leg-walk example, small: ``folder/tiny.job.json`` with its rig and clip."""
    example = ROOT / "examples" / "leg_walk"
    folder.mkdir(parents=True, exist_ok=True)
    for f in ("leg.rig.json", "walk.clip.json"):
        shutil.copy(example / f, folder / f)
    job = json.loads((example / "leg_walk.job.json").read_text())
    job.update(name=name, frames=frames)
    job["render"].update(width=48, height=36, spp=spp)
    job["output"]["dir"] = "out"
    job["checks"].update(checks)
    path = folder / f"{name}.job.json"
    path.write_text(json.dumps(job, indent=2))
    return path
