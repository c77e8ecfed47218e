"""Numpy-only pieces that bench/peers.py and bench/outliers.py share: the EDGE_SE2 graph and pose
files, SE(2) angle helpers, the odometry initial guess and the ATE (one copy of each)."""
import numpy as np


def read_graph(path):
    """ids (sorted), edge endpoints as indices into ids, measurements (m,3), information (m,3,3)."""
    rows = [t[1:12] for t in map(str.split, open(path)) if t and t[0] == "EDGE_SE2"]
    E = np.array(rows, dtype=float)
    ij = E[:, :2].astype(np.int64)
    ids = np.unique(ij)
    W = E[:, [5, 6, 7, 6, 8, 9, 7, 9, 10]].reshape(-1, 3, 3)
    return ids, np.searchsorted(ids, ij[:, 0]), np.searchsorted(ids, ij[:, 1]), E[:, 2:5], W


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def rotate(th, x, y):
    c, s = np.cos(th), np.sin(th)
    return c * x - s * y, s * x + c * y


def odometry(ids, I, J, Z):
    """Chain consecutive ids by the first edge joining them (either direction), as reference.py;
    I, J index into ids (read_graph)."""
    fwd, bwd = {}, {}
    for k, (i, j) in enumerate(zip(I.tolist(), J.tolist())):
        fwd.setdefault((i, j), k)
        bwd.setdefault((j, i), k)
    X = np.zeros((len(ids), 3))
    for a in range(1, len(ids)):
        d, k = np.zeros(3), bwd.get((a - 1, a))
        if (a - 1, a) in fwd:
            d = Z[fwd[(a - 1, a)]]
        elif k is not None:  # inverse of the measurement
            d = np.array([*rotate(-Z[k, 2], -Z[k, 0], -Z[k, 1]), -Z[k, 2]])
        x, y = rotate(X[a - 1, 2], d[0], d[1])
        X[a] = X[a - 1, 0] + x, X[a - 1, 1] + y, wrap(X[a - 1, 2] + d[2])
    return X


def read_poses(path):
    """{id: (x, y, theta)} from "id x y theta" or VERTEX_SE2 lines."""
    P = {}
    for t in map(str.split, open(path)):
        t = t[1:] if t and t[0] == "VERTEX_SE2" else t
        try:
            P[int(t[0])] = tuple(map(float, t[1:4]))
        except (ValueError, IndexError):
            continue
    return P


def ate(A, B):
    """Position RMSE of A (n,2) after the best rigid 2-D motion onto B (Kabsch, no scale)."""
    ca, cb = A.mean(0), B.mean(0)
    U, _, Vt = np.linalg.svd((A - ca).T @ (B - cb))
    D = np.diag([1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return float(np.sqrt((((A - ca) @ R.T + cb - B) ** 2).sum(1).mean()))
