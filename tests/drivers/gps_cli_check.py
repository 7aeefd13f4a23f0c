#!/usr/bin/env python3
"""End-to-end check of `adpilot gps --file CAPTURE --json`: writes a capture with interleaved
garbage, truncated and corrupted frames (tools/make-marvelmind-capture, independent Python frame
builder with crcmod's CRC), decodes it with the CLI and compares every sample with the expected list.

  gps_cli_check.py ADPILOT_BINARY MAKE_CAPTURE_SCRIPT WORK_DIR
"""
import json
import os
import subprocess
import sys


def main():
    adpilot, maker, work = sys.argv[1:4]
    os.makedirs(work, exist_ok=True)
    cap = os.path.join(work, "gps_capture.bin")
    exp = os.path.join(work, "gps_expected.jsonl")
    subprocess.run([sys.executable, maker, cap, "--expected", exp, "--seed", "3", "--repeat", "30"],
                   check=True)
    run = subprocess.run([adpilot, "gps", "--file", cap, "--json"], capture_output=True, text=True)
    if run.returncode != 0:
        sys.exit(f"adpilot gps exited {run.returncode}: {run.stderr}")
    got = [json.loads(line) for line in run.stdout.splitlines()]
    want = [json.loads(line) for line in open(exp)]
    if len(got) != len(want):
        sys.exit(f"decoded {len(got)} samples, expected {len(want)}")
    for i, (g, w) in enumerate(zip(got, want)):
        for key, value in w.items():
            ok = abs(g[key] - value) < 1e-9 if isinstance(value, float) else g[key] == value
            if not ok:
                sys.exit(f"sample {i}: {key} = {g.get(key)!r}, expected {value!r}\n  got {g}")
        if g["type"] == "position" and not g["valid"]:
            assert g["flags"] & 1, "a not-valid position must carry flags bit 0"
    counters = json.loads(run.stderr.strip().splitlines()[-1])
    if counters["crc_errors"] == 0 or counters["bytes_skipped"] == 0:
        sys.exit(f"the capture should have exercised resync: {counters}")
    if counters["bytes_in"] != counters["bytes_in_frames"] + counters["bytes_skipped"]:
        sys.exit(f"bytes not accounted for: {counters}")
    print(f"gps_cli_check: {len(got)} samples match; counters {counters}")


if __name__ == "__main__":
    main()
