"""A real ``prefect server`` on 127.0.0.1, started and stopped around a block (for
``make serve`` and the schedule tests)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def prefect_server(port: int = 4200, home: str | None = None,
                   timeout_s: float = 120.0) -> Iterator[str]:
    """Start ``prefect server start`` on 127.0.0.1:``port``; yields its API URL.

    Parameters
    ----------
    home : str, optional
        PREFECT_HOME of the server (its SQLite database); the current one by default.
    """
    env = {**os.environ, "PREFECT_SERVER_ANALYTICS_ENABLED": "false", "DO_NOT_TRACK": "1"}
    if home:
        env["PREFECT_HOME"] = home
    env.pop("PREFECT_API_URL", None)
    prefect = Path(sys.executable).with_name("prefect")
    log = open(Path(env.get("PREFECT_HOME", ".")) / "server.log", "ab") if home else \
        subprocess.DEVNULL
    proc = subprocess.Popen([str(prefect), "server", "start", "--host", "127.0.0.1",
                             "--port", str(port)], env=env, stdout=log, stderr=log,
                            start_new_session=True)
    url = f"http://127.0.0.1:{port}/api"
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                with urllib.request.urlopen(f"{url}/health", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"prefect server on port {port} did not start")
            time.sleep(0.5)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if log is not subprocess.DEVNULL:
            log.close()
