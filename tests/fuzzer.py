"""A structured fuzzer of fogvol's inputs: the shipped scenes with fields set to special values,
wrong types and lengths, keys deleted and added, values animated, text damaged and nested too
deep, meshes and slides replaced by broken files, and command lines with hostile options.

Each case runs ``fogvol render`` in this process (tests/test_fuzz.py runs a few hundred of them,
``python bench/fuzz.py --cases N`` as many as asked, in worker processes) and ends in one of:

* ``error``: a one-line error naming the file, field and value, exit status 2;
* ``ok``: a render whose every layer is finite;
* ``traceback``: any other exception (a defect);
* ``nonfinite``: a NaN or an Inf in a written image (a defect);
* ``hang``: over the case's time limit (a defect);
* ``memory``: the process's peak memory over the limit (a defect).
"""

from __future__ import annotations

import io
import json
import math
import os
import random
import re
import shutil
import signal
import sys
import tomllib
import traceback
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass, field

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = ["dusty_room", "stage_spot", "lantern_omni", "sun_sweep"]
BASE = """[camera]
position = [0, 1, 5]
look_at = [0, 1, 0]
resolution = [16, 16]
[medium]
sigma_s = 0.1
[[light]]
position = [0, 3, 0]
aim = [0, 0, 0]
"""
OUTCOMES = ("error", "ok", "traceback", "nonfinite", "hang", "memory")
# the ends of fogvol's documented ranges (README, "Scene files"): valid, and where overflow lurks
EXTREMES = [1e-6, 1e-7, 1e-30, 0.01, 0.999, -0.999, 179.0, 16.0, 10.0, 1e3, -1e3, 1e4, 1e6, -1e6, 1e7, -1e7, 1e9,
            1e30, 0.0, 65504.0, 1e5, 0.2, 2.0**-60]
MEMORY_LIMIT = 2 << 30  # bytes of peak resident memory a case may take

BIG_INT = 10**400
SPECIALS = [0, -0.0, 1, -1, 0.5, 2, 1e-320, 5e-324, 1e-310, 1e-30, 1e-7, 1e-6, 1e6, 1e7, 1e9, 1e10, 1e30,
            1e300, 1.7976931348623157e308, 3e38, 3.5e38, float("nan"), float("inf"), float("-inf"), 2**31 - 1,
            2**31, 2**53 + 1, 2**63 - 1, -(2**63), BIG_INT, True, False, "text", "", [], [1], [1, 2], [0, 0, 0],
            [1, 2, 3, 4, 5], [1e308, -1e308, 0], ["a", "b"], {}, {"a": 1}, [[1, 2], [3, 4]]]


# --------------------------------------------------------------------------------------------------
# TOML out (tomllib reads only): enough for scene documents and what the mutations put in them
# --------------------------------------------------------------------------------------------------

def _key(k) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def _tables(prefix: str, table: dict, lines: list, array: bool):
    lines.append(f"[[{prefix}]]" if array else f"[{prefix}]")
    subs = []
    for k, v in table.items():
        if isinstance(v, dict) and v and k in ("shadow",):
            subs.append((k, v, False))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v) and k in ("blocker",):
            subs.extend((k, x, True) for x in v)
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    for k, v, arr in subs:
        _tables(f"{prefix}.{k}", v, lines, arr)


def dumps(doc: dict) -> str:
    lines = []
    for k, v in doc.items():
        if isinstance(v, dict):
            _tables(_key(k), v, lines, False)
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for t in v:
                _tables(_key(k), t, lines, True)
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------------
# cases
# --------------------------------------------------------------------------------------------------

@dataclass
class Case:
    seed: int
    kind: str
    text: str | bytes
    args: list = field(default_factory=list)
    assets: dict = field(default_factory=dict)  # file name -> a generator's name (see _ASSETS)
    scene_name: str = "scene.toml"


def _base_docs() -> dict:
    docs = {"base": tomllib.loads(BASE)}
    for name in SCENES:
        with open(os.path.join(ROOT, "scenes", name + ".toml"), "rb") as fh:
            doc = tomllib.load(fh)
        for light in doc.get("light", []):  # small maps: a case renders in tens of milliseconds
            light.setdefault("shadow", {})["resolution"] = 64
        # the render modes, spelled out so that mutations reach them
        doc.setdefault("render", {}).update(aa=1, fog_scale=1.0, shadow_samples=1, exact_slabs=True)
        docs[name] = doc
    return docs


_DOCS = None


def _paths(doc, prefix=()):
    """Every (container, key) in a document, nested tables and arrays of tables included."""
    out = []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc)
    for k, v in items:
        out.append((doc, k, prefix + (k,)))
        if isinstance(v, dict) and not ("keys" in v):
            out += _paths(v, prefix + (k,))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            out += _paths(v, prefix + (k,))
    return out


def _special(rng):
    v = rng.choice(SPECIALS)
    return json.loads(json.dumps(v)) if isinstance(v, (list, dict)) else v


def _perturb(rng, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return _special(rng)
    return rng.choice([-v, v * 10.0 ** rng.randint(-12, 12), v + rng.uniform(-3, 3), 0.0, v * 1e300])


def _track(rng, v):
    n = rng.randint(1, 4)
    times = sorted(rng.uniform(-2, 12) for _ in range(n))
    if rng.random() < 0.2:
        times = times[::-1]
    keys = []
    for t in times:
        val = v if rng.random() < 0.3 else (_perturb(rng, v) if not isinstance(v, list) else
                                            [_perturb(rng, x) if rng.random() < 0.5 else x for x in v])
        keys.append([t if rng.random() > 0.05 else _special(rng), val])
    track = {"keys": keys}
    if rng.random() < 0.5:
        track["interp"] = rng.choice(["linear", "smooth", "hold", "cubic", 3])
    return track


def _mutate_doc(rng, doc):
    paths = _paths(doc)
    kind = rng.choice(["special", "special", "perturb", "perturb", "length", "delete", "unknown", "animate",
                       "animate", "nest", "table", "extreme", "extreme", "extreme"])
    container, k, where = rng.choice(paths)
    v = container[k]
    if kind == "extreme":  # several numbers at the ends of their ranges: the scene is often still valid
        numeric = [(c, key, w) for c, key, w in paths if isinstance(c[key], (int, float)) and not isinstance(c[key], bool)
                   or isinstance(c[key], list) and c[key] and all(isinstance(x, (int, float)) for x in c[key])]
        for c, key, w in rng.sample(numeric, min(len(numeric), rng.randint(1, 4))):
            if isinstance(c[key], list):
                c[key][rng.randrange(len(c[key]))] = rng.choice(EXTREMES)
            else:
                c[key] = rng.choice(EXTREMES)
        return f"extreme:{'.'.join(map(str, where))}"
    if kind == "special":
        container[k] = _special(rng)
    elif kind == "perturb":
        if isinstance(v, list) and v and all(isinstance(x, (int, float)) for x in v):
            i = rng.randrange(len(v))
            v[i] = _perturb(rng, v[i])
        else:
            container[k] = _perturb(rng, v)
    elif kind == "length" and isinstance(v, list):
        container[k] = v[:rng.randint(0, max(len(v) - 1, 0))] if rng.random() < 0.5 else v + v[:2] + [1.0]
    elif kind == "delete":
        del container[k]
    elif kind == "unknown":
        target = container if isinstance(container, dict) else doc
        target[rng.choice(["bogus", "Width", "planes", "keys", "camera", "light"])] = _special(rng)
    elif kind == "animate":
        if isinstance(container, dict) and not isinstance(v, (dict, str)):
            container[k] = _track(rng, v)
    elif kind == "nest":  # written into the text after dumps (a nested value too deep for Python's own)
        container[k] = f"__NEST_{rng.choice([50, 500, 1200])}_{rng.choice(['array', 'table'])}__"
    elif kind == "table":
        doc[rng.choice(["light", "mesh", "camera"])] = rng.choice([5, [1, 2], {}, [{}], [{"position": [0, 1, 2]}]])
    return f"{kind}:{'.'.join(map(str, where))}"


def _unnest(text: str) -> str:
    def nested(m):
        depth = int(m.group(1))
        return "[" * depth + "]" * depth if m.group(2) == "array" else "{a = " * depth + "1" + " }" * depth

    return re.sub(r'"__NEST_(\d+)_(array|table)__"', nested, text)


def _damage(rng, text: str) -> str:
    kind = rng.choice(["truncate", "delete", "insert", "duplicate", "bytes", "dotted", "bigint"])
    if kind == "truncate":
        return text[:rng.randrange(len(text))]
    if kind == "delete":
        i = rng.randrange(len(text))
        return text[:i] + text[i + 1:]
    if kind == "insert":
        i = rng.randrange(len(text))
        return text[:i] + rng.choice(["[", "]", "=", "\"", "{", "\n[[light]]\n", "\x00", "#"]) + text[i:]
    if kind == "duplicate":
        lines = text.splitlines()
        i = rng.randrange(len(lines))
        return "\n".join(lines[:i + 1] + lines[i:]) + "\n"
    if kind == "bytes":
        i = rng.randrange(len(text))
        return text[:i] + "".join(chr(rng.randint(1, 0x2FFF)) for _ in range(rng.randint(1, 8))) + text[i:]
    if kind == "dotted":
        return text + "x" + ".x" * rng.choice([10, 5000]) + " = 1\n"
    digits = rng.choice([30, 400, 5000])
    return re.sub(r"(?m)^(\w+) = [-0-9.e]+$", lambda m: f"{m.group(1)} = 1{'0' * digits}", text, count=1)


def _asset_case(rng, doc) -> tuple[str, dict]:
    """Point a mesh or a light's cookie at a broken file (made by _ASSETS)."""
    name = rng.choice(sorted(_ASSETS))
    if name.endswith((".png", ".exr")) or not doc.get("mesh") or rng.random() < 0.4:
        lights = doc.setdefault("light", [{"position": [0, 3, 0], "aim": [0, 0, 0]}])
        if isinstance(lights, list) and lights and isinstance(lights[0], dict):
            lights[0]["cookie"] = name
            lights[0]["type"] = "spot"
    else:
        doc["mesh"][0]["file"] = name
    return f"asset:{name}", {name: name}


OPTIONS = [["--precision", "fp24"], ["--precision", "fp16"], ["--rounding", "truncate"], ["--jitter"], ["--half"],
           ["--threads", "1"], ["--threads", "0"], ["--threads", "100000"], ["--threads", "-1"],
           ["--resolution", "0x0"], ["--resolution", "99999x2"], ["--resolution", "1x1"], ["--resolution", "3x"],
           ["--planes", "0"], ["--planes", "-3"], ["--planes", "1"], ["--planes", "70000"], ["--planes", "2.5"],
           ["--exposure", "nan"], ["--exposure", "-1"], ["--exposure", "1e300"], ["--frames", "0-50000000"],
           ["--frames", "3-1"], ["--frames", "x"], ["--device", "cuda:7"], ["--preview", "out.exr"],
           ["--preview", "p.png"], ["--full-kernel"], ["--bogus"], ["--frames", "0-1"],
           ["--aa", "2"], ["--aa", "4"], ["--aa", "0"], ["--aa", "5"], ["--aa", "2.5"], ["--fog-scale", "0.5"],
           ["--fog-scale", "0.25"], ["--fog-scale", "0.3"], ["--fog-scale", "nan"], ["--shadow-samples", "4"],
           ["--shadow-samples", "0"], ["--shadow-samples", "100000"], ["--no-exact-slabs"]]


def make_case(seed: int) -> Case:
    global _DOCS
    if _DOCS is None:
        _DOCS = _base_docs()
    rng = random.Random(seed)
    base = rng.choice(sorted(_DOCS))
    doc = json.loads(json.dumps(_DOCS[base], allow_nan=True))
    kinds, assets, args = [], {}, []
    for _ in range(rng.choice([1, 1, 1, 2, 3])):
        roll = rng.random()
        try:
            if roll < 0.12:
                kind, a = _asset_case(rng, doc)
                assets.update(a)
                kinds.append(kind)
            elif roll < 0.2:
                args += rng.choice(OPTIONS)
                kinds.append("option")
            else:
                kinds.append(_mutate_doc(rng, doc))
        except (TypeError, KeyError, IndexError, AttributeError, OverflowError):  # no such place, or no such number
            kinds.append("skipped")
    try:
        text = _unnest(dumps(doc))
    except (TypeError, ValueError, RecursionError):
        text = BASE
    if rng.random() < 0.12:
        text = _damage(rng, text)
        kinds.append("damage")
    return Case(seed=seed, kind=f"{base}:" + ",".join(kinds), text=text, args=args, assets=assets)


# --------------------------------------------------------------------------------------------------
# broken assets
# --------------------------------------------------------------------------------------------------

def _nan_obj(path):
    with open(path, "w") as fh:
        fh.write("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")


def _huge_obj(path):
    with open(path, "w") as fh:
        fh.write("v 0 0 0\nv 1e300 0 0\nv 0 1e39 0\nf 1 2 3\n")


def _garbage(path):
    with open(path, "wb") as fh:
        fh.write(bytes(random.Random(7).randrange(256) for _ in range(600)))


def _empty(path):
    open(path, "w").close()


def _huge_png(path):
    from PIL import Image

    Image.new("L", (12000, 12000)).save(path)


def _hot_exr(path):
    import fogvol as fv

    v = np.full((4, 4), 3e38, np.float32)
    fv.write_exr(path, {"R": v, "G": v, "B": v})


def _nan_exr(path):
    import OpenEXR  # (fogvol's writer refuses NaN: the file is made by hand)

    v = np.full((4, 4), np.nan, np.float32)
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                      {"R": v, "G": v, "B": v}) as f:
        f.write(path)


_ASSETS = {"nan.obj": _nan_obj, "huge.obj": _huge_obj, "junk.obj": _garbage, "junk.stl": _garbage,
           "junk.glb": _garbage, "junk.ply": _garbage, "empty.obj": _empty, "junk.png": _garbage,
           "huge.png": _huge_png, "hot.exr": _hot_exr, "nan.exr": _nan_exr, "missing.obj": None,
           "missing.png": None}


def prepare_assets(directory: str):
    """The broken files (once per directory) and the shipped meshes and slides beside them."""
    for sub in ("meshes", "textures"):
        dst = os.path.join(directory, sub)
        if not os.path.exists(dst):
            shutil.copytree(os.path.join(ROOT, "scenes", sub), dst)
    for name, make in _ASSETS.items():
        p = os.path.join(directory, name)
        if make is not None and not os.path.exists(p):
            make(p)


# --------------------------------------------------------------------------------------------------
# running a case
# --------------------------------------------------------------------------------------------------

class _Timeout(BaseException):
    pass


def _alarm(signum, frame):
    raise _Timeout()


def _peak_rss() -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    return 0


def _reset_peak():
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pass


def run_case(case: Case, directory: str, timeout: int = 60) -> tuple[str, str]:
    """(outcome, detail) of one case, run in this process in ``directory`` (prepare_assets'd)."""
    from fogvol.cli import main

    scene = os.path.join(directory, case.scene_name)
    out = os.path.join(directory, "out.exr")
    for p in (out, os.path.join(directory, "p.png")):
        if os.path.exists(p):
            os.remove(p)
    mode = "wb" if isinstance(case.text, bytes) else "w"
    with open(scene, mode) as fh:
        fh.write(case.text)
    args = list(case.args)
    if "--resolution" not in args and not ("resolution" in case.kind and "camera" in case.kind):
        args += ["--resolution", "24x14"]
    if "--planes" not in args:
        args += ["--planes", "8"]
    if "--full-kernel" not in args:
        args.append("--full-kernel")  # one kernel a precision: no compile for every feature set a mutant makes
    argv = ["render", scene, "-o", out, "--quiet", *args]
    os.environ["FOGVOL_MAX_MEMORY"] = str(int(MEMORY_LIMIT / 0.8 * 0.7))  # (fogvol.memory keeps 80% of it)
    err, sink = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(timeout)
    _reset_peak()
    try:
        with redirect_stderr(err), redirect_stdout(sink):
            rc = main(argv)
    except SystemExit as e:
        rc = e.code
    except _Timeout:
        return "hang", case.kind
    except MemoryError:
        return "memory", case.kind
    except BaseException:  # noqa: BLE001 (anything else is the defect being looked for)
        return "traceback", case.kind + "\n" + traceback.format_exc(limit=6)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    if _peak_rss() > MEMORY_LIMIT:
        return "memory", f"{case.kind}: peak {_peak_rss() >> 20} MiB"
    msg = "".join(line for line in err.getvalue().splitlines(True) if not line.startswith("fogvol: compiling"))
    if rc == 2:
        one_line = msg.startswith("fogvol: error: ") and msg.count("\n") == 1
        return ("error", msg.strip()) if one_line else ("traceback", f"{case.kind}: not one line: {msg!r}")
    if rc == 0:
        return _check_outputs(directory, case)
    return "traceback", f"{case.kind}: exit {rc}: {msg[-400:]}"


def _check_outputs(directory, case) -> tuple[str, str]:
    import fogvol as fv

    outs = [f for f in os.listdir(directory) if re.fullmatch(r"out(_\d+)?\.exr", f)]
    if not outs:
        return "traceback", f"{case.kind}: exit 0 and no image"
    for f in outs:
        ch = fv.read_exr(os.path.join(directory, f))
        if not all(np.all(np.isfinite(v)) for v in ch.values()):
            return "nonfinite", f"{case.kind}: {f}"
        os.remove(os.path.join(directory, f))
    return "ok", case.kind


def run_cases(seeds, directory: str, timeout: int = 60) -> dict:
    """Outcome counts and the defects' details for the cases of ``seeds``."""
    prepare_assets(directory)
    counts = {k: 0 for k in OUTCOMES}
    defects = []
    for seed in seeds:
        outcome, detail = run_case(make_case(seed), directory, timeout)
        counts[outcome] += 1
        if outcome not in ("error", "ok"):
            defects.append((seed, outcome, detail))
    return dict(counts=counts, defects=defects)


if __name__ == "__main__":  # python tests/fuzzer.py SEED: one case, its text and outcome
    import tempfile

    sys.path.insert(0, ROOT)
    c = make_case(int(sys.argv[1]))
    print(c.kind, c.args)
    print(c.text if isinstance(c.text, str) else c.text[:400])
    with tempfile.TemporaryDirectory() as d:
        prepare_assets(d)
        print(run_case(c, d))
