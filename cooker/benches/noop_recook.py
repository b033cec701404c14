#!/usr/bin/env python3
"""No-op re-cook timings, interleaved in one run (issue 10): what a `cooker build` costs when
every pack is up to date, for one or more cooker binaries and option sets.

    python3 cooker/benches/noop_recook.py [--reps N] LABEL=COOKER[:OPTIONS] ... -- PATH...

Each LABEL gets its own output folder (cooked once, cold, before the timings), then the no-op
builds of all labels run in turn, N rounds (default 9), so that load on the machine falls on all
of them alike. Prints the median wall time of each label, its ratio to the first label, and the
`hash` phase of `--timings-json` (median). Example, the build before the stat records against this
one, plain and with `--verify`:

    python3 cooker/benches/noop_recook.py before=/tmp/cooker-before after=target/release/cooker \\
        after-verify=target/release/cooker:--verify -- assets
"""
import json, os, statistics, subprocess, sys, tempfile, time

def main():
    args = sys.argv[1:]
    reps = 9
    if args[:1] == ["--reps"]:
        reps, args = int(args[1]), args[2:]
    split = args.index("--")
    labels, paths = args[:split], args[split + 1:]
    runs = []
    tmp = tempfile.mkdtemp(prefix="noop-")
    for spec in labels:
        label, rest = spec.split("=", 1)
        binary, _, opts = rest.partition(":")
        out = os.path.join(tmp, label)
        runs.append((label, binary, opts.split() if opts else [], out))
    # Cold cooks, then one no-op each (it records what a first no-op may record).
    for label, binary, opts, out in runs:
        for _ in range(2):
            subprocess.run([binary, "build", *paths, "--out", out, "-q"], check=True,
                           stdout=subprocess.DEVNULL)
    times = {label: [] for label, *_ in runs}
    hashes = {label: [] for label, *_ in runs}
    for _ in range(reps):
        for label, binary, opts, out in runs:
            js = os.path.join(tmp, label + ".json")
            t0 = time.perf_counter()
            p = subprocess.run([binary, "build", *paths, "--out", out, "-q", *opts,
                                "--timings-json", js], check=True, capture_output=True, text=True)
            times[label].append(time.perf_counter() - t0)
            if "0 cooked" not in p.stdout:
                sys.exit(f"{label}: not a no-op: {p.stdout}")
            with open(js) as f:
                phases = {x["phase"]: x["ms"] for x in json.load(f)["phases"]}
            hashes[label].append(phases.get("hash", float("nan")))
    base = statistics.median(times[runs[0][0]])
    print(f"{'label':<16} {'no-op ms':>10} {'ratio':>7} {'hash phase ms':>14}")
    for label, *_ in runs:
        m = statistics.median(times[label])
        print(f"{label:<16} {m * 1e3:>10.1f} {m / base:>7.3f} {statistics.median(hashes[label]):>14.2f}")

main()
