#!/usr/bin/python3
"""Opens a dataset with numpy (as a user would) and checks every array
against meta.json: dtype, shape, unit quaternions, |Pi|, images in use."""
import json
import sys

import numpy as np


def main(path):
    meta = json.load(open(f"{path}/meta.json"))
    assert meta["format"] == "rbd-dataset", meta["format"]
    n, frames = meta["n"], meta["steps"] + 1
    h, w, c = meta["image"]
    expected = {
        "images": (np.uint8, (n, frames, h, w, c)),
        "quat": (np.float64, (n, frames, 4)),
        "pi": (np.float64, (n, frames, 3)),
        "omega": (np.float64, (n, frames, 3)),
    }
    arrays = {}
    for name, (dtype, shape) in expected.items():
        a = np.load(f"{path}/{name}.npy", mmap_mode="r")
        assert a.dtype == dtype, f"{name}: dtype {a.dtype}, expected {dtype}"
        assert a.shape == shape, f"{name}: shape {a.shape}, expected {shape}"
        assert meta["files"][f"{name}.npy"]["shape"] == list(shape), name
        arrays[name] = a
    q = np.asarray(arrays["quat"])
    assert np.allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12), "quaternions are not unit"
    pi = np.asarray(arrays["pi"])
    norm = meta["initial_conditions"]["pi_norm"]
    assert np.allclose(np.linalg.norm(pi, axis=-1), norm, rtol=1e-9), "|Pi| not conserved"
    J = np.array(meta["J"])
    assert np.allclose(np.asarray(arrays["omega"]), pi @ np.linalg.inv(J).T, rtol=1e-10, atol=1e-10)
    images = np.asarray(arrays["images"])
    assert images.max() > 100 and images[:, :, 0, 0, :].max() == 0, "images empty or background not black"
    print(f"numpy {np.__version__}: {path} ok ({n} x {frames} frames of {h}x{w}x{c})")


if __name__ == "__main__":
    main(sys.argv[1])
