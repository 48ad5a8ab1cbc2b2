"""Probe the ``artmap`` CLI as a careless or hostile user: count tracebacks and unclear errors.

Runs every case below in a fresh interpreter (``python -m artmap.cli.main ...``) and sorts
each outcome into one of:

* ``one line``: exit code in the documented set and stderr one ``error:`` line (besides
  log records and the progress bar);
* ``traceback``: ``Traceback`` on stderr;
* ``unclear``: an error exit without a traceback but not one ``error:`` line (or an
  undocumented exit code);
* ``accepted``: exit 0 where the input is wrong (the run went on without a word);
* ``hang``: still running after ``--timeout`` seconds;
* ``serves``: ``artmap ui`` still serving after ``--ui-timeout`` seconds with the problem
  logged as an ``ERROR`` line (the UI shows a map it cannot load as an error, by design).

Usage (the numbers in docs/reliability.md, "CLI errors")::

    python benchmarks/probe_cli_errors.py                      # this checkout
    python benchmarks/probe_cli_errors.py --src OLD/src        # another tree, e.g. a git archive

``--json FILE`` also writes every case with its exit code and first stderr lines.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

#: exit codes the CLI documents (README, "Errors"; artmap.cli.main.main)
DOCUMENTED = {1, 2, 3, 4, 5, 6, 7, 8, 9, 130}

MAP = """artmap_map: 1
frame_id: {frame}
created: '2026-12-16T00:00:00Z'
generator: probe
config: null
artifacts:
- id: 1
  class: chair
  position: [1.0, 2.0, 0.4]
  radius: 0.3
  view_angle: 0.0
  variance: 0.001
  observations: 5
  first_seen: 0
  last_seen: 1000000000
  sensors: {{camera: 5, lidar: 5}}
tombstones: []
"""
GROUND_TRUTH = (
    "frame_id: map\nobjects:\n- {id: 1, class: chair, position: [1.0, 2.0, 0.4], radius: 0.3}\n"
)


def fixtures(d: Path) -> dict[str, str]:
    """The files the cases use, written into ``d``."""
    import random

    rnd = random.Random(0)
    files = {
        "MAP": d / "map.yaml",
        "ODOM_MAP": d / "odom_map.yaml",
        "GT": d / "gt.yaml",
        "NONUTF8": d / "latin1.yaml",
        "BINARY": d / "random.yaml",
        "BADYAML": d / "bad.yaml",
        "NAMES_NONUTF8": d / "names.txt",
        "FILE": d / "plain.txt",
        "BINREC_BAG": d / "random.bag",
        "BINREC_MCAP": d / "random.mcap",
        "BINIMG": d / "random.png",
        "WINDOW": d / "window.yaml",
        "BIGFLOOR": d / "bigfloor.yaml",
        "MANYOBJ": d / "manyobjects.yaml",
    }
    files["MAP"].write_text(MAP.format(frame="map"))
    files["ODOM_MAP"].write_text(MAP.format(frame="odom"))
    files["GT"].write_text(GROUND_TRUTH)
    files["NONUTF8"].write_bytes("# caf\xe9 (Latin-1)\nsensors: fusion\n".encode("latin-1"))
    files["BINARY"].write_bytes(bytes(rnd.randrange(256) for _ in range(4096)))
    files["BADYAML"].write_text("artmap_map: [1, 2\n  frame_id: : map\n")
    files["NAMES_NONUTF8"].write_bytes(b"chair\nsof\xe4\n")
    files["FILE"].write_text("a file, not a folder\n")
    for key in ("BINREC_BAG", "BINREC_MCAP", "BINIMG"):
        files[key].write_bytes(bytes(rnd.randrange(256) for _ in range(8192)))
    files["WINDOW"].write_text("manager: {window: 100000000000000000000}\n")  # 1e20
    office = _office_text()
    files["BIGFLOOR"].write_text(office.replace("max: [20.0, 14.0]", "max: [1000000000.0, 14.0]"))
    files["MANYOBJ"].write_text(office.replace("vase: 5,", "vase: 1000000000,"))
    return {k: str(v) for k, v in files.items()}


def _office_text() -> str:
    here = Path(__file__).resolve().parents[1] / "src" / "artmap" / "sim" / "worlds" / "office.yaml"
    return here.read_text()


def cases() -> list[tuple[str, str, list[str]]]:
    """(group, label, argv); ``{KEY}`` is replaced by a fixture path, ``{T}`` by a write target."""
    usage = [
        ["show"],
        ["example", "--frames", "0"],
        ["--bogus"],
        ["nosuchcmd"],
        ["example", "--sensors", "xyz"],
        ["config", "check"],
        ["evaluate", "--metric"],
        ["merge", "{MAP}"],
        ["config", "dump", "--sensors"],
        ["map", "{MAP}", "--conf", "2"],
    ]
    out: list[tuple[str, str, list[str]]] = [("usage", " ".join(a), a) for a in usage]
    slots = [
        ["show", "{F}"],
        ["merge", "{F}", "{MAP}", "-o", "{TMP}/merged.yaml"],
        ["config", "check", "{F}"],
        ["config", "dump", "-c", "{F}"],
        ["example", "--frames", "2", "-c", "{F}", "-o", "{TMP}/ex"],
        ["map", "{BINREC_BAG}", "-c", "{F}", "-o", "{TMP}/m"],
        ["map", "{BINREC_BAG}", "--topics", "{F}", "-o", "{TMP}/m"],
        ["map", "{BINREC_BAG}", "--segmenter", "instance-ids", "--names", "{F}", "-o", "{TMP}/m"],
        ["evaluate", "{F}", "{GT}"],
        ["evaluate", "{MAP}", "{F}"],
        ["simulate", "--world", "{F}", "-o", "{TMP}/s"],
        ["simulate", "--profile", "{F}", "-o", "{TMP}/s"],
        ["simulate", "-c", "{F}", "-o", "{TMP}/s"],
        ["experiment", "-w", "{F}", "-o", "{TMP}/e"],
        ["ui", "{F}", "--port", "0"],
        ["ui", "{MAP}", "--map", "{F}", "--port", "0"],
    ]
    for bad in ("NONUTF8", "BINARY", "BADYAML"):
        for slot in slots:
            argv = [a.replace("{F}", "{" + bad + "}") for a in slot]
            out.append((f"bad file ({bad.lower()})", " ".join(slot[:3]), argv))
    out += [
        ("bad file (other)", "map random.bag", ["map", "{BINREC_BAG}", "--segmenter", "null", "-o", "{TMP}/m1"]),
        ("bad file (other)", "map random.mcap", ["map", "{BINREC_MCAP}", "--segmenter", "null", "-o", "{TMP}/m2"]),
        ("bad file (other)", "segment random.png", ["segment", "{BINIMG}", "--segmenter", "null"]),
    ]  # fmt: skip
    writes = [
        ["example", "--frames", "2", "-o", "{T}"],
        ["merge", "{MAP}", "{MAP}", "-o", "{T}/merged.yaml"],
        ["map", "{BINREC_BAG}", "--segmenter", "null", "-o", "{T}"],
        ["evaluate", "{MAP}", "{GT}", "-o", "{T}"],
        ["demo", "-o", "{T}"],
        ["simulate", "-o", "{T}"],
        ["experiment", "--seeds", "1", "-w", "office", "-p", "ideal", "-o", "{T}"],
        ["segment", "{BINIMG}", "--segmenter", "null", "-o", "{T}"],
    ]
    for target, name in (("/proc/artmap-probe", "/proc/x"), ("{FILE}/out", "under a file")):
        for w in writes:
            argv = [a.replace("{T}", target) for a in w]
            out.append((f"write ({name})", " ".join(w[:1]), argv))
    out += [
        ("validation", "config check window 1e20", ["config", "check", "{WINDOW}"]),
        ("validation", "simulate floor 1e9 m", ["simulate", "--world", "{BIGFLOOR}", "-o", "{TMP}/s2"]),
        ("validation", "simulate 1e9 objects", ["simulate", "--world", "{MANYOBJ}", "-o", "{TMP}/s3"]),
        ("validation", "evaluate odom map vs map GT", ["evaluate", "{ODOM_MAP}", "{GT}"]),
    ]  # fmt: skip
    return out


def classify(rc: int | None, stderr: str, argv: list[str]) -> str:
    if rc is None:
        serving = argv[0] == "ui" and " ERROR " in stderr and "Traceback" not in stderr
        return "serves" if serving else "hang"
    if "Traceback" in stderr:
        return "traceback"
    if rc == 0:
        return "accepted"
    lines = message_lines(stderr)
    one = len(lines) == 1 and lines[0].startswith("error:")
    return "one line" if rc in DOCUMENTED and one else "unclear"


def message_lines(stderr: str) -> list[str]:
    """stderr without blank lines, log records (``WARNING name: ...``) and progress bars."""
    keep = []
    for line in stderr.splitlines():
        s = line.strip()
        if not s or "\u2501" in s or s.split(" ", 1)[0] in ("DEBUG", "INFO", "WARNING"):
            continue
        keep.append(s)
    return keep


def run_case(argv: list[str], env: dict[str, str], timeout: float) -> tuple[int | None, str, float]:
    t0 = time.perf_counter()
    try:
        res = subprocess.run(
            [sys.executable, "-m", "artmap.cli.main", *argv],
            capture_output=True, text=True, env=env, timeout=timeout, stdin=subprocess.DEVNULL,
        )  # fmt: skip
        return res.returncode, res.stderr, time.perf_counter() - t0
    except subprocess.TimeoutExpired as exc:
        err = exc.stderr.decode(errors="replace") if isinstance(exc.stderr, bytes) else ""
        return None, err or "", time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--src", type=Path, help="run artmap from this src/ folder (PYTHONPATH)")
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds per case [60]")
    ap.add_argument("--ui-timeout", type=float, default=15.0, help="seconds per ui case [15]")
    ap.add_argument("--json", type=Path, help="write every case's outcome here")
    ap.add_argument("--only", help="run only the groups whose name contains this")
    args = ap.parse_args()
    env = dict(os.environ, COLUMNS="200", NO_COLOR="1")
    if args.src is not None:
        env["PYTHONPATH"] = str(args.src.resolve())
    rows = []
    with tempfile.TemporaryDirectory(prefix="artmap-probe-") as tmp:
        fx = fixtures(Path(tmp))
        fx["TMP"] = tmp
        todo = [c for c in cases() if not args.only or args.only in c[0]]
        for group, label, argv in todo:
            concrete = []
            for a in argv:
                for key, value in fx.items():
                    a = a.replace("{" + key + "}", value)
                concrete.append(a)
            timeout = args.ui_timeout if argv[0] == "ui" else args.timeout
            rc, err, secs = run_case(concrete, env, timeout)
            outcome = classify(rc, err, argv)
            first = [ln for ln in err.splitlines() if ln.strip()][-1:] or [""]
            rows.append({"group": group, "case": label, "argv": argv, "rc": rc,
                         "outcome": outcome, "seconds": round(secs, 1), "last_line": first[0][:240]})  # fmt: skip
            print(f"{outcome:10} rc={rc!s:4} {secs:5.1f}s  {group}: {label}", flush=True)
    by_group: dict[str, Counter[str]] = {}
    for r in rows:
        by_group.setdefault(r["group"], Counter())[r["outcome"]] += 1
    kinds = ["one line", "traceback", "unclear", "accepted", "hang", "serves"]
    print("\n| inputs | cases | " + " | ".join(kinds) + " |")
    print("|---|---:|" + "---:|" * len(kinds))
    total: Counter[str] = Counter()
    for group, counts in by_group.items():
        total.update(counts)
        print(
            f"| {group} | {sum(counts.values())} | "
            + " | ".join(str(counts[k]) for k in kinds)
            + " |"
        )
    print(f"| **all** | {sum(total.values())} | " + " | ".join(str(total[k]) for k in kinds) + " |")
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
