"""Fans a harness run out over an existing Ray cluster: one Ray task per shard.

``harness run SCENARIO --ray ADDRESS`` starts this (``python -m
insertion_envs.ray_launcher``) after creating the run directory. Each task runs
``harness run RUN_DIR/scenario.yaml --shard K/N -j 1`` on whichever node Ray picks and
returns the shard's files (results, timing, MCAP logs) as bytes, so nodes need the
harness binary and this checkout at the same paths, but no shared filesystem. The
shard's files land in ``RUN_DIR/shards/K/``; the harness merges them into the run.

A shard whose task fails (the node died, the harness exited non-zero) is submitted
again, up to ``--retries`` times, and the run goes on; progress goes to stderr.

Test hook: with ``HARNESS_RAY_FAIL_ONCE=PATH``, the first task to start creates PATH
and fails, so the retry path can be tested.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time


def _log(message):
    print(f"ray: {message}", file=sys.stderr, flush=True)


def run_shard(harness, scenario, index, count, env):
    """Runs one shard in a scratch directory; returns {relative path: bytes}. ``env`` is
    the launcher's environment (Ray's workers do not inherit it)."""
    marker = env.get("HARNESS_RAY_FAIL_ONCE")
    if marker:
        try:
            with open(marker, "x"):
                pass
            raise RuntimeError(f"injected failure of shard {index}/{count} (HARNESS_RAY_FAIL_ONCE)")
        except FileExistsError:
            pass
    with tempfile.TemporaryDirectory(prefix="harness-shard-") as out:
        command = [harness, "run", scenario, "--shard", f"{index}/{count}", "-j", "1", "--out", out]
        done = subprocess.run(command, env=env, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(command)} exited {done.returncode}: {done.stderr[-2000:]}")
        (run_dir,) = [os.path.join(out, d) for d in os.listdir(out)]
        files = {}
        for root, _, names in os.walk(run_dir):
            for name in names:
                if name.endswith(".partial"):
                    continue
                path = os.path.join(root, name)
                with open(path, "rb") as f:
                    files[os.path.relpath(path, run_dir)] = f.read()
        return files


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--address", required=True, help="the Ray cluster, HOST:PORT")
    parser.add_argument("--harness", required=True, help="the harness binary (same path on every node)")
    parser.add_argument("--run-dir", required=True)
    parser.add_argument("--shards", type=int, default=0, help="default: the cluster's CPUs")
    parser.add_argument("--retries", type=int, default=2)
    args = parser.parse_args(argv)
    try:
        import ray
    except ImportError:
        _log("the ray package is missing: .venv/bin/python -m pip install -r envs/requirements-ray.txt")
        return 3

    ray.init(address=args.address, log_to_driver=False)
    shards = args.shards or max(1, int(ray.cluster_resources().get("CPU", 1)))
    scenario = os.path.abspath(os.path.join(args.run_dir, "scenario.yaml"))
    env = {k: v for k, v in os.environ.items() if k not in ("HARNESS_PYTHON", "VIRTUAL_ENV")}
    # A task holds one CPU: one thread for BLAS and for rayon (candle's matrix products),
    # as the harness's own workers have (harness/src/pool.rs, the same list), or a node's
    # shards oversubscribe its cores.
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "RAYON_NUM_THREADS"):
        env.setdefault(var, "1")
    task = ray.remote(num_cpus=1, max_retries=0)(run_shard)

    def submit(index):
        return task.remote(os.path.abspath(args.harness), scenario, index, shards, env)

    pending = {submit(k): (k, 0) for k in range(1, shards + 1)}
    done = 0
    started = time.monotonic()
    _log(f"{shards} shards submitted to {args.address}")
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        ref = ready[0]
        index, attempt = pending.pop(ref)
        try:
            files = ray.get(ref)
        except Exception as exc:  # a node or the harness failed: run the shard again
            reason = str(exc).strip().splitlines()[-1][:300]
            if attempt >= args.retries:
                _log(f"shard {index}/{shards} failed {attempt + 1} times, giving up: {reason}")
                return 1
            _log(f"shard {index}/{shards} failed ({reason}); retrying (attempt {attempt + 2})")
            pending[submit(index)] = (index, attempt + 1)
            continue
        target = os.path.join(args.run_dir, "shards", str(index))
        for rel, data in files.items():
            path = os.path.join(target, rel)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "wb") as f:
                f.write(data)
        done += 1
        _log(f"shard {index}/{shards} done ({done}/{shards}, {time.monotonic() - started:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
