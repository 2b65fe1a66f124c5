"""Seeded scene fuzzer: mutate the example scenes and check that the loader either accepts
a mutant or rejects it with a CgrenderError (exit status 2) -- never another exception.

Loader only (no build, no render), so thousands of mutants take seconds.  Used by
tests/test_reliability.py (2,000 mutants in CI); run by hand for a longer campaign::

    python tests/fuzz_scenes.py 20000 [seed]

Mutations, each applied at a random node of a scene's YAML tree: replace the value by a
hostile one (huge / tiny / negative / non-finite numbers, 1e308, booleans, long strings,
over-long path names, non-ASCII digits, empty and deep containers, hostile implicit
expressions), delete a key, add an unknown key, duplicate a list item, or swap in a
subtree from elsewhere in the scene.
"""
from __future__ import annotations

import copy
import random
import shutil
import sys
import time
import warnings
from collections import Counter
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)

HOSTILE = [
    0, -1, 1, 2, 3, -0.0, 1e308, -1e308, 1e39, 1e-320, 3.5e38, 2**64, -2**63, 0.5,
    float("nan"), float("inf"), True, False, None, "", "x", "a" * 300, "b" * 5000,
    "nope.obj", "../" * 40 + "x.png", "٣", "１.５", [], {}, [[]], [0] * 10, [1e308] * 3,
    [float("nan")] * 3, [0, 0, 0], [1, 2], [1, 2, 3, 4], {"a": 1}, "1/(x-x) + y",
    "(" * 200 + "x" + ")" * 200, "-" * 991 + "x", "+".join(["x"] * 1000), "x^" * 300 + "x",
    "sqrt(-1)", "log(0)", {"sphere": {"radius": 0.5}}, {"union": []}, {"expression": "x"},
    {"grid": "nope.npy", "bounds": [[0, 0, 0], [1, 1, 1]]},
    {"type": "point", "position": [0, 0, 0], "intensity": [1e308, 1, 1]},
]


def _nodes(tree, path=()):
    """(path, value) of every node of a YAML tree."""
    yield path, tree
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _nodes(v, path + (k,))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from _nodes(v, path + (i,))


def _set(tree, path, value):
    if not path:
        return value
    node = tree
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    return tree


def mutate(tree, rng: random.Random):
    """One random mutation of a deep copy of ``tree``."""
    tree = copy.deepcopy(tree)
    nodes = list(_nodes(tree))
    path, value = rng.choice(nodes)
    op = rng.random()
    if op < 0.6:
        tree = _set(tree, path, copy.deepcopy(rng.choice(HOSTILE)))
    elif op < 0.7 and path:
        parent = tree
        for p in path[:-1]:
            parent = parent[p]
        del parent[path[-1]]
    elif op < 0.8 and isinstance(value, dict):
        value[rng.choice(["colour", "radius", "mesh", "typo", "texture", "k"])] = rng.choice(HOSTILE)
    elif op < 0.9 and isinstance(value, list) and value:
        value.append(copy.deepcopy(rng.choice(value)))
    else:
        _p2, other = rng.choice(nodes)
        tree = _set(tree, path, copy.deepcopy(other))
    return tree


# the scenes that load in about 10 ms: the CI fuzz mutates these (the long campaign: all)
QUICK = ("aliasing", "bump_vs_displacement", "cornell_box", "painter_vs_zbuffer",
         "point_cloud", "raster_vs_trace", "shading_modes", "textured_mesh", "csg",
         "robot_arm_ik", "bezier_curves", "spot")


def run(n: int, seed: int = 0, workdir: Path | None = None, mutations: int = 2,
        only=None) -> Counter:
    """Load ``n`` mutants of the scenes named in ``only`` (None: every scene); return
    counts of outcomes ("accepted", "rejected", and "crash: <type>" for anything that is
    not a CgrenderError)."""
    import tempfile

    from cgrender.errors import CgrenderError
    from cgrender.scene.loader import load_scene

    rng = random.Random(seed)
    sources = sorted(p for p in (ROOT / "scenes").glob("*.yaml")
                     if only is None or p.stem in only)
    trees = [(p.name, yaml.safe_load(p.read_text())) for p in sources]
    counts: Counter = Counter()
    crashes = []
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(workdir or tmp)
        (base / "scenes").mkdir(parents=True, exist_ok=True)
        if not (base / "assets").exists():
            (base / "assets").symlink_to(ROOT / "assets")
        target = base / "scenes" / "mutant.yaml"
        for i in range(n):
            name, tree = rng.choice(trees)
            m = tree
            for _ in range(rng.randint(1, mutations)):
                m = mutate(m, rng)
            try:
                text = yaml.dump(m, Dumper=_DUMPER, allow_unicode=True, width=1 << 20)
            except (yaml.YAMLError, RecursionError):
                counts["unrepresentable"] += 1
                continue
            target.write_text(text, encoding="utf-8")
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    load_scene(target)
                counts["accepted"] += 1
            except CgrenderError:
                counts["rejected"] += 1
            except Exception as err:  # noqa: BLE001 - the point is to catch everything
                counts[f"crash: {type(err).__name__}"] += 1
                if len(crashes) < 5:
                    crashes.append((i, name, f"{type(err).__name__}: {str(err)[:200]}"))
                    shutil.copy(target, base / f"crash_{i}.yaml") if workdir else None
    counts.crashes = crashes        # type: ignore[attr-defined]
    return counts


if __name__ == "__main__":   # pragma: no cover - a manual campaign
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 20000
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    t0 = time.perf_counter()
    c = run(n, seed, workdir=Path("fuzz_out"))
    print(f"{n} mutants (seed {seed}) in {time.perf_counter() - t0:.1f} s")
    for k, v in sorted(c.items()):
        print(f"  {k:<30} {v}")
    for crash in c.crashes:
        print("  crash", *crash)
