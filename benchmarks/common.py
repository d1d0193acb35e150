"""What every benchmark shares: where the meshes are, timing, and the results file format.

Each benchmark writes ``benchmarks/results/NAME.json``::

    {"machine": ..., "date": ..., "command": ..., "rows": [{"metric", "value", "unit", "mesh", "faces", ...}]}

so that every number quoted in README can be traced to a row.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import shlex
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
RESULTS = REPO / "benchmarks" / "results"


def meshes_dir() -> Path | None:
    """``$JAXDENOISE_MESHES``, else ``../shared/meshes`` beside the checkout; None if absent."""
    from jaxdenoise.datasets import default_meshes_dir

    return default_meshes_dir()


def meshes_or_say_why() -> Path | None:
    """The reference meshes, or None after saying why there is nothing to measure."""
    root = meshes_dir()
    if root is None:
        print("reference meshes not found (set JAXDENOISE_MESHES or place ../shared/meshes): nothing to do")
    return root


def machine() -> dict:
    import jax

    info = {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": sys.version.split()[0],
        "jax": jax.__version__,
        "jax_backend": jax.default_backend(),
        # The accelerators themselves (a CPU run lists its one host device).
        "devices": [d.device_kind for d in jax.devices()],
        # Other work on the machine inflates timings: the load when the results were written.
        "load_average_1_5_15min": [round(x, 2) for x in os.getloadavg()],
    }
    try:
        with open("/proc/meminfo") as f:
            info["memory_gib"] = round(int(f.readline().split()[1]) / 2**20, 1)
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu_model"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return info


def peak_rss_gib() -> float:
    """Peak resident memory of this process so far (``ru_maxrss`` is KiB on Linux)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20


def median_seconds(fn, repeats: int = 5, warmup: int = 1) -> tuple[float, list[float]]:
    """Median wall time of ``fn()`` over ``repeats`` warm runs (after ``warmup`` runs)."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), times


def timed(fn) -> tuple[float, object]:
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


def subset(text: str | None, known, what: str) -> list[str]:
    """The comma-separated names of ``text`` (all of ``known``, sorted, when None), each checked
    against ``known``; an unknown one raises ValueError naming it and the known ones, so that
    a benchmark refuses it before any work instead of failing deep in a run."""
    known = sorted(known)
    if not text:
        return known
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise ValueError(f"{what}: no mesh named {', '.join(unknown) or repr(text)}; the meshes are "
                         f"{', '.join(known)}")
    return names


def result_name(text: str) -> str:
    """An argparse ``type`` for ``--name NAME`` options: a plain file stem, so that
    ``benchmarks/results/NAME.json`` stays in that folder."""
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", text):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a results name: use letters, digits, '_', '-' or '.', with no folder")
    return text


def positive_int(text: str) -> int:
    """An argparse ``type`` for counts that must be a whole number >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of at least 1, got {text!r}")
    return value


def write_results(name: str, rows: list[dict], extra: dict | None = None) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    payload = {
        "machine": machine(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        # Quoted where an argument needs it (a cascade's "A -> B" label), so the line can be run as is.
        "command": " ".join(["python -m", _module_name()] + [shlex.quote(a) for a in sys.argv[1:]]),
        **(extra or {}),
        "rows": rows,
    }
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(payload, indent=2, default=_jsonable) + "\n")
    return path


def _module_name() -> str:
    """``benchmarks.bench_x`` for the running script (benchmarks run as modules from the root)."""
    path = Path(sys.argv[0]).resolve()
    try:
        return ".".join(path.relative_to(REPO).with_suffix("").parts)
    except ValueError:
        return str(path)


def _jsonable(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
