"""What scripts/results-table.py and scripts/ablation-table.py share: the
bodies, their titles, and reading and formatting the pixel MSE of an
evaluation file (rbd-eval --json, rbd-score --json)."""
import json

BODIES = ["prism", "cube", "prism-nonuniform", "cube-nonuniform", "calipso", "cloudsat"]
TITLES = {
    "prism": "Uniform prism",
    "cube": "Uniform cube",
    "prism-nonuniform": "Non-uniform prism",
    "cube-nonuniform": "Non-uniform cube",
    "calipso": "CALIPSO",
    "cloudsat": "CloudSat",
}


def load(path):
    """The JSON file at path, or None if it is missing or unreadable."""
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def mse(d):
    """(mean, std) of the pixel MSE x1e3 of a report, or None."""
    return None if d is None else (d["pixel_mse_x1e3"]["mean"], d["pixel_mse_x1e3"]["std"])


def cell(v, bold=False):
    """A table cell 'mean ± std', bold if asked; 'n/a' for None."""
    if v is None:
        return "n/a"
    s = "%.2f ± %.2f" % v
    return "**%s**" % s if bold else s
