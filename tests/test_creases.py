"""Creases, corners, boundary modes, holes and non-manifold input (geometry/creases.py).

Rules worked out by hand, and a brute-force textbook implementation (plain Python, one
vertex at a time, written from DeRose, Kass and Truong 1998 and OpenSubdiv's documented
rules) checked against the vectorised schemes on random meshes with random tags.
"""
import math
import random

import numpy as np
import pytest

from cgrender.geometry import catmull_clark as cc
from cgrender.geometry import creases as C
from cgrender.geometry import loop

INF = 10.0

CUBE_V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
CUBE_Q = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6],
                   [0, 2, 6, 4], [1, 5, 7, 3]])
CUBE_EDGES = sorted({tuple(sorted((int(f[i]), int(f[(i + 1) % 4])))) for f in CUBE_Q for i in range(4)})
TET_V = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
TET_F = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])


def grid(n=3, z=None):
    """(n+1)^2 vertices at (i, j, z), n^2 quads counter-clockwise; vertex (i, j) = i + (n+1) j."""
    v = np.array([[i, j, 0.0] for j in range(n + 1) for i in range(n + 1)])
    if z is not None:
        v[:, 2] = z
    q = [[i + (n + 1) * j, i + 1 + (n + 1) * j, i + 1 + (n + 1) * (j + 1), i + (n + 1) * (j + 1)]
         for j in range(n) for i in range(n)]
    return v, np.array(q)


# ------------------------------------------------------------------ rules by hand


@pytest.mark.parametrize("scheme", ["catmull-clark", "loop"])
def test_all_sharp_edges_keep_the_corners_and_flat_faces(scheme):
    if scheme == "loop":
        v0, f0 = TET_V, TET_F
        edges = [(a, b) for a in range(4) for b in range(a + 1, 4)]
        v, f = loop.subdivide(v0, f0, 3, C.make_tags(creases=[(a, b, INF) for a, b in edges]))
        # every vertex stays on a face plane of the tetrahedron
        normals = np.cross(v0[f0[:, 1]] - v0[f0[:, 0]], v0[f0[:, 2]] - v0[f0[:, 0]])
        dist = np.abs(np.einsum("ij,kj->ik", v, normals) - np.einsum("ij,ij->i", v0[f0[:, 0]], normals))
        assert np.all(dist.min(axis=1) < 1e-12)
    else:
        v, q = cc.subdivide(CUBE_V, CUBE_Q, 3, C.make_tags(creases=[(a, b, INF) for a, b in CUBE_EDGES]))
        assert np.allclose(np.abs(v).max(axis=1), 1.0, atol=1e-12)   # on the cube's surface
        v0 = CUBE_V
    np.testing.assert_array_equal(v[:len(v0)], v0)                  # corners stay put
    # untagged, the corners move in
    smooth = (cc.subdivide(CUBE_V, CUBE_Q, 1)[0] if scheme != "loop"
              else loop.subdivide(TET_V, TET_F, 1)[0])
    assert np.all(np.linalg.norm(smooth[:len(v0)] - v0, axis=1) > 0.1)


@pytest.mark.parametrize("scheme", ["catmull-clark", "loop"])
def test_sharpness_one_is_sharp_for_one_step_then_smooth(scheme):
    V, F, sub = (CUBE_V, CUBE_Q, cc.subdivide) if scheme != "loop" else (TET_V, TET_F, loop.subdivide)
    edges = [(0, 1), (1, 3)] if scheme != "loop" else [(0, 1), (1, 2)]
    one = C.make_tags(creases=[(a, b, 1.0) for a, b in edges])
    inf = C.make_tags(creases=[(a, b, INF) for a, b in edges])
    v1, f1 = sub(V, F, 1, one)
    w1, g1 = sub(V, F, 1, inf)
    np.testing.assert_allclose(v1, w1, atol=1e-15)
    smooth1 = sub(V, F, 1)[0]
    assert np.abs(v1 - smooth1).max() > 0.05            # the crease did something
    # level 2 = the smooth rule applied to the sharp level-1 mesh
    v2, f2 = sub(V, F, 2, one)
    u2, h2 = sub(w1, g1, 1)
    np.testing.assert_array_equal(f2, h2)
    np.testing.assert_allclose(v2, u2, atol=1e-14)


def test_grid_corner_and_boundary_rules_by_hand():
    z = np.zeros(16)
    z[5] = 1.0                                    # vertex (1, 1) raised
    v, q = grid(3, z)
    x = lambda i, j: i + 4 * j                    # noqa: E731
    # edge-only: a boundary corner is a crease vertex, 3/4 v + 1/8 (b1 + b2)
    r, _ = cc.subdivide(v, q, 1)
    np.testing.assert_allclose(r[x(0, 0)], [1 / 8, 1 / 8, 0])
    # interior (1, 1): F = 1/4, R = 1/2, P = 1 -> (F + 2R + P) / 4 = 9/16
    np.testing.assert_allclose(r[x(1, 1)], [1, 1, 9 / 16])
    # edge-and-corner: the corner stays; other boundary vertices are unchanged
    s, _ = cc.subdivide(v, q, 1, C.make_tags(boundary="edge-and-corner"))
    np.testing.assert_allclose(s[x(0, 0)], [0, 0, 0])
    np.testing.assert_allclose(s[x(1, 0)], r[x(1, 0)])
    # a corner sharpness of 1/2: halfway between corner and crease rules, (1/16, 1/16)
    h, _ = cc.subdivide(v, q, 1, C.make_tags(corners=[(x(0, 0), 0.5)]))
    np.testing.assert_allclose(h[x(0, 0)], [1 / 16, 1 / 16, 0])
    # an infinitely sharp interior edge at boundary vertex (1, 0): 3 sharp edges, a corner
    c, _ = cc.subdivide(v, q, 1, C.make_tags(creases=[(x(1, 0), x(1, 1), INF)]))
    np.testing.assert_allclose(c[x(1, 0)], v[x(1, 0)])
    # a semi-sharp edge (1,1)-(2,1) of sharpness 1/2: edge point z = 1/2 * 1/2 + 1/2 * 3/8
    t, _ = cc.subdivide(v, q, 1, C.make_tags(creases=[(x(1, 1), x(2, 1), 0.5)]))
    from cgrender.geometry import halfedge as H
    top = H.build(q, 16)
    e = int(C.find_edges(top, [[x(1, 1), x(2, 1)]])[0])
    np.testing.assert_allclose(t[16 + e], [1.5, 1, 7 / 16])
    np.testing.assert_allclose(t[x(1, 1)], r[x(1, 1)])     # one sharp edge: a dart, smooth
    # none: every face at a boundary vertex is a hole; only the centre face's children stay
    n, nq, holes = cc.subdivide(v, q, 1, C.make_tags(boundary="none"), with_holes=True)
    np.testing.assert_array_equal(n, r)                    # positions as edge-only
    assert holes.sum() == 32 and not holes[16:20].any()
    # ... unless the user made those boundary edges infinitely sharp
    bedges = [(x(i, 0), x(i + 1, 0), INF) for i in range(3)]
    _, _, holes2 = cc.subdivide(v, q, 1, C.make_tags(creases=bedges, boundary="none"),
                                with_holes=True)
    assert holes2.sum() < 32


def test_chaikin_sharpness_decay_by_hand():
    # a chain of two semi-sharp edges, s = 2 and s = 1, meeting at vertex 1 of a grid
    v, q = grid(3)
    tags = C.make_tags(creases=[(4, 5, 2.0), (5, 6, 1.0)], crease_method="chaikin")
    from cgrender.geometry import halfedge as H
    top = H.build(q, 16)
    st = C.initial_state(top, tags)
    ca, cb = C.child_edge_sharpness(top, st.edge, True)
    e45, e56 = (int(i) for i in C.find_edges(top, [[4, 5], [5, 6]]))
    # at the shared vertex 5: 3/4 s + 1/4 (other) - 1; at the far ends: s - 1
    assert cb[e45] == pytest.approx(0.75 * 2 + 0.25 * 1 - 1)
    assert ca[e56] == pytest.approx(max(0.75 * 1 + 0.25 * 2 - 1, 0))
    assert ca[e45] == pytest.approx(1.0) and cb[e56] == 0.0
    ua, ub = C.child_edge_sharpness(top, st.edge, False)
    assert ub[e45] == 1.0 and ua[e56] == 0.0
    # boundary edges stay infinite either way
    assert np.all(ca[top.edge_face_count == 1] == INF)
    # and the surfaces differ: at level 2 the s = 1 edge is still sharp near vertex 5
    v[:, 2] = np.arange(16) % 3
    a = cc.subdivide(v, q, 2, tags)[0]
    b = cc.subdivide(v, q, 2, tags._replace(crease_method="uniform"))[0]
    assert np.abs(a - b).max() > 1e-3


def test_holes_do_not_change_positions():
    tags = C.make_tags(holes=[0, 3])
    v, q, holes = cc.subdivide(CUBE_V, CUBE_Q, 2, tags, with_holes=True)
    u, p = cc.subdivide(CUBE_V, CUBE_Q, 2)
    np.testing.assert_array_equal(v, u)
    np.testing.assert_array_equal(q, p)
    assert holes.sum() == 2 * 16 and holes[:16].all() and holes[3 * 16:4 * 16].all()
    lv, lf, lh = loop.subdivide(TET_V, TET_F, 2, C.make_tags(holes=[1]), with_holes=True)
    assert lh.sum() == 16 and lh[16:32].all()


def test_non_manifold_fin_and_bowtie_are_made_sharp():
    # three quads on the edge (0, 1): a fin
    v = np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0], [1, 0, 1], [-1, 0, 0], [-1, 0, 1],
                  [0, 1, 0], [0, 1, 1]], float)
    q = [[0, 1, 3, 2], [1, 0, 4, 5], [0, 1, 7, 6]]
    r, rq = cc.subdivide(v, q, 2)
    np.testing.assert_array_equal(r[:2], v[:2])           # non-manifold vertices stay
    on_edge = np.flatnonzero((np.abs(r[:, 0]) < 1e-12) & (np.abs(r[:, 1]) < 1e-12))
    assert len(on_edge) == 5                               # 0, 1 and 3 points between: straight
    # two pyramids touching at the apex: a non-manifold vertex is a corner
    pv = np.array([[0, 0, 0], [1, -1, 1], [1, 1, 1], [-1, 1, 1], [-1, -1, 1],
                   [1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, -1, -1]], float)
    pf = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1], [0, 6, 5], [0, 7, 6], [0, 8, 7], [0, 5, 8]]
    lv, _ = loop.subdivide(pv, pf, 2)
    np.testing.assert_array_equal(lv[0], [0, 0, 0])


# ------------------------------------------------------------------ brute force


def _dec(s):
    return INF if s >= INF else max(s - 1.0, 0.0)


class Brute:
    """Textbook subdivision one vertex at a time, tags included (plain Python)."""

    def __init__(self, scheme, verts, faces, tags):
        self.scheme = scheme
        self.v = [np.array(p, float) for p in verts]
        self.f = [list(map(int, f)) for f in faces]
        self.chaikin = tags.crease_method == "chaikin"
        self.smooth_tri = tags.smooth_triangles and scheme == "cc"
        self._topology()
        es = {e: 0.0 for e in self.edges}
        for (a, b), s in zip(tags.creases.tolist(), tags.crease_sharpness.tolist()):
            es[(min(a, b), max(a, b))] = max(s, 0.0)
        vs = [0.0] * len(self.v)
        for c, s in zip(tags.corners.tolist(), tags.corner_sharpness.tolist()):
            vs[c] = max(s, 0.0)
        self.holes = [False] * len(self.f)
        for h in tags.holes.tolist():
            self.holes[h] = True
        nm_vertex = [self._fans(i) > 1 or any(len(self.edges[e]) > 2 for e in self.vedges[i])
                     for i in range(len(self.v))]
        if tags.boundary == "none":
            for i in range(len(self.v)):
                interior = len(self.vedges[i]) == len(self.vfaces[i]) and not nm_vertex[i]
                if not interior and any(len(self.edges[e]) == 1 and es[e] < INF
                                        for e in self.vedges[i]):
                    for f in self.vfaces[i]:
                        self.holes[f] = True
        for e, fs in self.edges.items():
            if len(fs) != 2:
                es[e] = INF
        for i in range(len(self.v)):
            ne, nf = len(self.vedges[i]), len(self.vfaces[i])
            if tags.boundary == "edge-and-corner" and nf == 1 and ne == 2:
                vs[i] = INF
            nm = sum(len(self.edges[e]) > 2 for e in self.vedges[i])
            nb = sum(len(self.edges[e]) == 1 for e in self.vedges[i])
            if nm_vertex[i] and not (nm == 2 and nb == 0 and nf > ne):
                vs[i] = INF
        self.es, self.vs = es, vs

    def _topology(self):
        self.edges = {}
        self.vedges = [[] for _ in self.v]
        self.vfaces = [[] for _ in self.v]
        for fi, f in enumerate(self.f):
            for k in range(len(f)):
                e = (min(f[k], f[(k + 1) % len(f)]), max(f[k], f[(k + 1) % len(f)]))
                self.edges.setdefault(e, []).append(fi)
                self.vfaces[f[k]].append(fi)
        self.edges = dict(sorted(self.edges.items()))
        for e in self.edges:
            self.vedges[e[0]].append(e)
            self.vedges[e[1]].append(e)

    def _fans(self, i):
        faces = list(self.vfaces[i])
        if not faces:
            return 0
        seen, fans = set(), 0
        for start in faces:
            if start in seen:
                continue
            fans += 1
            stack = [start]
            while stack:
                f = stack.pop()
                if f in seen:
                    continue
                seen.add(f)
                for e in self.vedges[i]:
                    if f in self.edges[e] and len(self.edges[e]) == 2:
                        stack += [g for g in self.edges[e] if g != f]
        return fans

    def child_sharpness(self, e, at):
        s = self.es[e]
        if not self.chaikin:
            return _dec(s)
        if s <= 0:
            return 0.0
        if s >= INF:
            return INF
        if len(self.vedges[at]) < 2:
            return _dec(s)
        semi = [self.es[d] for d in self.vedges[at] if 0 < self.es[d] < INF]
        if len(semi) > 1:
            s = 0.75 * s + 0.25 * (sum(semi) - s) / (len(semi) - 1)
        return max(s - 1.0, 0.0)

    def rule(self, vsharp, sharp_edges):
        if vsharp > 0 or len(sharp_edges) > 2:
            return "corner"
        return "crease" if len(sharp_edges) == 2 else "smooth"

    def step(self):
        v, nv = self.v, len(self.v)
        cc_ = self.scheme == "cc"
        fp = [sum(v[i] for i in f) / len(f) for f in self.f]
        edge_list = list(self.edges)
        eindex = {e: k for k, e in enumerate(edge_list)}
        ep = []
        for e in edge_list:
            a, b = e
            fs, s = self.edges[e], self.es[e]
            mid = (v[a] + v[b]) / 2
            if cc_:
                smooth = (v[a] + v[b]) / 4 + sum(fp[f] for f in fs) / (2 * len(fs))
                if self.smooth_tri and len(fs) == 2 and any(len(self.f[f]) == 3 for f in fs):
                    wf = sum(0.47 if len(self.f[f]) == 3 else 0.25 for f in fs) / 2
                    smooth = (1 - 2 * wf) / 2 * (v[a] + v[b]) + wf * (fp[fs[0]] + fp[fs[1]])
            elif len(fs) == 2:
                opp = [next(i for i in self.f[f] if i not in e) for f in fs]
                smooth = 3 / 8 * (v[a] + v[b]) + 1 / 8 * (v[opp[0]] + v[opp[1]])
            else:
                smooth = mid
            ca, cb = self.child_sharpness(e, a), self.child_sharpness(e, b)
            if s <= 0:
                p = smooth
            elif s >= 1 or (self.chaikin and ca > 0 and cb > 0):
                p = mid
            else:
                p = s * mid + (1 - s) * smooth
            ep.append(p)
        vp = []
        for i in range(nv):
            E = self.vedges[i]
            if not E:
                vp.append(v[i].copy())
                continue
            others = [e[1] if e[0] == i else e[0] for e in E]
            n = len(E)
            if cc_:
                F = sum(fp[f] for f in self.vfaces[i]) / len(self.vfaces[i])
                R = sum((v[i] + v[o]) / 2 for o in others) / n
                smooth = (F + 2 * R + (n - 3) * v[i]) / n
            else:
                beta = (5 / 8 - (3 / 8 + math.cos(2 * math.pi / n) / 4) ** 2) / n
                smooth = (1 - n * beta) * v[i] + beta * sum(v[o] for o in others)
            psharp = [k for k, e in enumerate(E) if self.es[e] > 0]
            csharp = [k for k, e in enumerate(E) if self.child_sharpness(e, i) > 0]
            cvs = _dec(self.vs[i])
            prule, crule = self.rule(self.vs[i], psharp), self.rule(cvs, csharp)

            def mask(r, sharp):  # noqa: B023  (called inside this iteration only)
                if r == "smooth":
                    return smooth
                if r == "crease":
                    return 0.75 * v[i] + 0.125 * (v[others[sharp[0]]] + v[others[sharp[1]]])
                return v[i].copy()

            if prule == "smooth":
                vp.append(smooth)
            elif prule == crule:
                vp.append(mask(prule, psharp))
            else:
                tr = []
                if self.vs[i] > 0 and cvs <= 0:
                    tr.append(self.vs[i])
                for e in E:
                    s = self.es[e]
                    if self.chaikin:
                        if s > 0 and self.child_sharpness(e, i) <= 0:
                            tr.append(s)
                    elif 0 < s <= 1:
                        tr.append(s)
                w = min(sum(tr) / len(tr), 1.0) if tr else 0.0
                vp.append(w * mask(prule, psharp) + (1 - w) * mask(crule, csharp))
        # children, numbered like the vectorised schemes
        nf, ne = len(self.f), len(edge_list)
        child_faces, child_holes = [], []
        for fi, f in enumerate(self.f):
            k = len(f)
            eid = [nv + eindex[(min(f[j], f[(j + 1) % k]), max(f[j], f[(j + 1) % k]))]
                   for j in range(k)]
            if cc_:
                for j in range(k):
                    child_faces.append([f[j], eid[j], nv + ne + fi, eid[j - 1]])
                    child_holes.append(self.holes[fi])
            else:
                ab, bc, ca = eid
                child_faces += [[f[0], ab, ca], [ab, f[1], bc], [ca, bc, f[2]], [ab, bc, ca]]
                child_holes += [self.holes[fi]] * 4
        new_es = {}
        for e in edge_list:
            for end in e:
                new_es[(end, nv + eindex[e])] = self.child_sharpness(e, end)
        new_vs = [_dec(s) for s in self.vs] + [0.0] * (ne + (nf if cc_ else 0))
        self.v = vp + ep + (fp if cc_ else [])
        self.f = child_faces
        self.holes = child_holes
        self._topology()
        self.es = {e: new_es.get(e, 0.0) for e in self.edges}
        self.vs = new_vs

    def run(self, levels):
        for _ in range(levels):
            self.step()
        return np.array(self.v), np.array(self.f), np.array(self.holes)


def _random_mesh(rng, scheme):
    n = rng.randint(2, 4)
    verts = [[i + rng.uniform(-.2, .2), j + rng.uniform(-.2, .2), rng.uniform(-.5, .5)]
             for j in range(n + 1) for i in range(n + 1)]
    faces = []
    for j in range(n):
        for i in range(n):
            a, b = i + (n + 1) * j, i + 1 + (n + 1) * j
            c, d = b + n + 1, a + n + 1
            if scheme == "loop" or rng.random() < 0.3:
                faces += [[a, b, c], [a, c, d]]
            else:
                faces.append([a, b, c, d])
    if rng.random() < 0.5 and len(faces) > 3:         # knock out a face: more boundary
        faces.pop(rng.randrange(len(faces)))
    if rng.random() < 0.3:                             # a fin on the first edge: non-manifold
        a, b = faces[0][0], faces[0][1]
        verts.append([0.3, 0.3, 2.0])
        faces.append([b, a, len(verts) - 1])
    return np.array(verts), faces


def _random_tags(rng, verts, faces):
    edges = sorted({tuple(sorted((f[k], f[(k + 1) % len(f)]))) for f in faces for k in range(len(f))})
    used = sorted({i for f in faces for i in f})
    sharp = [0.0, 0.4, 1.0, 1.5, 2.7, INF]
    cr = [(a, b, rng.choice(sharp)) for a, b in rng.sample(edges, rng.randint(0, len(edges) // 2))]
    co = [(i, rng.choice(sharp)) for i in rng.sample(used, rng.randint(0, 2))]
    holes = rng.sample(range(len(faces)), rng.randint(0, 1))
    return C.make_tags(creases=cr, corners=co, holes=holes,
                       boundary=rng.choice(C.BOUNDARY_MODES),
                       crease_method=rng.choice(C.CREASE_METHODS),
                       smooth_triangles=rng.random() < 0.5)


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("scheme", ["cc", "loop"])
def test_vectorised_matches_brute_force_on_random_tagged_meshes(scheme, seed):
    rng = random.Random(1000 * seed + (scheme == "loop"))
    verts, faces = _random_mesh(rng, scheme)
    tags = _random_tags(rng, verts, faces)
    levels = 2
    bv, bf, bh = Brute(scheme, verts, faces, tags).run(levels)
    if scheme == "cc":
        v, f, h = cc.subdivide(verts, faces, levels, tags, with_holes=True)
    else:
        v, f, h = loop.subdivide(verts, np.array(faces), levels, tags, with_holes=True)
    np.testing.assert_array_equal(f, bf)
    np.testing.assert_array_equal(h, bh)
    np.testing.assert_allclose(v, bv, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("scheme", ["cc", "loop"])
def test_vectorised_matches_brute_force_with_chaikin_creases(scheme, seed):
    rng = random.Random(77 + seed)
    verts, faces = _random_mesh(rng, scheme)
    t = _random_tags(rng, verts, faces)
    # many semi-sharp edges meeting at vertices: Chaikin's averaging matters
    edges = sorted({tuple(sorted((f[k], f[(k + 1) % len(f)]))) for f in faces for k in range(len(f))})
    cr = [(a, b, rng.choice([0.5, 1.2, 2.0, 3.5])) for a, b in edges if rng.random() < 0.7]
    tags = C.make_tags(creases=cr, corners=[(int(c), float(s)) for c, s in zip(t.corners, t.corner_sharpness)],
                       boundary=t.boundary, crease_method="chaikin", smooth_triangles=True)
    bv, bf, bh = Brute(scheme, verts, faces, tags).run(3)
    sub = cc.subdivide if scheme == "cc" else loop.subdivide
    v, f, h = sub(verts, faces if scheme == "cc" else np.array(faces), 3, tags, with_holes=True)
    np.testing.assert_array_equal(f, bf)
    np.testing.assert_allclose(v, bv, atol=1e-12)


def test_brute_force_sees_the_tags():
    # guard against a brute force that ignores tags: tagged and untagged differ
    rng = random.Random(7)
    verts, faces = _random_mesh(rng, "cc")
    tags = C.make_tags(creases=[(faces[0][1], faces[0][2], 2.5)], boundary="edge-and-corner")
    a = Brute("cc", verts, faces, tags).run(1)[0]
    b = Brute("cc", verts, faces, C.Tags()).run(1)[0]
    assert np.abs(a - b).max() > 1e-3
