#!/usr/bin/env python3
"""What a remote-cache hit costs against a cold cook (docs/BENCHMARKS.md, "Remote cache").

    python3 cooker/benches/remote_hit.py [--rounds N] [--cooker PATH] SCENE...

Each round runs, interleaved so that all see the same load, with a fresh empty local cache each:

- cold: `cooker build SCENE... --out EMPTY -q` (no remote);
- cold + upload: the same with `--remote-cache file://EMPTY_STORE` (a miss, then the upload);
- hit: `--remote-cache file://STORE` where STORE holds the packs (download, verify, write);

and prints the median wall time of each, with the ratio to the cold cook. The store is a local
folder (`file://`): the figures are the cooker's own cost of a hit (lookups, blake3, the player's
checks, the atomic write), without a network; a network adds the pack's transfer time.
"""

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time


def run(cmd):
    start = time.perf_counter()
    out = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - start
    if out.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{out.stdout}\n{out.stderr}")
    return wall, out.stdout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--cooker", default="target/release/cooker")
    ap.add_argument("scenes", nargs="+")
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="remote-hit-")
    try:
        store = os.path.join(tmp, "store")
        seed = os.path.join(tmp, "seed")
        _, log = run([args.cooker, "build", *args.scenes, "--out", seed, "-q", "--remote-cache", store])
        pack_bytes = sum(
            os.path.getsize(os.path.join(store, f)) for f in os.listdir(store) if f.endswith(".pack")
        )
        times = {"cold": [], "cold + upload": [], "hit": []}
        for r in range(args.rounds):
            for label in times:
                out = os.path.join(tmp, f"out-{r}-{label.replace(' ', '')}")
                cmd = [args.cooker, "build", *args.scenes, "--out", out, "-q"]
                if label == "cold + upload":
                    cmd += ["--remote-cache", os.path.join(tmp, f"empty-{r}")]
                elif label == "hit":
                    cmd += ["--remote-cache", store]
                wall, log = run(cmd)
                if label == "hit" and "0 cooked" not in log:
                    sys.exit(f"the hit cooked:\n{log}")
                times[label].append(wall)
                shutil.rmtree(out)
        cold = statistics.median(times["cold"])
        print(f"scenes: {' '.join(args.scenes)}; packs {pack_bytes / 1e6:.1f} MB; "
              f"{args.rounds} rounds, median wall time")
        print("| build | median | ratio to cold | all runs |")
        print("|---|---|---|---|")
        for label, ts in times.items():
            m = statistics.median(ts)
            runs = ", ".join(f"{t * 1e3:.0f}" for t in ts)
            print(f"| {label} | {m * 1e3:.1f} ms | {m / cold:.3f} | {runs} ms |")
    finally:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
