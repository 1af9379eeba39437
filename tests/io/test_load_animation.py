"""Reading glTF animations' rotation keys (sdfjoint.io.animation): samplers, and broken files refused."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sdfjoint.errors import InputError
from sdfjoint.io.animation import Y_UP_TO_Z_UP, read_motion
from sdfjoint.io.load import load_skinned
from sdfjoint.synthetic import cylinder_character, write_character
from sdfjoint.synthetic.animation import Animation, RotationKeys, swing
from sdfjoint.synthetic.writer import gltf_document, save_gltf

CHAIN = cylinder_character(n_links=3, segments=8, rings_per_link=2)
X = np.array([1.0, 0.0, 0.0])


def _motion(path):
    mesh = load_skinned(path)
    return read_motion(path, mesh.link_node, mesh.link_names)


def _relative_angles(motion, clip, parent=0, child=1, axis=X):
    """Signed angles (degrees) of the child's rotation relative to its parent about `axis` (glTF frame)."""
    c = motion.clips[clip]
    d = (Rotation.from_quat(motion.rest[parent]) * Rotation.from_quat(c.link_rotations[:, parent]).inv()
         * Rotation.from_quat(c.link_rotations[:, child]) * Rotation.from_quat(motion.rest[child]).inv())
    return np.degrees(d.as_rotvec() @ Y_UP_TO_Z_UP.apply(axis))


@pytest.mark.parametrize("interpolation", ["LINEAR", "STEP", "CUBICSPLINE"])
def test_keys_come_back_relative_to_the_parent_whatever_the_joint_frames(tmp_path, interpolation):
    angles = [0.0, -10.0, 35.0, 60.0, 20.0]
    path = write_character(tmp_path / "a.glb", CHAIN, seed=3,
                           animations=[Animation("bend", [swing(1, X, angles, interpolation=interpolation)])])
    motion = _motion(path)
    assert motion.warnings == [] and len(motion.clips) == 1
    clip = motion.clips[0]
    assert clip.interpolations == (interpolation,) and clip.channels == 1
    keys = np.linspace(0.0, 1.0, len(angles))
    at_keys = np.isin(np.round(clip.times, 9), np.round(keys, 9))
    assert at_keys.sum() == len(angles)
    seen = _relative_angles(motion, 0)
    np.testing.assert_allclose(seen[at_keys], angles, atol=1e-3)
    between = seen[~at_keys]
    if interpolation == "CUBICSPLINE":  # three samples inside each of the four spans
        assert len(between) == 3 * (len(angles) - 1)
    else:
        assert len(between) == 0
    # the other joints do not move relative to their parents
    assert np.abs(_relative_angles(motion, 0, 1, 2)).max() < 1e-3


def test_step_holds_and_linear_turns_between_keys(tmp_path):
    # a second channel's keys fall between the first's: each is sampled there by its own interpolation
    both = []
    for interpolation in ("STEP", "LINEAR"):
        path = write_character(tmp_path / f"{interpolation}.glb", CHAIN, animations=[Animation("a", [
            RotationKeys(1, [0.0, 1.0], [np.eye(3), _rot(X, 40.0)], interpolation),
            RotationKeys(2, [0.0, 0.25, 0.5, 1.0], [np.eye(3)] * 4, "LINEAR")])])
        motion = _motion(path)
        np.testing.assert_allclose(motion.clips[0].times, [0.0, 0.25, 0.5, 1.0])
        both.append(_relative_angles(motion, 0))
    np.testing.assert_allclose(both[0], [0.0, 0.0, 0.0, 40.0], atol=1e-3)  # STEP: the earlier key's value
    np.testing.assert_allclose(both[1], [0.0, 10.0, 20.0, 40.0], atol=1e-3)  # slerp: uniform in angle


def test_cubic_spline_tangents_overshoot_the_keys(tmp_path):
    """A CUBICSPLINE channel is sampled between its keys, where its tangents can carry it past them."""
    keys = RotationKeys(1, [0.0, 1.0], [np.eye(3), _rot(X, 40.0)], "CUBICSPLINE")
    doc, blob = _document(tmp_path, [Animation("a", [keys])])
    # the written local quaternions q0, q1; in-tangent of key 1 pointing back: the spline overshoots q1
    q = np.frombuffer(bytes(blob.data), dtype="<f4", count=24,
                      offset=blob.views[blob.accessors[doc["animations"][0]["samplers"][0]["output"]]["bufferView"]]
                      ["byteOffset"]).reshape(6, 4).astype(np.float64)
    q0, q1 = q[1], q[4]
    keys.tangents = np.array([[np.zeros(4), np.zeros(4)], [-3.0 * (q1 - q0), np.zeros(4)]])
    doc, blob = _document(tmp_path, [Animation("a", [keys])])  # the same joint frames (seed 1)
    path = save_gltf(tmp_path / "c.glb", doc, bytes(blob.data))
    seen = _relative_angles(_motion(path), 0)
    # the same spline, evaluated densely here: p(s) = h00 q0 + h01 q1 + h11 m1 (td = 1, m0 = 0)
    s = np.linspace(0.0, 1.0, 2001)[:, None]
    p = (2 * s**3 - 3 * s**2 + 1) * q0 + (-2 * s**3 + 3 * s**2) * q1 + (s**3 - s**2) * (-3.0 * (q1 - q0))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    dense = np.degrees(2 * np.arccos(np.clip(np.abs(p @ q0), -1, 1)))
    assert dense.max() > 45.0 and seen.max() > 45.0  # beyond the last key's 40°
    assert seen.max() == pytest.approx(dense.max(), abs=1.5)


def _rot(axis, deg):
    return Rotation.from_rotvec(np.asarray(axis) * math.radians(deg)).as_matrix()


def _document(tmp_path, animations):
    doc, blob = gltf_document(CHAIN, seed=1, weights="float", sparse=False, skins=1, weight_sets=1,
                              armature_scale=1.0, rigid_under=None, outside_mesh=False, draco=False,
                              animations=animations)
    doc["bufferViews"], doc["accessors"] = blob.views, blob.accessors
    return doc, blob


def _broken(tmp_path, kind):
    doc, blob = _document(tmp_path, [Animation("bend", [swing(1, X, [0.0, 30.0, 60.0])])])
    sampler = doc["animations"][0]["samplers"][0]
    data = bytearray(blob.data)
    if kind == "output_index":
        sampler["output"] = 999
    elif kind == "output_count_lies":
        doc["accessors"][sampler["output"]]["count"] = 100_000
    elif kind == "counts_differ":
        doc["accessors"][sampler["input"]]["count"] = 2
    elif kind == "input_type":
        doc["accessors"][sampler["input"]]["type"] = "VEC2"
    elif kind == "sampler_index":
        doc["animations"][0]["channels"][0]["sampler"] = 5
    elif kind == "node_index":
        doc["animations"][0]["channels"][0]["target"]["node"] = 99
    elif kind in ("nan_rotation", "times_backwards", "unknown_interpolation"):
        if kind == "unknown_interpolation":
            sampler["interpolation"] = "BEZIER"
        else:
            a = doc["accessors"][sampler["output" if kind == "nan_rotation" else "input"]]
            view = doc["bufferViews"][a["bufferView"]]
            values = np.ndarray((a["count"], 4 if kind == "nan_rotation" else 1), dtype="<f4", buffer=data,
                                offset=view["byteOffset"])
            if kind == "nan_rotation":
                values[1, 2] = np.nan
            else:
                values[:, 0] = values[::-1, 0].copy()
    path = tmp_path / f"{kind}.glb"
    save_gltf(path, doc, bytes(data), through_pygltflib=False)
    return path


@pytest.mark.parametrize("kind, needle", [
    ("output_index", "output of sampler 0 of animation 0 ('bend') refers to index 999"),
    ("output_count_lies", "declares 100000 elements"),
    ("counts_differ", "has 2 key times but 3 rotations"),
    ("input_type", "is not float SCALAR key times"),
    ("sampler_index", "sampler of channel 0 of animation 0 ('bend') refers to index 5"),
    ("node_index", "target node of channel 0 of animation 0 ('bend') refers to index 99"),
])
def test_a_broken_animation_accessor_is_one_clear_error(tmp_path, kind, needle):
    path = _broken(tmp_path, kind)
    load_skinned(path)  # the character itself loads: its animations are read only when asked for
    with pytest.raises(InputError) as err:
        _motion(path)
    message = str(err.value)
    assert needle in message and "\n" not in message and message.startswith(f"{kind}.glb: ")


@pytest.mark.parametrize("kind, needle", [
    ("nan_rotation", "its rotations hold NaN"),
    ("times_backwards", "its key times are not increasing"),
    ("unknown_interpolation", "unknown interpolation 'BEZIER'"),
])
def test_unusable_keys_skip_their_channel_with_a_warning(tmp_path, kind, needle):
    motion = _motion(_broken(tmp_path, kind))
    assert motion.clips == []
    assert any(needle in w and "channel skipped" in w for w in motion.warnings), motion.warnings
    assert any("has no usable rotation channel" in w for w in motion.warnings)


def test_a_file_without_animations_has_no_clips(tmp_path):
    path = write_character(tmp_path / "still.glb", CHAIN)
    motion = _motion(path)
    assert motion.clips == [] and motion.animations_in_file == 0 and motion.warnings == []
    assert motion.rest.shape == (3, 4)
