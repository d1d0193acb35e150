"""Before and after: a new ``jaxdenoise denoise`` process and its phases, at a base revision and
in this checkout, runs interleaved (A, B, A, B, ...) so that other load on the machine weighs on
both alike. Each version gets its own compilation cache, filled by one run that is not timed.

Rows per version and mesh: the whole ``python -m jaxdenoise denoise IN OUT`` process and, with
``--phases``, a child's import, mesh loading, first and second ``denoise`` call (bundled model);
medians, and the ratio of this checkout's to the base's.

    python -m benchmarks.bench_start_ab --base 4bc2823     # writes benchmarks/results/start_ab.json
"""

from __future__ import annotations

import argparse
import io
import json
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

from benchmarks.bench_core import MESHES, PHASES, child_env, load
from benchmarks.common import REPO, meshes_or_say_why, write_results


def checkout(revision: str, folder: Path) -> Path:
    """The tree of ``revision`` extracted under ``folder`` (git archive; the repository is not touched)."""
    data = subprocess.run(["git", "archive", revision], cwd=REPO, check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as archive:
        archive.extractall(folder, filter="data")
    return folder


def run_once(tree: Path, cache: Path, path: Path, out: Path, phases: bool) -> dict:
    env = {**child_env(str(cache)), "PYTHONPATH": str(tree)}
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "jaxdenoise", "denoise", str(path), str(out)], check=True, env=env,
                   cwd=tree, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    whole = time.perf_counter() - start
    if not phases:
        return {"whole_process": whole}
    child = subprocess.run([sys.executable, "-c", PHASES, str(path)], check=True, env=env, cwd=tree,
                           capture_output=True, text=True)
    return {"whole_process": whole, **json.loads(child.stdout.strip().splitlines()[-1])}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--base", required=True, help="the revision to compare against (e.g. the branch point)")
    parser.add_argument("--meshes", default="sharp_sphere", help="comma-separated names of bench_core.MESHES")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--phases", action="store_true", help="also a child's import, loading and denoise calls")
    args = parser.parse_args(argv)
    names = args.meshes.split(",")
    unknown = sorted(set(names) - set(MESHES))
    if unknown:
        parser.error(f"--meshes: unknown {', '.join(unknown)}; known: {', '.join(MESHES)}")
    root = meshes_or_say_why()
    if root is None:
        return 0
    rows = []
    with tempfile.TemporaryDirectory(prefix="jaxdenoise-ab-") as tmp:
        tmp = Path(tmp)
        trees = {"base": checkout(args.base, tmp / "base"), "this": REPO}
        for name in names:
            path = root / MESHES[name]
            faces = len(load(path).faces)
            runs = {version: [] for version in trees}
            for i in range(args.repeats + 1):
                for version, tree in trees.items():
                    result = run_once(tree, tmp / f"cache-{version}", path, tmp / f"out-{version}{path.suffix}",
                                      args.phases)
                    if i:  # the first run of each fills its cache
                        runs[version].append(result)
            for version, results in runs.items():
                for key in results[0]:
                    rows.append({"metric": f"process_{key}" if key != "whole_process" else "denoise_process_warm_cache",
                                 "value": statistics.median(r[key] for r in results), "unit": "s", "mesh": name,
                                 "faces": faces, "version": version, "runs": [round(r[key], 3) for r in results]})
            for key in runs["this"][0]:
                metric = f"process_{key}" if key != "whole_process" else "denoise_process_warm_cache"
                pair = {r["version"]: r["value"] for r in rows if r["metric"] == metric and r["mesh"] == name}
                rows.append({"metric": f"{metric}_ratio_this_to_base", "value": pair["this"] / pair["base"],
                             "unit": "x", "mesh": name, "faces": faces})
                print(f"{name} {metric:<34} base {pair['base']:7.3f} s  this {pair['this']:7.3f} s", flush=True)
    out = write_results("start_ab", rows, {"base": args.base, "this": subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()})
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
