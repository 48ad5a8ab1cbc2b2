"""What importing the package and the CLI pulls in: only what a command uses is imported
when it runs (start-up time, issue 16); checked in a fresh interpreter."""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY_FOR_THE_CLI = (
    "matplotlib",
    "ray",
    "trimesh",
    "open3d",
    "onnxruntime",
    "rosbags",
    "scipy.linalg",
    "scipy.spatial",
    "scipy.ndimage",
)


def _modules_after(statement: str) -> set[str]:
    code = f"import json, sys\n{statement}\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    return set(json.loads(out.stdout.splitlines()[-1]))


def test_import_artmap_imports_no_dependency() -> None:
    loaded = _modules_after("import artmap")
    assert not {m.split(".")[0] for m in loaded} & {"numpy", "numba", "pydantic", "yaml", "scipy"}


def test_the_public_names_still_resolve() -> None:
    import artmap

    for name in artmap.__all__:
        assert getattr(artmap, name) is not None
    assert "Mapper" in dir(artmap)


def test_import_cli_leaves_out_what_no_command_needs_at_start() -> None:
    loaded = _modules_after("import artmap.cli.main")
    assert not [m for m in HEAVY_FOR_THE_CLI if m in loaded]


def test_import_cli_does_not_load_numba() -> None:
    # the ONNX backend and the letterbox (numba kernels) are imported when first used
    loaded = _modules_after("import artmap.cli.main")
    assert "numba" not in loaded
    assert "artmap.perception.onnx_backend" not in loaded


def test_the_perception_names_resolve_lazily() -> None:
    loaded = _modules_after(
        "import artmap.perception as p\n"
        "from artmap.perception.letterbox import Letterbox, letterbox\n"
        "from artmap.perception.onnx_backend import OnnxSegmenter\n"
        "import artmap.perception.postprocess\n"  # binds the package's submodule names
        "assert p.letterbox is letterbox and p.Letterbox is Letterbox\n"
        "assert p.OnnxSegmenter is OnnxSegmenter\n"
        "from artmap.perception import letterbox as f, postprocess\n"
        "assert f is letterbox and postprocess.__name__ == 'artmap.perception.postprocess'\n"
        "assert set(p.__all__) <= set(dir(p))\n"
        "assert p.available_segmenters() == ['instance-ids', 'null', 'onnx', 'ultralytics']\n"
        "assert type(p.build_segmenter('null')).__name__ == 'NullSegmenter'\n"
    )
    assert "numba" in loaded  # the ONNX backend was imported: its kernels' module


def test_the_onnx_backend_is_built_by_name_in_a_fresh_process(tmp_path) -> None:
    # a lazy entry whose module registers itself when imported (fresh: nothing imported yet)
    code = (
        "import artmap.perception as p\n"
        "from artmap.perception import PerceptionError\n"
        "try:\n"
        f"    p.build_segmenter('onnx', model={str(tmp_path / 'none.onnx')!r})\n"
        "except Exception as exc:\n"
        "    print(type(exc).__name__, 'not found' in str(exc))\n"
        "print(p.available_segmenters())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    lines = out.stdout.splitlines()
    assert lines[0].split()[1] == "True" and lines[0].split()[0] != "KeyError"
    assert lines[1] == "['instance-ids', 'null', 'onnx', 'ultralytics']"
