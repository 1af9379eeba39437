"""Draw a knee of a synthetic humanoid, carved with its rig preset, straight and bent to its limit.

Carves ``sdfjoint.synthetic.skinned_humanoid`` (mixamo naming, T pose) at
200 mm with the default ``--rig auto`` (knees and elbows deep hinges), then
slices the carved grid through the left knee's centre in the plane of its
swing (spanned by the joint normal n and the bend direction f) and draws the
parent (thigh) and child (shin) at rest and with the shin turned about the
hinge axis by its forward swing γf. Nothing of the turned shin may lie in the
thigh: such pixels would be drawn red.

    .venv/bin/python examples/bent_knee.py docs/knee_bent.png
"""

from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sdfjoint.grid.labels import components  # noqa: E402
from sdfjoint.joints.frame import joint_frame, rotation_about  # noqa: E402
from sdfjoint.pipeline import CarveSettings, run_carve  # noqa: E402
from sdfjoint.synthetic import skinned_humanoid  # noqa: E402

KNEE = "mixamorig:LeftLeg"
HALF = 14.0  # mm, half-width of the drawn square
PIXEL = 0.05  # mm


def main(out: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = skinned_humanoid(Path(tmp) / "humanoid.glb", naming="mixamo", pose="T", thighs_touch=False)
        res = run_carve(path, CarveSettings(height=200.0, voxel=0.25, max_error=0.0), keep_grid=True)
    knee = next(j for j in res.report["joints"] if j["child"] == KNEE and j["accepted"])
    c = np.array(knee["center"])
    a, n, f = joint_frame(np.array(knee["normal"]), math.radians(knee["frame_rotation_deg"]))
    gf = math.radians(knee["parameters"]["gamma_f_deg"])
    p = knee["parameters"]
    comps = components(res.carved)
    d = res.report["print_checks"]["d_mm"]
    child, parent = comps.body_of_points(np.array([c + 0.5 * (p["r"] + p["R"] - d) * n, c]))
    s = np.arange(-HALF, HALF, PIXEL)
    S, T = np.meshgrid(s, s, indexing="xy")

    def parts(points):
        body = comps.body_of_points(points.reshape(-1, 3)).reshape(S.shape)
        return body == parent, body == child

    plane = c + S[..., None] * f + T[..., None] * n
    thigh, shin = parts(plane)
    # the shin turned by γf: its material at q is the rest shin's at R^-1 (q − c)
    turn = rotation_about(a, gf)
    _, shin_bent = parts(c + (plane - c) @ turn)  # row vectors: (q − c) R^-T = R^-1 (q − c)
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.6))
    for ax, shin_now, title in ((axes[0], shin, "at rest"),
                                (axes[1], shin_bent, f"bent {math.degrees(gf):.0f}° (its limit)")):
        img = np.ones(S.shape + (3,))
        img[thigh] = (0.25, 0.45, 0.8)
        img[shin_now] = (0.95, 0.6, 0.2)
        img[thigh & shin_now] = (0.9, 0.0, 0.0)
        ax.imshow(img, origin="lower", extent=(-HALF, HALF, -HALF, HALF))
        ax.set_title(f"{KNEE.split(':')[-1]} {title}")
        ax.set_xlabel("f: the bend side (backwards), mm")
        ax.set_ylabel("n: thigh to shin, mm")
    overlap = int((thigh & shin_bent).sum())
    fig.suptitle(f"deep hinge R {p['R']:.2f}, r {p['r']:.2f}, b {p['b']:.2f} mm: "
                 f"{overlap} px of the bent shin in the thigh")
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"wrote {out}: knee at {np.round(c, 1)}, γf {math.degrees(gf):.0f}°, overlap {overlap} px")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "knee_bent.png")
