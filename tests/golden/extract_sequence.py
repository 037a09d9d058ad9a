#!/usr/bin/python3
"""The golden prism sequence of the flight loop's filter test, from the dataset.

tests/golden/frames/prism_sequence/ holds frames 0 .. 23 of trajectory 4 of
the prism training dataset, made by

    build/host-release/bin/rbd-datagen --body prism --out data/prism
    (n 1000, steps 100, dt 1e-3, seed 0: the dataset the shipped prism models
    were trained and exported on)

Trajectory 4 is the first trajectory of that dataset's test split
(make_split(1000, seed 0) in host_trainer/trainer/dataset.cpp, which this
script recomputes): never trained on. Each frame is frame_NNNNN.rgb, the
dataset's own 28 x 28 x 3 uint8 bytes (RGB, row-major, row 0 at the top),
as the flight loop's directory camera reads them.

    /usr/bin/python3 tests/golden/extract_sequence.py            # (re)writes the frames
    /usr/bin/python3 tests/golden/extract_sequence.py --check    # the committed frames are the dataset's
    /usr/bin/python3 tests/golden/extract_sequence.py --compare tests/golden/expected/linux_flight_filter.jsonl

--compare scores a run of the loop with the filter on the sequence against
the dataset's true attitudes. The model's body and camera frames are its own
(learned without labels), so the attitudes are compared after the two fixed
rotations A, C that best map the truth onto them (R_model ~ A R_true C^T,
alternating orthogonal Procrustes): the attitude error of each tracking
tick, and of predicted_q[k] against the truth k + 1 frames later.

Needs numpy only (Debian's python3-numpy). Run from anywhere.
"""
import argparse
import json
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TRAJECTORY = 4
FRAMES = 24
DATASET = {"body": "prism", "n": 1000, "steps": 100, "dt": 0.001, "seed": 0}

MASK = (1 << 64) - 1


def splitmix64(state):
    state = (state + 0x9E3779B97F4A7C15) & MASK
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return state, z ^ (z >> 31)


def test_split(n, seed):
    """The test trajectories of host_trainer's make_split(n, seed), ascending."""
    order = list(range(n))
    state = splitmix64(seed ^ ((0x632BE59BD9B4E019 * (0x5B117 + 1)) & MASK))[1]  # mix_seed(seed, 0x5B117)
    for i in range(n, 1, -1):  # portable_shuffle
        state, r = splitmix64(state)
        j = r % i
        order[i - 1], order[j] = order[j], order[i - 1]
    return sorted(order[: max(1, round(0.2 * n))])


def load_dataset(data):
    meta = json.load(open(os.path.join(data, "meta.json")))
    for key, value in DATASET.items():
        if meta[key] != value:
            sys.exit(f"{data}: {key} is {meta[key]}, expected {value} (rbd-datagen --body prism --out data/prism)")
    if TRAJECTORY not in test_split(meta["n"], meta["seed"]):
        sys.exit(f"trajectory {TRAJECTORY} is not in the test split")
    images = np.load(os.path.join(data, "images.npy"), mmap_mode="r")
    quat = np.load(os.path.join(data, "quat.npy"), mmap_mode="r")
    return images[TRAJECTORY, :FRAMES], np.array(quat[TRAJECTORY])


def frame_path(out, t):
    return os.path.join(out, f"frame_{t:05d}.rgb")


def write_frames(images, out):
    os.makedirs(out, exist_ok=True)
    for t in range(FRAMES):
        with open(frame_path(out, t), "wb") as f:
            f.write(np.ascontiguousarray(images[t], dtype=np.uint8).tobytes())
    print(f"wrote {FRAMES} frames of trajectory {TRAJECTORY} to {out}")


def check_frames(images, out):
    bad = [t for t in range(FRAMES)
           if not os.path.exists(frame_path(out, t))
           or open(frame_path(out, t), "rb").read() != np.ascontiguousarray(images[t]).tobytes()]
    extra = sorted(set(os.listdir(out)) - {os.path.basename(frame_path(out, t)) for t in range(FRAMES)})
    if bad or extra:
        sys.exit(f"{out}: frames {bad} differ from the dataset's; extra files {extra}")
    print(f"{out}: the {FRAMES} frames are those of trajectory {TRAJECTORY}")


def rotation(q):
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def nearest_rotation(m):
    u, _, vt = np.linalg.svd(m)
    return u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt


def angle_deg(a, b):
    return np.degrees(np.arccos(np.clip((np.trace(a.T @ b) - 1.0) / 2.0, -1.0, 1.0)))


def align(model, truth):
    """A, C minimising sum |R_model - A R_true C^T|^2, from several starts."""
    rng = np.random.default_rng(0)
    best = None
    for _ in range(8):
        c = nearest_rotation(rng.normal(size=(3, 3)))
        for _ in range(200):
            a = nearest_rotation(sum(m @ c @ t.T for m, t in zip(model, truth)))
            c = nearest_rotation(sum(m.T @ a @ t for m, t in zip(model, truth)))
        cost = sum(angle_deg(m, a @ t @ c.T) for m, t in zip(model, truth))
        if best is None or cost < best[0]:
            best = (cost, a, c)
    return best[1], best[2]


def compare(quat, run):
    lines = [json.loads(line) for line in open(run)]
    tracking = [d for d in lines if d.get("mode") == "tracking" and "q" in d]
    if len(tracking) < 3:
        sys.exit(f"{run}: fewer than 3 tracking lines with a state")
    model = [rotation(d["q"]) for d in tracking]
    truth = [rotation(quat[d["tick"]]) for d in tracking]
    a, c = align(model, truth)
    errors = [angle_deg(m, a @ t @ c.T) for m, t in zip(model, truth)]
    print(f"{run}: first tracking tick {tracking[0]['tick']}; attitude error over ticks "
          f"{tracking[0]['tick']}..{tracking[-1]['tick']} after the alignment: "
          f"mean {np.mean(errors):.2f} deg, max {np.max(errors):.2f} deg (last tick {errors[-1]:.2f} deg)")
    horizon = len(tracking[0]["predicted_q"])
    for k in sorted({0, horizon // 2 - 1, horizon - 1}):
        e = [angle_deg(rotation(d["predicted_q"][k]), a @ rotation(quat[d["tick"] + k + 1]) @ c.T) for d in tracking]
        print(f"  predicted_q[{k}] ({k + 1} frames ahead): mean {np.mean(e):.2f} deg, max {np.max(e):.2f} deg")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", default=os.path.join(ROOT, "data", "prism"), help="the dataset (default data/prism)")
    parser.add_argument("--out", default=os.path.join(ROOT, "tests", "golden", "frames", "prism_sequence"),
                        help="the frame directory (default tests/golden/frames/prism_sequence)")
    parser.add_argument("--check", action="store_true", help="check the frames in --out instead of writing them")
    parser.add_argument("--compare", metavar="JSONL", help="score a filter run of the loop against the truth")
    args = parser.parse_args()
    images, quat = load_dataset(args.data)
    if args.compare:
        compare(quat, args.compare)
    elif args.check:
        check_frames(images, args.out)
    else:
        write_frames(images, args.out)


if __name__ == "__main__":
    main()
