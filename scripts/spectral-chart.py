#!/usr/bin/env python3
"""Lab experiment E53 (docs/experiments.md): a chart of SO(3) from the images alone.

The datasets' attitudes are uniform on SO(3) at every frame, and on SO(3) the
first non-trivial eigenspace of the Laplace-Beltrami operator is spanned by the
nine entries of the rotation matrix. So, if the images' nearest-neighbour graph
were faithful to the attitudes, its Laplacian eigenvectors 1..9 would be a
linear image of vec(A R C) (or of its transpose: the entries of R and of R^T
span the same functions), and a 9 x K linear map found by alternating
projections onto SO(3) would give every frame an attitude without any label.

The ground truth is read only to score the result: the fraction of graph edges
whose frames are more than 60 degrees apart, and the aligned median attitude
error of the chart and of its inverse. `--oracle-clean` is a diagnostic that
also uses it to delete those edges (how good the chart would be on a faithful
graph); it is not a recipe.

Needs numpy and scipy (Debian: python3-numpy python3-scipy). The k-NN search is
brute force: about 90 s for 7,920 frames on one core.

Two label-free repairs make the graph faithful enough (E53): `--features
chroma` (each lit pixel divided by its brightest channel, so that the dim side
faces, the only cue that tells a face seen head-on from the same face turned
half a turn in the image, count as much as the lit one), and
`--drop-symmetric T`, which leaves out the frames whose image is nearly
centrally symmetric (|x - rot180 x| / |x| < T): for those the images of R and of
R_z(pi) R are nearly the same, and their edges glue distant attitudes.

Each candidate chart (K eigenvectors, the chart or its inverse) is then scored
without labels by the in-plane rotation: the nearest frame to a frame's image
turned by 90 degrees must be a left multiplication of its attitude by one fixed
rotation (R_z(90) in the camera's frame). The candidate with the lowest median
residual is kept; `--write-labels DIR` extends it to every frame of the dataset
(the nearest charted frame in feature space) and writes a copy of the dataset
whose quat.npy holds those pseudo-attitudes (images linked, not copied).

Usage: scripts/spectral-chart.py --data data/prism [--split RUN/split.json]
       [--trajectories 720] [--frame-stride 10] [--k 10]
       [--features rgb|chroma] [--mutual] [--drop-symmetric T]
       [--eigenvectors 9 12 16] [--oracle-clean] [--write-labels DIR]
"""
import json
import os
import shutil
import argparse
import time

import numpy as np
import scipy.sparse as sparse
import scipy.sparse.linalg as sparse_linalg
from scipy.sparse.csgraph import connected_components


def matrix_from_quaternion(q):
    """[w, x, y, z] body -> inertial (N, 4) to inertial_R_body (N, 3, 3)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                     2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                     2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], 1).reshape(-1, 3, 3)


def project_to_so3(M):
    U, _, Vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(U @ Vt))
    U[..., :, 2] *= d[..., None]
    return U @ Vt


def angle_deg(Ra, Rb):
    c = (np.einsum('nij,nij->n', Ra, Rb) - 1) / 2
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


def features(images, kind):
    x = images.astype(np.float32) / 255.0
    if kind == 'chroma':  # each lit pixel divided by its brightest channel: dim faces count as bright ones
        peak = x.max(-1, keepdims=True)
        x = np.where(peak > 0.04, x / np.maximum(peak, 1e-6), 0.0)
    return x.reshape(len(x), -1)


def central_asymmetry(images):
    """|x - rot180 x| / |x| per image (N, H, W, 3): small where the image is nearly centrally symmetric."""
    x = images.astype(np.float32)
    d = x - x[:, ::-1, ::-1]
    return np.sqrt((d ** 2).sum((1, 2, 3)) / np.maximum((x ** 2).sum((1, 2, 3)), 1e-12))


def nearest_of(queries, X, block=1024):
    """Index of the nearest row of X for each row of queries."""
    sq = (X * X).sum(1)
    out = np.zeros(len(queries), np.int64)
    for s in range(0, len(queries), block):
        out[s:s + block] = (sq[None, :] - 2 * queries[s:s + block] @ X.T).argmin(1)
    return out


def rotation_consistency(R_chart, turned):
    """Median residual (deg) of R[turned] ~ G R with one fitted G (left) and of R[turned] ~ R G (right)."""
    G_left = project_to_so3(np.einsum('nij,nkj->ik', R_chart[turned], R_chart))
    G_right = project_to_so3(np.einsum('nji,njk->ik', R_chart, R_chart[turned]))
    return (np.median(angle_deg(R_chart[turned], G_left @ R_chart)),
            np.median(angle_deg(R_chart[turned], R_chart @ G_right)))


def write_labels(out_dir, data_dir, R_chart, charted_features, feature_fn):
    """A copy of data_dir whose quat.npy holds, for every frame, the chart of its nearest charted frame."""
    os.makedirs(out_dir, exist_ok=True)
    images = np.load(data_dir + '/images.npy', mmap_mode='r')
    n, frames = images.shape[:2]
    q = quaternion_from_matrix(R_chart)
    quat = np.zeros((n, frames, 4))
    for t in range(n):
        quat[t] = q[nearest_of(feature_fn(np.asarray(images[t])), charted_features)]
    np.save(out_dir + '/quat.npy', quat)
    for name in os.listdir(data_dir):
        if name in ('quat.npy',):
            continue
        target = os.path.join(out_dir, name)
        if os.path.lexists(target):
            os.remove(target)
        if name.endswith('.npy'):
            os.symlink(os.path.abspath(os.path.join(data_dir, name)), target)
        else:
            shutil.copy(os.path.join(data_dir, name), target)


def quaternion_from_matrix(R):
    """inertial_R_body (N, 3, 3) to [w, x, y, z] (N, 4), w >= 0."""
    w = np.sqrt(np.maximum(1 + R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2], 0)) / 2
    x = np.sqrt(np.maximum(1 + R[:, 0, 0] - R[:, 1, 1] - R[:, 2, 2], 0)) / 2
    y = np.sqrt(np.maximum(1 - R[:, 0, 0] + R[:, 1, 1] - R[:, 2, 2], 0)) / 2
    z = np.sqrt(np.maximum(1 - R[:, 0, 0] - R[:, 1, 1] + R[:, 2, 2], 0)) / 2
    x = np.copysign(x, R[:, 2, 1] - R[:, 1, 2])
    y = np.copysign(y, R[:, 0, 2] - R[:, 2, 0])
    z = np.copysign(z, R[:, 1, 0] - R[:, 0, 1])
    q = np.stack([w, x, y, z], 1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def nearest_neighbours(X, k, block=1024):
    sq = (X * X).sum(1)
    nbr = np.zeros((len(X), k), np.int64)
    dist2 = np.zeros((len(X), k), np.float32)
    for s in range(0, len(X), block):
        D = sq[s:s + block, None] + sq[None, :] - 2 * X[s:s + block] @ X.T
        D[np.arange(D.shape[0]), np.arange(s, s + D.shape[0])] = np.inf
        idx = np.argpartition(D, k, axis=1)[:, :k]
        dd = np.take_along_axis(D, idx, 1)
        order = np.argsort(dd, 1)
        nbr[s:s + block] = np.take_along_axis(idx, order, 1)
        dist2[s:s + block] = np.maximum(np.take_along_axis(dd, order, 1), 0)
    return nbr, dist2


def affinity(nbr, dist2, mutual):
    """Self-tuning Gaussian weights exp(-d^2 / (s_i s_j)), s_i = distance to the k-th neighbour."""
    n, k = nbr.shape
    scale = np.sqrt(np.maximum(dist2[:, -1], 1e-12))
    rows = np.repeat(np.arange(n), k)
    cols = nbr.ravel()
    w = np.exp(-dist2.ravel() / (scale[rows] * scale[cols]))
    W = sparse.coo_matrix((w, (rows, cols)), shape=(n, n)).tocsr()
    return (W.minimum(W.T) if mutual else W.maximum(W.T)).tocoo()


def laplacian_eigenvectors(W, count):
    """Random-walk Laplacian eigenvectors 1..count (0 is the constant), unit RMS."""
    n = W.shape[0]
    W = W.tocsr()
    degree = np.asarray(W.sum(1)).ravel() + 1e-9
    inv_sqrt = sparse.diags(1 / np.sqrt(degree))
    vals, vecs = sparse_linalg.eigsh(inv_sqrt @ W @ inv_sqrt, k=count + 1, which='LA', tol=1e-6)
    order = np.argsort(-vals)
    E = vecs[:, order[1:]] / np.sqrt(degree)[:, None]
    return 1 - vals[order], E / np.sqrt((E ** 2).mean(0))


def chart_from_embedding(E, rng, starts=10, iterations=60):
    """L (9 x K) so that reshape(L e_i) is as close to a rotation as can be; returns those rotations."""
    best = None
    for _ in range(starts):
        L = rng.normal(size=(9, E.shape[1])) / np.sqrt(E.shape[1])
        for _ in range(iterations):
            R = project_to_so3((E @ L.T).reshape(-1, 3, 3))
            L = np.linalg.lstsq(E, R.reshape(-1, 9), rcond=None)[0].T
        M = (E @ L.T).reshape(-1, 3, 3)
        R = project_to_so3(M)
        residual = ((M - R) ** 2).sum((1, 2)).mean()
        if best is None or residual < best[0]:
            best = (residual, R)
    return best


def aligned_errors(R_chart, R_true, rng, starts=8, iterations=50):
    """Errors of A R_chart C against R_true, A and C fitted by alternating Procrustes (scoring only)."""
    best = None
    for _ in range(starts):
        C = project_to_so3(rng.normal(size=(3, 3)))
        for _ in range(iterations):
            A = project_to_so3(np.einsum('nij,nkj->ik', R_true, R_chart @ C))
            C = project_to_so3(np.einsum('nji,njk->ik', A @ R_chart, R_true))
        e = angle_deg(A @ R_chart @ C, R_true)
        if best is None or np.median(e) < np.median(best):
            best = e
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--data', required=True)
    ap.add_argument('--split', help="a run's split.json: chart its train trajectories (else the first N)")
    ap.add_argument('--trajectories', type=int, default=720, help='the first N trajectories (default 720)')
    ap.add_argument('--drop-symmetric', type=float, default=0.0, metavar='T',
                    help='leave out frames with |x - rot180 x| / |x| < T (default 0: none)')
    ap.add_argument('--write-labels', metavar='DIR', help='write a copy of the dataset with the chosen chart')
    ap.add_argument('--frame-stride', type=int, default=10, help='every S-th frame (default 10)')
    ap.add_argument('--k', type=int, default=10, help='neighbours per frame (default 10)')
    ap.add_argument('--features', choices=['rgb', 'chroma'], default='rgb')
    ap.add_argument('--mutual', action='store_true', help='keep an edge only if each frame is among the other\'s k')
    ap.add_argument('--eigenvectors', type=int, nargs='+', default=[9, 10, 11, 12, 14, 16])
    ap.add_argument('--oracle-clean', action='store_true',
                    help='diagnostic: delete the edges whose true attitudes are > 60 deg apart')
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    t0 = time.time()
    trajectories = (sorted(json.load(open(a.split))['train']) if a.split else list(range(a.trajectories)))
    images = np.asarray(np.load(a.data + '/images.npy', mmap_mode='r')[trajectories, ::a.frame_stride])
    images = images.reshape(-1, *images.shape[2:])
    R_true = matrix_from_quaternion(np.load(a.data + '/quat.npy')[trajectories, ::a.frame_stride].reshape(-1, 4))
    if a.drop_symmetric > 0:
        kept = central_asymmetry(images) >= a.drop_symmetric
        print('%d of %d frames kept (not nearly centrally symmetric)' % (kept.sum(), len(kept)))
        images, R_true = images[kept], R_true[kept]
    X = features(images, a.features)
    nbr, dist2 = nearest_neighbours(X, a.k)
    print('%d frames, k-NN in %.0f s; nearest neighbour more than 60 deg away: %.3f'
          % (len(X), time.time() - t0, (angle_deg(R_true, R_true[nbr[:, 0]]) > 60).mean()))
    W = affinity(nbr, dist2, a.mutual)
    far = angle_deg(R_true[W.row], R_true[W.col]) > 60
    print('edges %d, more than 60 deg apart: %.3f' % (W.nnz, far.mean()))
    if a.oracle_clean:
        W = sparse.coo_matrix((W.data[~far], (W.row[~far], W.col[~far])), shape=W.shape)
        print('oracle: %d edges kept' % W.nnz)
    components, label = connected_components(W, directed=False)
    main_part = np.where(label == np.argmax(np.bincount(label)))[0]
    print('%d components; the largest has %d frames' % (components, len(main_part)))
    W = W.tocsr()[main_part][:, main_part].tocoo()
    X, R_true, images = X[main_part], R_true[main_part], images[main_part]
    gaps, E = laplacian_eigenvectors(W, max(a.eigenvectors))
    print('eigenvalues 1 - lambda:', np.round(gaps[:12], 4))
    turned = nearest_of(features(np.rot90(images, 1, axes=(1, 2)), a.features), X)
    print('the truth: rotation consistency left %.1f, right %.1f deg' % rotation_consistency(R_true, turned))
    best = None
    for K in a.eigenvectors:
        residual, R_chart = chart_from_embedding(E[:, :K], rng)
        for name, C in (('chart', R_chart), ('inverse', np.transpose(R_chart, (0, 2, 1)))):
            left, right = rotation_consistency(C, turned)
            e = aligned_errors(C, R_true, rng)
            print('K %2d %-7s: residual %.3f, rotation consistency left %.1f right %.1f deg; '
                  'median error %.1f deg' % (K, name, residual, left, right, np.median(e)), flush=True)
            if best is None or left < best[0]:
                best = (left, K, name, C, np.median(e))
    print('chosen without labels: K %d %s (left %.1f deg); its median error %.1f deg'
          % (best[1], best[2], best[0], best[4]))
    if a.write_labels:
        write_labels(a.write_labels, a.data, best[3], X, lambda x: features(x, a.features))
        print('wrote', a.write_labels)


if __name__ == '__main__':
    main()
