"""Atomic writes: the temp files of killed writers are removed by the next write."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from artmap.io.atomic import atomic_write_text


def test_a_killed_writers_temp_file_is_removed_by_the_next_write(tmp_path: Path) -> None:
    target = tmp_path / "artifacts.yaml"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    stale = tmp_path / f".artifacts.yaml.{int(dead.stdout)}-0badc0de.tmp"
    stale.write_text("half a map")
    with subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"]) as running:
        busy = tmp_path / f".artifacts.yaml.{running.pid}-00c0ffee.tmp"  # a writer at work
        busy.write_text("being written")
        other = tmp_path / f".other.yaml.{int(dead.stdout)}-0badc0de.tmp"  # another file's
        other.write_text("x")
        atomic_write_text(target, "artmap_map: 2\n")
        running.kill()
    assert target.read_text() == "artmap_map: 2\n"
    assert not stale.exists() and busy.exists() and other.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [target.name, busy.name, other.name]
    )
