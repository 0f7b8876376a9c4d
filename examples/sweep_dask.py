"""A small gait atlas on a Dask cluster: two grid points, two worker processes.

    python examples/sweep_dask.py --output atlas          # level and the paper's 20 cm, T = 0.5 s
    python examples/sweep_dask.py --fast --output atlas   # the same points, fewer iterations

The cluster is a ``dask.distributed.LocalCluster`` on 127.0.0.1 (two processes, no dashboard);
for a real cluster, pass its scheduler's address instead (``--scheduler tcp://HOST:PORT``, the
same as ``rabbit-pin sweep --scheduler``). ``run_sweep`` takes any
``concurrent.futures.Executor``; Dask's is ``Client.get_executor()``. The two points differ in
rise, so they form two warm-start chains and run in parallel.

Writes OUTPUT/atlas.csv, OUTPUT/rows.jsonl (resumable: run it again and the
finished points are skipped) and OUTPUT/points/<key>/solution.json. Needs the ``cluster``
extra (``pip install -e ".[cluster]"``; the ``test`` extra has it too).
``RABBIT_PIN_FAST=1`` is the same as ``--fast``. Exit status 0 when every point is feasible.
"""

from __future__ import annotations

import argparse
import os

from dask.distributed import Client, LocalCluster

import rabbit_pin as rp


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--output", "-o", default="atlas", help="the sweep's directory")
    ap.add_argument("--fast", action="store_true", help="fewer iterations per point")
    ap.add_argument("--scheduler", help="an existing Dask scheduler (default: a LocalCluster)")
    args = ap.parse_args(argv)
    fast = args.fast or os.environ.get("RABBIT_PIN_FAST") == "1"

    spec = rp.SweepSpec(
        axes={"rise": [0.0, 0.2], "duration": [0.5]},  # 2 points; tread 0.4, mu 0.69
        maxiter=1000 if fast else 3000,
        timeout=120.0,
    )
    if args.scheduler:
        client = Client(args.scheduler)
        cluster = None
    else:
        cluster = LocalCluster(
            processes=True,
            n_workers=2,
            threads_per_worker=1,
            host="127.0.0.1",
            dashboard_address=None,
        )
        client = Client(cluster)
    try:
        rows = rp.run_sweep(spec, args.output, executor=client.get_executor())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    for row in rows:
        print(
            f"rise {row['rise']:.3f} m, T {row['duration']:.2f} s: success {row['success']}, "
            f"J = {row['cost']:.2f}, {row['iterations']} iterations, {row['wall_time']:.1f} s"
        )
        if not row["success"]:
            print(f"    {row['message']}")
    print(f"wrote {args.output}/atlas.csv; the map: rabbit-pin report {args.output}")
    return 0 if all(row["success"] for row in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
