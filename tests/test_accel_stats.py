"""Acceleration-structure statistics (cgrender.accel.stats) and `cgrender info --accel`.

Checked: leaf sizes against the triangles they must cover, counts against the array
shapes, depths against what the builders report, the SAH cost and leaf depths against an
independent recursive walk in plain Python, SAH costs derived by hand for one and two
triangles, memory against the arrays' nbytes, and the CLI block and its errors.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cgrender import api
from cgrender.accel import build_accel
from cgrender.accel.bvh import BVH_TRAVERSAL_COST, WIDE, build_bvh, collapse_wide, leaf_range
from cgrender.accel.kdtree import KD_ISECT_COST, KD_TRAVERSAL_COST, build_kdtree
from cgrender.accel.stats import accel_stats
from cgrender.cli import main
from cgrender.errors import CgrenderError
from cgrender.geometry.primitives import icosphere

ROOT = Path(__file__).resolve().parent.parent
WHITTED = ROOT / "scenes" / "whitted.yaml"


def ico(k=3):
    m = icosphere(k)
    return m.positions.astype(np.float32), m.faces.astype(np.int32)


def soup(n=600, seed=0):
    """n small random triangles, half of them in a tight cluster (median splits waste
    area on such input; the SAH does not)."""
    rng = np.random.default_rng(seed)
    c = rng.uniform(-1, 1, (n, 1, 3))
    c[: n // 2] = c[: n // 2] * 0.05 + 0.7
    e = rng.normal(size=(n, 3, 3)) * 0.03
    return (c + e).reshape(-1, 3).astype(np.float32), np.arange(3 * n, dtype=np.int32).reshape(n, 3)


def stats(pos, idx, kind):
    return accel_stats(build_accel(pos, idx, kind), 0.0, kind, triangles=idx.shape[0])


def _area(lo, hi):
    e = np.asarray(hi, np.float64) - np.asarray(lo, np.float64)
    return 2.0 * (e[0] * e[1] + e[1] * e[2] + e[2] * e[0])


def walk_bvh(accel):
    """Recursive reference walk of the wide tree -> (SAH with C = 1, node depths, leaf
    depths, leaf (offset, count) list).  Lanes are told used by a finite lo x, not by
    their code, so it does not share the kernel's test."""
    w, wi = accel.bvh_wide, accel.bvh_wide_i
    out = {"nodes": 0.0, "leaves": 0.0, "node_depth": [], "leaf_depth": [], "ranges": []}

    def lane(k, c):
        return ([float(w[k, a * WIDE + c]) for a in range(3)],
                [float(w[k, (3 + a) * WIDE + c]) for a in range(3)])

    def visit(k, d):
        used = [c for c in range(WIDE) if np.isfinite(w[k, c])]
        boxes = [lane(k, c) for c in used]
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        out["nodes"] += _area(lo, hi)
        out["node_depth"].append(d)
        for c, (blo, bhi) in zip(used, boxes):
            code = int(wi[k, 6 * WIDE + c])
            if code > 0:
                visit(code, d + 1)
            else:
                off, cnt = leaf_range.py_func(code)
                assert cnt == leaf_range.py_func(wi[k, 7 * WIDE + c])[1]   # block code agrees
                out["leaves"] += cnt * _area(blo, bhi)
                out["leaf_depth"].append(d + 1)
                out["ranges"].append((off, cnt))
        return lo, hi

    lo, hi = visit(0, 0)
    out["sah"] = (BVH_TRAVERSAL_COST * out["nodes"] + out["leaves"]) / _area(lo, hi)
    return out


def walk_kd(accel):
    """Recursive reference walk of the KD-tree -> (SAH with the KD costs, leaf depths)."""
    node, split = accel.kd_node, accel.kd_split
    acc = {"interior": 0.0, "leaves": 0.0, "leaf_depth": []}

    def visit(k, lo, hi, d):
        a = _area(lo, hi)
        if node[k, 1] >= 0:
            acc["leaves"] += node[k, 1] * a
            acc["leaf_depth"].append(d)
            return
        acc["interior"] += a
        axis = -1 - node[k, 1]
        s = float(split[k])
        hi_l = list(hi)
        hi_l[axis] = s
        lo_r = list(lo)
        lo_r[axis] = s
        visit(k + 1, lo, hi_l, d + 1)
        visit(int(node[k, 0]), lo_r, hi, d + 1)

    lo, hi = list(accel.kd_bounds[0]), list(accel.kd_bounds[1])
    visit(0, lo, hi, 0)
    acc["sah"] = ((KD_TRAVERSAL_COST * acc["interior"] + KD_ISECT_COST * acc["leaves"])
                  / _area(lo, hi))
    return acc


# --------------------------------------------------------------------------- BVH

@pytest.mark.parametrize("kind", ["bvh", "bvh-median"])
@pytest.mark.parametrize("mesh", ["ico", "soup"])
def test_bvh_leaves_cover_every_triangle_once(kind, mesh):
    pos, idx = ico(3) if mesh == "ico" else soup()
    accel = build_accel(pos, idx, kind)
    s = accel_stats(accel, 0.0, kind, triangles=idx.shape[0])
    h = np.array(s["leaf_histogram"])
    m = idx.shape[0]
    assert h[0] == 0 and s["leaves"] == h.sum()
    assert (np.arange(h.size) * h).sum() == m == s["references"]
    # the decoded leaf ranges tile 0..m exactly, and bvh_prims is a permutation
    ref = walk_bvh(accel)
    ranges = sorted(ref["ranges"])
    assert len(ranges) == s["leaves"]
    assert ranges[0][0] == 0 and all(a + n == b for (a, n), (b, _) in zip(ranges, ranges[1:]))
    assert ranges[-1][0] + ranges[-1][1] == m
    assert np.array_equal(np.sort(accel.bvh_prims), np.arange(m))
    assert np.array_equal(np.bincount([n for _, n in ranges], minlength=h.size), h)


@pytest.mark.parametrize("kind", ["bvh", "bvh-median"])
def test_bvh_counts_depth_and_sah_match_a_reference_walk(kind):
    pos, idx = soup(400, seed=3)
    accel = build_accel(pos, idx, kind)
    s = accel_stats(accel, 0.25, kind)
    assert s["kind"] == kind and s["build_seconds"] == 0.25 and s["triangles"] == 400
    assert s["nodes"] == accel.bvh_wide.shape[0] == accel.bvh_wide_i.shape[0]
    ref = walk_bvh(accel)
    assert len(ref["node_depth"]) == s["nodes"]               # every node reachable once
    assert s["depth"] == max(ref["node_depth"])
    assert s["leaf_depth_min"] == min(ref["leaf_depth"])
    assert s["leaf_depth_max"] == max(ref["leaf_depth"])
    assert s["leaf_depth_mean"] == pytest.approx(np.mean(ref["leaf_depth"]))
    assert s["lanes_per_node"] == pytest.approx((s["nodes"] - 1 + s["leaves"]) / s["nodes"])
    assert s["sah_cost"] == pytest.approx(ref["sah"], rel=1e-12)
    # the depth collapse_wide reports while building
    nodes, nodes_i, *_ = build_bvh(pos, idx, "sah" if kind == "bvh" else "median")
    assert collapse_wide(nodes, nodes_i)[2] == s["depth"]


def test_sah_bvh_beats_median_split():
    pos, idx = soup(1500, seed=7)
    sah = stats(pos, idx, "bvh")["sah_cost"]
    median = stats(pos, idx, "bvh-median")["sah_cost"]
    assert sah < 0.9 * median


def test_sah_cost_by_hand():
    """One triangle: the root's only lane is the leaf, with the root's own box, so
    SAH = C_trav A/A + C_isect 1 A/A = C_trav + 1; the KD root is a leaf: C_isect = 4.

    Two unit right triangles at x = 0..1 and x = 10..11 (in z = 0): the root box is
    11 x 1 x 0 (A = 22), each leaf box 1 x 1 x 0 (A = 2).  The SAH BVH splits when
    C_trav + (2 + 2) / 22 < 2, giving C_trav + 2 (1 x 2) / 22 = C_trav + 2/11; otherwise
    (C_trav = 3, the default) it keeps both in one leaf, as the median BVH always does
    (N <= max_leaf): C_trav + 2.  The KD-tree cuts at x = 1 (or 10): cells of area 2 and
    20 with one triangle each, 1 + 4 (2 + 20) / 22 = 5.  Boxes are padded by 1e-6 of
    their extent, hence the tolerances.
    """
    c = BVH_TRAVERSAL_COST
    one = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    tri = np.array([[0, 1, 2]], np.int32)
    assert stats(one, tri, "bvh")["sah_cost"] == c + 1
    assert stats(one, tri, "bvh-median")["sah_cost"] == c + 1
    assert stats(one, tri, "kdtree")["sah_cost"] == KD_ISECT_COST
    two = np.concatenate([one, one + np.float32([10, 0, 0])])
    tris = np.arange(6, dtype=np.int32).reshape(2, 3)
    s = stats(two, tris, "bvh")
    if c + 2 / 11 < 2:
        assert (s["nodes"], s["leaves"], s["leaf_histogram"]) == (1, 2, [0, 2])
        assert s["sah_cost"] == pytest.approx(c + 2 / 11, rel=1e-5)
    else:
        assert (s["nodes"], s["leaves"], s["leaf_histogram"]) == (1, 1, [0, 0, 1])
        assert s["sah_cost"] == pytest.approx(c + 2, rel=1e-5)
    assert stats(two, tris, "bvh-median")["sah_cost"] == pytest.approx(c + 2, rel=1e-5)
    k = stats(two, tris, "kdtree")
    assert (k["nodes"], k["interior"], k["leaves"], k["depth"]) == (3, 1, 2, 1)
    assert k["sah_cost"] == pytest.approx(5.0, rel=1e-4)


# --------------------------------------------------------------------------- KD-tree

@pytest.mark.parametrize("mesh", ["ico", "soup"])
def test_kdtree_counts_references_and_sah(mesh):
    pos, idx = ico(3) if mesh == "ico" else soup(500, seed=2)
    accel = build_accel(pos, idx, "kdtree")
    s = accel_stats(accel, 0.0, "kdtree", triangles=idx.shape[0])
    m = idx.shape[0]
    assert s["nodes"] == accel.kd_node.shape[0] == accel.kd_split.shape[0]
    assert s["interior"] + s["leaves"] == s["nodes"] and s["leaves"] == s["interior"] + 1
    h = np.array(s["leaf_histogram"])
    assert h.sum() == s["leaves"] and h[0] == s["empty_leaves"]
    assert (np.arange(h.size) * h).sum() == s["references"] == accel.kd_prims.shape[0]
    assert s["references"] >= m and s["references_per_triangle"] == s["references"] / m
    assert np.array_equal(np.unique(accel.kd_prims), np.arange(m))   # nobody is lost
    assert s["depth"] == build_kdtree(pos, idx)[4]
    ref = walk_kd(accel)
    assert s["sah_cost"] == pytest.approx(ref["sah"], rel=1e-12)
    assert (s["leaf_depth_min"], s["leaf_depth_max"]) == (min(ref["leaf_depth"]),
                                                          max(ref["leaf_depth"]))
    assert s["leaf_depth_mean"] == pytest.approx(np.mean(ref["leaf_depth"]))
    assert (s["c_trav"], s["c_isect"]) == (KD_TRAVERSAL_COST, KD_ISECT_COST)
    # inferred triangle count: every triangle is referenced
    assert accel_stats(accel, 0.0)["triangles"] == m


# --------------------------------------------------------------------------- memory, none

def test_memory_is_the_arrays_nbytes():
    pos, idx = ico(2)
    m = idx.shape[0]
    b = build_accel(pos, idx, "bvh")
    s = accel_stats(b, 0.0, "bvh")
    assert s["memory_arrays"] == {"bvh_wide": b.bvh_wide.nbytes, "bvh_tris": b.bvh_tris.nbytes,
                                  "bvh_prims": b.bvh_prims.nbytes}
    # 256-byte wide records, 160-byte rows of 4 leaf slots (each leaf from a new row), one
    # int32 per leaf slot
    rows = sum((c + 3) // 4 * n for c, n in enumerate(s["leaf_histogram"]))
    assert s["memory_bytes"] == 256 * s["nodes"] + 160 * rows + 4 * m
    k = build_accel(pos, idx, "kdtree")
    s = accel_stats(k, 0.0, "kdtree")
    assert s["memory_bytes"] == sum(a.nbytes for a in (k.kd_bounds, k.kd_split, k.kd_node,
                                                       k.kd_prims))
    assert s["memory_bytes"] == 12 * s["nodes"] + 4 * s["references"] + 48
    n = accel_stats(build_accel(pos, idx, "none"), 0.0, "none", triangles=m)
    assert (n["triangles"], n["memory_bytes"], n["memory_arrays"]) == (m, 0, {})


def test_empty_mesh_and_mismatched_kind():
    pos = np.zeros((0, 3), np.float32)
    idx = np.zeros((0, 3), np.int32)
    s = stats(pos, idx, "bvh")
    assert (s["nodes"], s["leaves"], s["sah_cost"], s["memory_bytes"]) == (0, 0, 0.0, 0)
    s = stats(pos, idx, "kdtree")
    assert (s["nodes"], s["references"], s["sah_cost"]) == (0, 0, 0.0)
    with pytest.raises(ValueError, match="does not match"):
        accel_stats(build_accel(*ico(1), "kdtree"), 0.0, "bvh")


# --------------------------------------------------------------------------- api and CLI

def test_accel_info_api():
    sc = api.load_scene(WHITTED)
    a = api.accel_info(sc, "bvh")
    assert a["kind"] == "bvh" and a["triangles"] == 4608      # the floor; spheres are analytic
    assert a["build_seconds"] > 0 and math.isfinite(a["sah_cost"])
    assert api.accel_info(api.load_scene(WHITTED, accel="kdtree"))["kind"] == "kdtree"
    with pytest.raises(CgrenderError, match="bvh, bvh-median, kdtree, none"):
        api.accel_info(sc, "octree")


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_cli_info_accel_bvh():
    r = run("info", WHITTED, "--accel", "bvh")
    assert r.exit_code == 0, r.output
    assert "triangles  9024" in r.output                      # the usual lines are still there
    assert re.search(r"^accel      bvh  built in \d+\.\d{3} s  over 4608 triangles$",
                     r.output, re.M)
    nodes = re.search(r"^  nodes    (\d+) \(8-wide, [\d.]+ lanes used per node\), "
                      r"(\d+) leaves, depth (\d+) \(leaves at depth (\d+)\.\.(\d+), mean [\d.]+\)$",
                      r.output, re.M)
    assert nodes, r.output
    leaves = re.search(r"^  leaves   (.*)$", r.output, re.M).group(1)
    hist = [tuple(map(int, b.split(": "))) for b in leaves.split("  ")]
    assert sum(n * c for n, c in hist) == 4608 and sum(c for _, c in hist) == int(nodes.group(2))
    assert re.search(r"^  SAH cost [\d.]+ \(C_trav 3, C_isect 1\)$", r.output, re.M)
    assert re.search(r"^  memory   [\d.]+ KiB \(wide nodes [\d.]+ KiB, leaf triangles [\d.]+ KiB, "
                     r"prims [\d.]+ KiB\)$", r.output, re.M)


def test_cli_info_accel_kdtree_and_none():
    r = run("info", WHITTED, "--accel", "kdtree")
    assert r.exit_code == 0, r.output
    assert re.search(r"^accel      kdtree  built in", r.output, re.M)
    assert re.search(r"^  nodes    \d+ \(\d+ interior, \d+ leaves, \d+ empty\), depth \d+",
                     r.output, re.M)
    refs = re.search(r"^  refs     (\d+) \(([\d.]+) per triangle\)$", r.output, re.M)
    assert refs and int(refs.group(1)) >= 4608 and float(refs.group(2)) >= 1.0
    assert "(C_trav 1, C_isect 4)" in r.output and "bounds 48 B" in r.output
    r = run("info", WHITTED, "--accel", "none")
    assert r.exit_code == 0 and "accel      none" in r.output and "brute force" in r.output
    assert "accel " not in run("info", WHITTED).output        # no block without --accel


def test_cli_info_unknown_accel_is_a_user_error():
    r = run("info", WHITTED, "--accel", "nope")
    assert r.exit_code == 2
    assert "--accel: expected one of bvh, bvh-median, kdtree, none, got 'nope'" in r.output
    assert "scene " not in r.output                           # fails before printing anything
