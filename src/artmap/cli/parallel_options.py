"""The options of the commands that run many tasks (``experiment``, ``map`` of several
recordings): where they run (``--workers`` / ``--ray [ADDRESS]``), what each task reserves
and how often a failed one is tried again; and the executor they give
(:mod:`artmap.parallel`)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated

import typer

from artmap.errors import InputError
from artmap.parallel import Executor, Resources, make_executor

#: the ``--ray`` value of a Ray started on this machine for the job (``--ray`` alone)
LOCAL_RAY = "local"

RayOpt = Annotated[
    str | None,
    typer.Option(
        "--ray",
        metavar="[ADDRESS]",
        help="Run the tasks on Ray (pip install 'artmap[ray]'): --ray alone starts a Ray on "
        "this machine for the job (so does --ray local); --ray ADDRESS joins a running "
        "cluster (auto, host:6379, ray://host:10001; artmap installed on every node, --out "
        "on storage they all write).",
    ),
]
CpusPerTaskOpt = Annotated[
    float, typer.Option(min=0.01, help="CPU cores reserved per task (Ray; caps the local pool).")
]
MemoryPerTaskOpt = Annotated[
    str | None,
    typer.Option(
        help="Memory reserved per task, e.g. 2G or 512M (Ray schedules by it; not a limit).",
    ),
]
RetriesOpt = Annotated[
    int,
    typer.Option(
        min=0,
        help="Times a failed task (an error, or its worker process died) is run again "
        "before the job reports it failed.",
    ),
]

_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}
_ADDRESS = re.compile(r"^(auto|local|ray://\S+|[\w.\-]+:\d+)$")


def memory_bytes(text: str | None) -> int | None:
    """``2G`` -> 2147483648 (K, M, G, T: powers of 1024; a plain number: bytes); None: None.

    Raises:
        InputError: not a size (``--memory-per-task: '2X' is not a size such as 2G or 512M``).
    """
    if text is None:
        return None
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([KMGT]?)i?B?\s*", text, flags=re.IGNORECASE)
    if m is None or float(m.group(1)) <= 0:
        raise InputError(f"--memory-per-task: {text!r} is not a size such as 2G or 512M")
    return int(float(m.group(1)) * _UNITS[m.group(2).upper()])


def executor_from_options(
    workers: int,
    ray: str | None,
    cpus_per_task: float = 1.0,
    memory_per_task: str | None = None,
    retries: int = 0,
) -> Executor:
    """The executor the options name: ``ray`` (``--ray``) or the ``local`` pool of
    ``workers`` processes; every task gets the same resources and retries."""
    resources = Resources(
        cpus=cpus_per_task, memory_bytes=memory_bytes(memory_per_task), retries=retries
    )
    if ray is None:
        return make_executor("local", workers=workers, resources=resources)
    address = None if ray == LOCAL_RAY else ray
    return make_executor("ray", address=address, num_cpus=None, resources=resources)


def ray_flag_argv(argv: list[str]) -> list[str]:
    """``argv`` with a bare ``--ray`` written ``--ray=local``.

    ``--ray`` takes an optional address: the next word is its address only when it looks
    like one (``auto``, ``local``, ``ray://...``, ``host:port``) and is no existing file or
    folder; otherwise (the end of the line, an option, a recording) it is a Ray on this
    machine. ``artmap map --ray a.mcap b.mcap`` maps both recordings on a local Ray.
    """
    out: list[str] = []
    for i, word in enumerate(argv):
        nxt = argv[i + 1] if i + 1 < len(argv) else None
        if word == "--ray" and (nxt is None or not _is_address(nxt)):
            out.append(f"--ray={LOCAL_RAY}")
        else:
            out.append(word)
    return out


def _is_address(word: str) -> bool:
    return bool(_ADDRESS.match(word)) and not Path(word).exists()
