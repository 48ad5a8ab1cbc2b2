"""``artmap ui``: option checks, and a real server process that saves on Ctrl+C."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
import typer
from rich.console import Console

from artmap.cli import ui_commands
from artmap.errors import ConfigError
from artmap.io.map_yaml import load_map

# the command on an app of its own (the lead wires ui_commands.register into artmap.cli.main)
SCRIPT = """
import sys, typer
from rich.console import Console
from artmap.cli import ui_commands
app = typer.Typer()
@app.callback()
def _root() -> None: ...
ui_commands.register(app, Console())
app(args=sys.argv[1:])
"""


def _app() -> typer.Typer:
    app = typer.Typer()

    @app.callback()
    def _root() -> None: ...

    ui_commands.register(app, Console())
    return app


def test_non_loopback_host_requires_a_token(files) -> None:
    from typer.testing import CliRunner

    r = CliRunner().invoke(_app(), ["ui", str(files["artifacts"]), "--host", "0.0.0.0"],
                           env={"ARTMAP_UI_TOKEN": ""})  # fmt: skip
    assert isinstance(r.exception, ConfigError)
    assert "requires --token" in str(r.exception)
    r = CliRunner().invoke(_app(), ["ui", str(files["artifacts"]), "--goal-sink", "carrier-pigeon"])
    assert isinstance(r.exception, ConfigError) and "unknown sink kind" in str(r.exception)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _post(url: str, body: dict, token: str) -> dict:
    req = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST", headers={
        "Content-Type": "application/json", "X-Artmap-Token": token})  # fmt: skip
    with urllib.request.urlopen(req, timeout=5) as r:
        return json.loads(r.read())


def test_server_process_edits_and_saves_on_ctrl_c(files, tmp_path: Path) -> None:
    pytest.importorskip("uvicorn")
    port = _free_port()
    cmd = [sys.executable, "-c", SCRIPT, "ui", str(files["artifacts"]), "--map", str(files["map"]),
           "--port", str(port), "--token", "t0k", "--no-autosave", "--user", "cli"]  # fmt: skip
    env = dict(os.environ, NO_COLOR="1", COLUMNS="200")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env)  # fmt: skip
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + 20
        while True:
            try:
                req = urllib.request.Request(base + "/api/state", headers={"X-Artmap-Token": "t0k"})
                with urllib.request.urlopen(req, timeout=1) as r:
                    state = json.loads(r.read())
                break
            except (urllib.error.URLError, ConnectionError):
                if time.time() > deadline or proc.poll() is not None:
                    raise AssertionError("the server did not come up") from None
                time.sleep(0.1)
        assert state["occupancy"]["width"] == 120 and state["user"] == "cli"
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(base + "/api/state", timeout=2)
        assert err.value.code == 401
        s = _post(base + "/api/artifacts/1/delete", {"rev": state["revision"]}, "t0k")
        assert s["dirty"]
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out
    m = load_map(files["artifacts"])  # saved on close
    assert m.get(1) is None and next(t for t in m.tombstones if t.id == 1).deleted_by == "cli"
    assert "goals log:" in out and "is saved" in out
