"""Re-make the light visual meshes of the iiwa used by the book's animations.

    python data/robots/decimate_meshes.py [--keep 0.3]

reads ``kuka_iiwa/meshes/link_{0..7}.obj`` (the originals, unchanged) and
writes ``kuka_iiwa/meshes_light/link_{0..7}.obj``: the same surfaces with
about ``keep`` of their triangles, simplified by quadric edge collapse
(Garland & Heckbert 1997: each vertex carries the sum of the squared-distance
quadrics of the planes of its faces; the edge whose merged vertex moves the
surface least is collapsed first; a collapse that would flip a face or make
an edge non-manifold is refused). Coordinates are rounded to 0.1 mm and the
vertex normals recomputed, split where faces meet at more than 40 degrees so
the flat end caps of the links stay flat. Needs only numpy; no network.

Run from anywhere; the output is the same for the same input (no randomness).
"""
from __future__ import annotations

import argparse
import heapq
import os
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "kuka_iiwa" / "meshes"
TARGET = HERE / "kuka_iiwa" / "meshes_light"
CREASE_DEG = 40.0


def read_obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and triangles (m, 3) of an OBJ file; equal positions are merged."""
    verts, faces = [], []
    for line in path.read_text(encoding="utf-8").splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            verts.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            idx = [int(p.split("/")[0]) - 1 for p in parts[1:]]
            faces.extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
    V = np.asarray(verts, dtype=float)
    F = np.asarray(faces, dtype=np.int64)
    if V.ndim != 2 or V.shape[1] != 3 or F.size == 0 or F.min() < 0 or F.max() >= len(V):
        raise ValueError(f"{path}: not a triangle mesh this script can read")
    _, first, inverse = np.unique(np.round(V, 9), axis=0, return_index=True, return_inverse=True)
    F = first[inverse.reshape(-1)][F]
    return V, F[(F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])]


def _plane_quadric(p: np.ndarray, n: np.ndarray, weight: float) -> np.ndarray:
    d = -float(n @ p)
    h = np.append(n, d)
    return weight * np.outer(h, h)


def _quadrics(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area-weighted face quadrics summed per vertex, plus boundary-keeping planes."""
    Q = np.zeros((len(V), 4, 4))
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    normal = cross / np.maximum(2 * area, 1e-300)[:, None]
    for f, (i, j, k) in enumerate(F):
        q = _plane_quadric(a[f], normal[f], area[f])
        Q[i] += q
        Q[j] += q
        Q[k] += q
    edges = np.sort(np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    face_of_edge = np.tile(np.arange(len(F)), 3)
    uniq, first, counts = np.unique(edges, axis=0, return_index=True, return_counts=True)
    for e, f in zip(uniq[counts == 1], face_of_edge[first[counts == 1]]):
        # open edges: a heavy plane through them, across their face
        direction = V[e[1]] - V[e[0]]
        n = np.cross(direction, normal[f])
        if np.linalg.norm(n) > 0:
            q = _plane_quadric(V[e[0]], n / np.linalg.norm(n), 1e3 * float(direction @ direction))
            Q[e[0]] += q
            Q[e[1]] += q
    return Q


def _best_point(Q: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, np.ndarray]:
    A = Q[:3, :3]
    if abs(np.linalg.det(A)) > 1e-12 * max(1.0, float(np.abs(A).max()) ** 3):
        x = np.linalg.solve(A, -Q[:3, 3])
        if np.linalg.norm(x - 0.5 * (a + b)) < 2 * np.linalg.norm(a - b):
            h = np.append(x, 1.0)
            return float(h @ Q @ h), x
    best = None
    for x in (a, b, 0.5 * (a + b)):
        h = np.append(x, 1.0)
        cost = float(h @ Q @ h)
        if best is None or cost < best[0]:
            best = (cost, x)
    return best


class _Mesh:
    """Vertex-face incidence that edge collapses keep up to date."""

    def __init__(self, V: np.ndarray, F: np.ndarray):
        self.V = V.copy()
        self.F = F.copy()
        self.alive = np.ones(len(F), dtype=bool)
        self.faces_of = [set() for _ in range(len(V))]
        for f, tri in enumerate(F):
            for v in tri:
                self.faces_of[v].add(f)

    def neighbours(self, v: int) -> set[int]:
        return {int(u) for f in self.faces_of[v] for u in self.F[f]} - {v}

    def can_collapse(self, u: int, v: int, x: np.ndarray) -> bool:
        shared = self.faces_of[u] & self.faces_of[v]
        common = self.neighbours(u) & self.neighbours(v)
        if len(common) != len(shared) or not shared:   # link condition (manifold kept)
            return False
        for w in (u, v):
            for f in self.faces_of[w] - shared:
                tri = self.F[f]
                p = self.V[tri]
                before = np.cross(p[1] - p[0], p[2] - p[0])
                p = p.copy()
                p[list(tri).index(w)] = x
                after = np.cross(p[1] - p[0], p[2] - p[0])
                if after @ before <= 0.2 * np.linalg.norm(after) * np.linalg.norm(before):
                    return False   # the face would flip or fold over (> ~78 degrees)
        return True

    def collapse(self, u: int, v: int, x: np.ndarray) -> None:
        """Move ``u`` to ``x`` and let it take over the faces of ``v``."""
        shared = self.faces_of[u] & self.faces_of[v]
        for f in shared:
            self.alive[f] = False
            for w in self.F[f]:
                self.faces_of[w].discard(f)
        for f in self.faces_of[v]:
            self.F[f][self.F[f] == v] = u
            self.faces_of[u].add(f)
        self.faces_of[v] = set()
        self.V[u] = x


def decimate(V: np.ndarray, F: np.ndarray, keep: float) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse down to ``keep`` of the triangles."""
    Q = _quadrics(V, F)
    mesh = _Mesh(V, F)
    version = np.zeros(len(V), dtype=np.int64)
    heap = []

    def push(u: int, v: int) -> None:
        cost, x = _best_point(Q[u] + Q[v], mesh.V[u], mesh.V[v])
        heapq.heappush(heap, (cost, u, v, int(version[u]), int(version[v]), tuple(x)))

    for u in range(len(V)):
        for v in mesh.neighbours(u):
            if u < v:
                push(u, v)
    goal = int(round(keep * len(F)))
    n_faces = len(F)
    while heap and n_faces > goal:
        cost, u, v, vu, vv, x = heapq.heappop(heap)
        if vu != version[u] or vv != version[v] or not mesh.faces_of[u] or not mesh.faces_of[v]:
            continue   # stale entry
        x = np.asarray(x)
        if not mesh.can_collapse(u, v, x):
            continue
        n_faces -= len(mesh.faces_of[u] & mesh.faces_of[v])
        mesh.collapse(u, v, x)
        Q[u] += Q[v]
        version[u] += 1
        version[v] += 1
        for w in mesh.neighbours(u):
            push(min(u, w), max(u, w))
    F2 = mesh.F[mesh.alive]
    used, F2 = np.unique(F2, return_inverse=True)
    return mesh.V[used], F2.reshape(-1, 3)


def corner_normals(V: np.ndarray, F: np.ndarray, crease_deg: float = CREASE_DEG) -> np.ndarray:
    """A normal per face corner (m, 3, 3): the area-weighted mean of the normals of
    the faces around the vertex that meet this corner's face within ``crease_deg``."""
    cross = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    unit = cross / np.maximum(np.linalg.norm(cross, axis=1), 1e-300)[:, None]
    around = [[] for _ in range(len(V))]
    for f, tri in enumerate(F):
        for v in tri:
            around[v].append(f)
    cos_crease = np.cos(np.radians(crease_deg))
    out = np.empty((len(F), 3, 3))
    for f, tri in enumerate(F):
        for k, v in enumerate(tri):
            near = np.asarray(around[v])
            near = near[unit[near] @ unit[f] >= cos_crease]
            n = cross[near].sum(axis=0)
            out[f, k] = n / max(np.linalg.norm(n), 1e-300)
    return out


def obj_text(V: np.ndarray, F: np.ndarray, name: str, note: str) -> str:
    """OBJ text with positions to 0.1 mm and crease-split normals to 1e-3."""
    N = np.round(corner_normals(V, F), 3).reshape(-1, 3)
    normals, n_index = np.unique(N, axis=0, return_inverse=True)
    n_index = n_index.reshape(-1, 3)
    lines = [f"# {note}", f"o {name}"]
    lines += [f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in V]
    lines += [f"vn {x:.3f} {y:.3f} {z:.3f}" for x, y, z in normals]
    lines += ["f " + " ".join(f"{v + 1}//{n + 1}" for v, n in zip(tri, nt))
              for tri, nt in zip(F, n_index)]
    return "\n".join(lines).replace("-0.0000 ", "0.0000 ") + "\n"


def write_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--keep", type=float, default=0.3,
                        help="share of the triangles to keep, in (0, 1] (default 0.3)")
    args = parser.parse_args(argv)
    if not 0.0 < args.keep <= 1.0:
        parser.error("--keep must be in (0, 1]")
    TARGET.mkdir(exist_ok=True)
    for src in sorted(SOURCE.glob("link_*.obj")):
        V, F = read_obj(src)
        V2, F2 = decimate(V, F, args.keep)
        note = (f"{src.name} of ../meshes simplified by ../../decimate_meshes.py "
                f"(--keep {args.keep:g}): {len(F)} -> {len(F2)} triangles")
        write_atomic(TARGET / src.name, obj_text(V2, F2, src.stem, note))
        print(f"{src.name}: {len(F)} -> {len(F2)} triangles, "
              f"{src.stat().st_size} -> {(TARGET / src.name).stat().st_size} bytes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
