#!/usr/bin/env python3
"""What the 30-step prediction error would be if the encoder's errors were
independent from frame to frame.

For each trajectory of a dataset, the true attitudes of frames 0 .. N-1 are
turned by random rotations (the "encoder noise": an isotropic Gaussian
rotation vector of the given median angle, plus a fraction of outlier frames
turned by a uniform random rotation), the state is fitted to them under the
true J (robust least squares on SO(3), as rbd::fit_state does), and frames
N .. N+H-1 are predicted. It prints the mean angle of the predicted attitudes'
errors. Ground truth only: a yardstick for what an encoder of a given
quality can give, not a model's score.

  scripts/fit-noise-floor.py data/prism --median-deg 7 --outliers 0.05
"""
import argparse
import json
import os
import sys

import numpy as np


def quat_mul(a, b):
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def quat_exp(v):
    """Unit quaternion of the rotation vector v (..., 3)."""
    a = np.linalg.norm(v, axis=-1, keepdims=True)
    s = np.where(a > 1e-12, np.sin(a / 2) / np.maximum(a, 1e-12), 0.5)
    return np.concatenate([np.cos(a / 2), s * v], axis=-1)


def angle_between(qa, qb):
    d = np.abs(np.sum(qa * qb, axis=-1)) / (np.linalg.norm(qa, axis=-1) * np.linalg.norm(qb, axis=-1))
    return 2 * np.degrees(np.arccos(np.clip(d, 0, 1)))


def derivative(q, pi, J_inv):
    omega = pi @ J_inv.T
    pi_dot = np.cross(pi, omega)
    q_dot = 0.5 * quat_mul(q, np.concatenate([np.zeros_like(omega[..., :1]), omega], axis=-1))
    return q_dot, pi_dot


def rk4(q, pi, J_inv, h):
    k1q, k1p = derivative(q, pi, J_inv)
    k2q, k2p = derivative(q + 0.5 * h * k1q, pi + 0.5 * h * k1p, J_inv)
    k3q, k3p = derivative(q + 0.5 * h * k2q, pi + 0.5 * h * k2p, J_inv)
    k4q, k4p = derivative(q + h * k3q, pi + h * k3p, J_inv)
    q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True), pi + h / 6 * (k1p + 2 * k2p + 2 * k3p + k4p)


def rollout(q0, pi0, J_inv, dt, n, substeps=4):
    out = [q0]
    q, pi = q0, pi0
    for _ in range(n - 1):
        for _ in range(substeps):
            q, pi = rk4(q, pi, J_inv, dt / substeps)
        out.append(q)
    return np.stack(out, axis=1)


def state_from(theta, q_ref, J, dt):
    q0 = quat_mul(q_ref, quat_exp(theta[:, :3]))
    return q0, (theta[:, 3:] / dt) @ J.T


def residuals(theta, q_ref, q_obs, J, J_inv, dt):
    q0, pi0 = state_from(theta, q_ref, J, dt)
    q = rollout(q0, pi0, J_inv, dt, q_obs.shape[1])
    s = np.sign(np.sum(q * q_obs, axis=-1, keepdims=True))
    return (q - s * q_obs).reshape(len(q), -1, 4)  # chordal on the quaternion sphere


def fit(q_obs, J, J_inv, dt, iterations=10, scale=0.05):
    """Gauss-Newton with Geman-McClure weights per frame, all trajectories at once."""
    n_traj, n = q_obs.shape[:2]
    q_ref = q_obs[:, 0]
    m = max(1, (n - 1) // 4)
    rel = quat_mul(q_ref * np.array([1, -1, -1, -1]), q_obs[:, m])
    rel *= np.sign(rel[:, :1])
    ang = 2 * np.arccos(np.clip(rel[:, :1], -1, 1))
    axis = rel[:, 1:] / np.maximum(np.linalg.norm(rel[:, 1:], axis=-1, keepdims=True), 1e-12)
    theta = np.concatenate([np.zeros((n_traj, 3)), axis * ang / m], axis=-1)
    eps = 1e-5
    for _ in range(iterations):
        r = residuals(theta, q_ref, q_obs, J, J_inv, dt)
        e = np.sum(r * r, axis=-1)
        w = 1.0 / (1.0 + e / scale) ** 2
        cols = []
        for j in range(6):
            t = theta.copy()
            t[:, j] += eps
            cols.append(((residuals(t, q_ref, q_obs, J, J_inv, dt) - r) / eps).reshape(n_traj, n, 4))
        Jac = np.stack(cols, axis=-1)  # traj, frame, 4, 6
        H = np.einsum('tf,tfea,tfeb->tab', w, Jac, Jac) + 1e-9 * np.eye(6)
        g = np.einsum('tf,tfea,tfe->ta', w, Jac, r)
        theta = theta - np.linalg.solve(H, g[..., None])[..., 0]
    return state_from(theta, q_ref, J, dt)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('dataset')
    ap.add_argument('--median-deg', type=float, nargs='+', default=[7.0], help='median angle of the per-frame noise')
    ap.add_argument('--outliers', type=float, default=0.0, help='fraction of frames turned by a uniform random rotation')
    ap.add_argument('--observe', type=int, default=20)
    ap.add_argument('--horizon', type=int, default=30)
    ap.add_argument('--seed', type=int, default=0)
    a = ap.parse_args()
    meta = json.load(open(os.path.join(a.dataset, 'meta.json')))
    J = np.array(meta['J'])
    J_inv = np.linalg.inv(J)
    dt = meta['dt']
    q_true = np.load(os.path.join(a.dataset, 'quat.npy'))
    n = a.observe + a.horizon
    if q_true.shape[1] < n:
        sys.exit(f'fit-noise-floor: the dataset has {q_true.shape[1]} frames, --observe + --horizon needs {n}')
    q_true = q_true[:, :n]
    rng = np.random.default_rng(a.seed)
    print(f'{a.dataset}: {len(q_true)} trajectories, fit to {a.observe} frames, {a.horizon} predicted, '
          f'outliers {a.outliers:.0%}')
    for median in a.median_deg:
        sigma = np.radians(median) / 1.5382  # the median of a Maxwell distribution is 1.5382 sigma
        noise = quat_exp(rng.normal(0, sigma, size=q_true[:, :a.observe].shape[:-1] + (3,)))
        q_obs = quat_mul(q_true[:, :a.observe], noise)
        bad = rng.random(q_obs.shape[:2]) < a.outliers
        u = rng.normal(size=q_obs.shape)
        q_obs[bad] = (u / np.linalg.norm(u, axis=-1, keepdims=True))[bad]
        enc = angle_between(q_obs, q_true[:, :a.observe])
        q0, pi0 = fit(q_obs, J, J_inv, dt)
        q_pred = rollout(q0, pi0, J_inv, dt, n)[:, a.observe:]
        err = angle_between(q_pred, q_true[:, a.observe:])
        print(f'  noise median {median:5.2f} deg (frames: median {np.median(enc):5.2f}, mean {enc.mean():5.2f}) -> '
              f'predicted mean {err.mean():5.2f} deg, last step {err[:, -1].mean():5.2f}, '
              f'median trajectory {np.median(err.mean(axis=1)):5.2f}')


if __name__ == '__main__':
    main()
