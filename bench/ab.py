#!/usr/bin/env python3
"""Time two builds of a benchmark in alternating rounds; print the median ratio.

Usage:
    python3 bench/ab.py ROUNDS PAIR OLD_BINARY NEW_BINARY [ARGS...]

Each round runs OLD_BINARY ARGS and NEW_BINARY ARGS (in turn first), each
printing `median X ms`; with PAIR = 1 each runs as two copies at once (the
sweep's two jobs side by side) and counts their mean. A machine whose speed
drifts slows both of a round alike, so the median over rounds of new/old is
the figure (with its quartiles). Build the two binaries from two commits,
e.g. `cargo bench -p experiments --bench paper_iteration --no-run` at each
and copy `target/release/deps/paper_iteration-*`.

Only the standard library.
"""

import re
import statistics
import subprocess
import sys


def median_ms(binary, args, pair):
    runs = [subprocess.Popen([binary, *args], stdout=subprocess.PIPE, text=True)
            for _ in range(2 if pair else 1)]
    outs = [p.communicate()[0] for p in runs]
    return statistics.fmean(float(re.search(r"median ([0-9.]+) ms", o).group(1)) for o in outs)


def main():
    if len(sys.argv) < 5:
        raise SystemExit(__doc__)
    rounds, pair = int(sys.argv[1]), sys.argv[2] == "1"
    old, new, args = sys.argv[3], sys.argv[4], sys.argv[5:]
    ratios = []
    for r in range(rounds):
        if r % 2 == 0:
            o = median_ms(old, args, pair)
            n = median_ms(new, args, pair)
        else:
            n = median_ms(new, args, pair)
            o = median_ms(old, args, pair)
        ratios.append(n / o)
        print(f"round {r + 1}: old {o:.1f} ms, new {n:.1f} ms, ratio {n / o:.3f}", flush=True)
    q = statistics.quantiles(ratios, n=4)
    print(f"{' '.join(args)}{' (two at once)' if pair else ''}: new/old median {statistics.median(ratios):.3f} "
          f"over {rounds} rounds (quartiles {q[0]:.3f}-{q[2]:.3f})")


if __name__ == "__main__":
    main()
