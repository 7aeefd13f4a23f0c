"""Converts an lcm-logger log into one CSV file per channel, decoding adpilot's types.

    tools/lcm/lcm2csv LOG [-o OUTDIR] [-c REGEX]

Each CSV has log_utime (µs since the epoch, when lcm-logger received the message), t_s (seconds
since the log's first event), then every field of the message (arrays as name_0, name_1, ...,
nested types as name_field). Channels whose messages are not adpilot types are counted and
skipped. Needs PyPI's `lcm` for the log reader:
tools/install-deps installs it into the project's Python (.venv)."""

import argparse
import csv
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import adpilot_lcm  # noqa: E402


def main():
    p = argparse.ArgumentParser(prog="lcm2csv", description=__doc__.splitlines()[0])
    p.add_argument("log", help="an lcm-logger file")
    p.add_argument("-o", "--outdir", help="output folder (default: LOG without extension + _csv)")
    p.add_argument("-c", "--channels", default=".*", help="regex of channels to convert")
    args = p.parse_args()
    try:
        import lcm
    except ImportError:
        sys.exit("lcm2csv: the Python lcm module is missing: run tools/install-deps "
                 "(it installs PyPI's lcm into .venv)")

    outdir = args.outdir or os.path.splitext(args.log)[0] + "_csv"
    os.makedirs(outdir, exist_ok=True)
    types = adpilot_lcm.load_types()
    wanted = re.compile(f"^(?:{args.channels})$")

    writers, files, counts, skipped = {}, {}, {}, {}
    t0 = None
    for event in lcm.EventLog(args.log, "r"):
        if t0 is None:
            t0 = event.timestamp
        if not wanted.match(event.channel):
            continue
        cls = types.get(bytes(event.data[:8]))
        if cls is None:
            skipped[event.channel] = skipped.get(event.channel, 0) + 1
            continue
        try:
            msg = cls.decode(event.data)
        except ValueError:
            skipped[event.channel] = skipped.get(event.channel, 0) + 1
            continue
        cols = adpilot_lcm.flatten(msg)
        w = writers.get(event.channel)
        if w is None:
            safe = re.sub(r"[^A-Za-z0-9_.-]", "_", event.channel)
            f = open(os.path.join(outdir, f"{safe}.csv"), "w", newline="")
            files[event.channel] = f
            w = writers[event.channel] = csv.writer(f)
            w.writerow(["log_utime", "t_s"] + [c for c, _ in cols])
        w.writerow([event.timestamp, f"{(event.timestamp - t0) * 1e-6:.6f}"] +
                   [v for _, v in cols])
        counts[event.channel] = counts.get(event.channel, 0) + 1
    for f in files.values():
        f.close()

    for ch in sorted(counts):
        print(f"{ch}: {counts[ch]} messages -> {os.path.join(outdir, ch + '.csv')}")
    for ch in sorted(skipped):
        print(f"{ch}: {skipped[ch]} messages skipped (not an adpilot type)", file=sys.stderr)
    if not counts:
        sys.exit("lcm2csv: no adpilot messages in the log")


if __name__ == "__main__":
    main()
