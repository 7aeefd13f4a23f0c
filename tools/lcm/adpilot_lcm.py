"""Shared helpers for adpilot's LCM log tools: Python classes for the schemas in
src/telemetry/lcm (generated with lcm-gen into a temporary folder on each run, never
committed), fingerprint lookup, and flattening of a decoded message into CSV columns."""

import importlib
import os
import shutil
import subprocess
import sys
import tempfile

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCHEMA_DIR = os.path.join(REPO, "src", "telemetry", "lcm")


def _lcm_gen(args):
    """Runs lcm-gen: the pip wheel's copy when the lcm module has one, else the one on PATH."""
    try:
        import lcm  # noqa: F401  (pip package `lcm`)
        if hasattr(lcm, "run_script"):
            return lcm.run_script("lcm-gen", args)
    except ImportError:
        pass
    exe = shutil.which("lcm-gen")
    if exe is None:
        sys.exit("adpilot_lcm: lcm-gen not found (pip install lcm, or apt install liblcm-bin)")
    return subprocess.call([exe] + args)


def load_types(schema_dir=SCHEMA_DIR):
    """Returns {packed fingerprint (bytes): class} for every adpilot type."""
    schemas = sorted(os.path.join(schema_dir, f) for f in os.listdir(schema_dir)
                     if f.endswith(".lcm"))
    if not schemas:
        sys.exit(f"adpilot_lcm: no .lcm files in {schema_dir}")
    out = tempfile.mkdtemp(prefix="adpilot-lcmtypes-")
    if _lcm_gen(["-p", "--ppath", out] + schemas) != 0:
        sys.exit("adpilot_lcm: lcm-gen failed")
    sys.path.insert(0, out)
    types = {}
    for path in schemas:
        name = os.path.splitext(os.path.basename(path))[0]
        cls = getattr(importlib.import_module(f"adpilot.{name}"), name)
        types[cls._get_packed_fingerprint()] = cls
    shutil.rmtree(out, ignore_errors=True)  # modules are loaded; the files are not needed
    return types


def flatten(msg, prefix=""):
    """[(column, value)] for a decoded message: arrays get _i suffixes, nested types _field."""
    cols = []

    def walk(name, value):
        if hasattr(value, "__slots__"):
            for field in value.__slots__:
                walk(f"{name}_{field}" if name else field, getattr(value, field))
        elif isinstance(value, (list, tuple)):
            for i, v in enumerate(value):
                walk(f"{name}_{i}", v)
        elif isinstance(value, bool):
            cols.append((name, int(value)))
        else:
            cols.append((name, value))

    walk(prefix, msg)
    return cols
