"""Loader variants made by editing synthetic files with pygltflib (§3.1).

Each test writes :func:`sdfjoint.synthetic.skinned_cylinder`, edits the glTF
(KHR_mesh_quantization, a posed export, a gapped joint list, a scaled
armature, several scenes) and checks what :func:`load_skinned` gives.
"""

from __future__ import annotations

import math

import numpy as np
import pygltflib
import pytest
from scipy.spatial import cKDTree

from sdfjoint import synthetic
from sdfjoint.errors import InputError
from sdfjoint.io.load import load_skinned

HEIGHT = 150.0
_DTYPES = {5120: "<i1", 5121: "u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


# ----------------------------------------------------------------------------
# editing helpers (plain, tightly packed, non-sparse accessors of a GLB)
# ----------------------------------------------------------------------------


class Glb:
    """A GLB loaded with pygltflib plus a mutable copy of its BIN chunk."""

    def __init__(self, path):
        self.g = pygltflib.GLTF2().load(str(path))
        self.blob = bytearray(self.g.binary_blob())

    def read(self, a: int) -> np.ndarray:
        acc = self.g.accessors[a]
        view = self.g.bufferViews[acc.bufferView]
        assert view.byteStride in (None, 0) and acc.sparse is None
        n = _NCOMP[acc.type]
        offset = (view.byteOffset or 0) + (acc.byteOffset or 0)
        data = np.frombuffer(self.blob, dtype=_DTYPES[acc.componentType], count=acc.count * n, offset=offset)
        return data.reshape(acc.count, n).copy()

    def write(self, a: int, values: np.ndarray) -> None:
        """Overwrite accessor `a` in place (same component type and count)."""
        acc = self.g.accessors[a]
        view = self.g.bufferViews[acc.bufferView]
        payload = np.ascontiguousarray(values, dtype=_DTYPES[acc.componentType]).tobytes()
        offset = (view.byteOffset or 0) + (acc.byteOffset or 0)
        assert len(payload) == acc.count * _NCOMP[acc.type] * np.dtype(_DTYPES[acc.componentType]).itemsize
        self.blob[offset: offset + len(payload)] = payload

    def add(self, values: np.ndarray, component: int, kind: str, *, normalized: bool = False,
            target: int | None = None) -> int:
        """Append a new accessor (and buffer view) holding `values`; returns its index."""
        self.blob += b"\0" * (-len(self.blob) % 4)
        payload = np.ascontiguousarray(values, dtype=_DTYPES[component]).tobytes()
        self.g.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(self.blob),
                                                       byteLength=len(payload), target=target))
        self.blob += payload
        flat = np.asarray(values).reshape(len(values), -1)
        acc = pygltflib.Accessor(bufferView=len(self.g.bufferViews) - 1, componentType=component,
                                 count=int(len(values)), type=kind, normalized=normalized or None,
                                 min=[float(v) for v in flat.min(axis=0)] if kind == "VEC3" else None,
                                 max=[float(v) for v in flat.max(axis=0)] if kind == "VEC3" else None)
        self.g.accessors.append(acc)
        return len(self.g.accessors) - 1

    def node(self, name: str) -> int:
        return next(i for i, n in enumerate(self.g.nodes) if n.name == name)

    def save(self, path):
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.g.buffers[0].byteLength = len(self.blob)
        self.g.set_binary_blob(bytes(self.blob))
        self.g.save(str(path))
        return path


def matched(a: np.ndarray, b: np.ndarray) -> tuple[float, np.ndarray]:
    """Largest distance from each point of `b` to `a` and back, and the index into `a` of each `b`."""
    d_ab, idx = cKDTree(a).query(b)
    d_ba, _ = cKDTree(b).query(a)
    return float(max(d_ab.max(), d_ba.max())), idx


def to_print(points: np.ndarray, height: float = HEIGHT) -> np.ndarray:
    """glTF points -> print frame as the loader normalises them (Z up, height, centred, on z = 0)."""
    p = np.stack([points[:, 0], -points[:, 2], points[:, 1]], axis=1)
    lo, hi = p.min(axis=0), p.max(axis=0)
    p = p - [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]
    return p * (height / (hi[2] - lo[2]))


def rotation(axis, angle: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    x, y, z = axis
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def quat_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_quat(r: np.ndarray) -> list[float]:
    return synthetic._quaternion(r)  # the writer's own conversion


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """The float reference cylinder (seed 0: random joint frames, rotated armature, shuffled order)."""
    path = synthetic.skinned_cylinder(tmp_path_factory.mktemp("variants") / "float.glb", rigid_under=1)
    return path, load_skinned(path, height=HEIGHT)


# ----------------------------------------------------------------------------
# 1. KHR_mesh_quantization
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("component,normalized", [(5122, True), (5123, True), (5122, False), (5123, False)])
def test_mesh_quantization(base, tmp_path, component, normalized):
    """Integer POSITION with the dequantisation where gltfpack puts it.

    Skinned body: the node transform of a skinned mesh is ignored (glTF 2.0
    §5.24 / skins), so the dequantisation ``D`` is folded into the inverse bind
    matrices (``B_j D``).  Rigid box under a joint: ``D`` goes into the mesh
    node's translation/scale.
    """
    path, ref = base
    f = Glb(path)
    steps = []
    dtype = np.dtype(_DTYPES[component])
    top = np.iinfo(dtype).max
    lo_code = 0 if dtype.kind == "u" else -top

    def quantise(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Codes, offset and uniform scale with positions ~= offset + scale * dequant(codes)."""
        lo, hi = positions.min(axis=0), positions.max(axis=0)
        if dtype.kind == "u":
            offset, extent = lo, float((hi - lo).max())
        else:
            offset, extent = (lo + hi) / 2, float((hi - lo).max()) / 2
        # dequant(code) = code / top if normalised, else code: both map [lo_code, top] onto the range.
        unit = 1.0 / top if normalized else 1.0
        scale = extent / (top * unit)
        codes = np.clip(np.rint((positions - offset) / (scale * unit)), lo_code, top)
        steps.append(scale * unit)
        return codes, offset, scale

    # skinned body
    body = f.g.nodes[f.node("Body")]
    prim = f.g.meshes[body.mesh].primitives[0]
    codes, offset, scale = quantise(f.read(prim.attributes.POSITION).astype(np.float64))
    prim.attributes.POSITION = f.add(codes, component, "VEC3", normalized=normalized, target=34962)
    d = np.eye(4)
    d[:3, :3] *= scale
    d[:3, 3] = offset
    skin = f.g.skins[body.skin]
    ibm = f.read(skin.inverseBindMatrices).astype(np.float64).reshape(-1, 4, 4).transpose(0, 2, 1)
    ibm = (ibm @ d).transpose(0, 2, 1).reshape(-1, 16)
    skin.inverseBindMatrices = f.add(ibm, 5126, "MAT4")

    # rigid box: dequantisation on the mesh node (it has no transform of its own)
    box = f.g.nodes[f.node("RigidBox")]
    assert box.matrix is None and box.translation is None and box.scale is None
    box_prim = f.g.meshes[box.mesh].primitives[0]
    codes, offset, scale = quantise(f.read(box_prim.attributes.POSITION).astype(np.float64))
    box_prim.attributes.POSITION = f.add(codes, component, "VEC3", normalized=normalized, target=34962)
    box.translation = [float(v) for v in offset]
    box.scale = [scale] * 3

    f.g.extensionsUsed = ["KHR_mesh_quantization"]
    f.g.extensionsRequired = ["KHR_mesh_quantization"]
    out = f.save(tmp_path / "quantised.glb")

    mesh = load_skinned(out, height=HEIGHT)
    assert len(mesh.vertices) == len(ref.vertices) and len(mesh.faces) == len(ref.faces)
    assert mesh.link_names == ref.link_names and mesh.link_parent.tolist() == ref.link_parent.tolist()
    # half a quantisation step per axis, in mm (the loader's mm_per_unit), plus float slack
    tol = max(steps) * ref.mm_per_unit * (math.sqrt(3) / 2 + 0.1) + 1e-6 * HEIGHT
    dist, idx = matched(mesh.vertices, ref.vertices)
    assert dist < tol, (dist, tol)
    assert dist < 0.01  # and the step itself is far below a print's resolution
    np.testing.assert_allclose(mesh.weights[idx], ref.weights, atol=1e-6)
    assert mesh.mm_per_unit == pytest.approx(ref.mm_per_unit, rel=1e-3)


def test_mesh_quantization_skinned_node_transform_is_ignored(base, tmp_path):
    """A transform on the skinned mesh node itself is ignored, as the glTF spec requires."""
    path, ref = base
    f = Glb(path)
    body = f.g.nodes[f.node("Body")]
    body.translation, body.scale = [5.0, -3.0, 2.0], [0.25, 0.25, 0.25]
    mesh = load_skinned(f.save(tmp_path / "moved_body.glb"), height=HEIGHT)
    dist, _ = matched(mesh.vertices, ref.vertices)
    assert dist < 1e-6 * HEIGHT


# ----------------------------------------------------------------------------
# 2. exported in a pose other than the bind pose
# ----------------------------------------------------------------------------


def test_posed_export(tmp_path):
    """Middle joint turned 90 degrees about glTF X (perpendicular to the cylinder), IBMs kept."""
    # Radius 4.4, not a multiple of the ring spacing 1.25: with r = 5 the inner side of the
    # bend puts ring vertices at y = 10 - r and (turned) y = 10 + r on the same point, and the
    # loader's weld (in the posed frame) merges them across links.
    radius, length = 4.4, 30.0
    character = synthetic.cylinder_character(radius=radius, length=length)
    path = synthetic.write_character(tmp_path / "bind.glb", character, seed=0)
    bind = load_skinned(path, height=HEIGHT)
    f = Glb(path)

    # World transforms of the nodes (Armature -> link0 -> link1 -> link2), as written.
    def local(node) -> np.ndarray:
        m = np.eye(4)
        if node.matrix is not None:
            return np.array(node.matrix, dtype=np.float64).reshape(4, 4).T
        m[:3, :3] = quat_matrix(node.rotation or [0, 0, 0, 1]) * np.array(node.scale or [1, 1, 1])[None, :]
        m[:3, 3] = node.translation or [0, 0, 0]
        return m

    arm, l0, l1 = (f.node(n) for n in ("Armature", "link0", "link1"))
    g1 = local(f.g.nodes[arm]) @ local(f.g.nodes[l0]) @ local(f.g.nodes[l1])
    joint = g1[:3, 3]
    np.testing.assert_allclose(joint, character.joint_origins[1], atol=1e-5)
    # World rotation R about X through the joint: new local = old local @ (R1^T R R1) (uniform scale).
    r_world = rotation([1.0, 0.0, 0.0], math.pi / 2)
    r1 = g1[:3, :3] / np.cbrt(np.linalg.det(g1[:3, :3]))
    node = f.g.nodes[l1]
    old = quat_matrix(node.rotation)
    node.rotation = matrix_quat(old @ (r1.T @ r_world @ r1))
    posed_path = f.save(tmp_path / "posed.glb")
    mesh = load_skinned(posed_path, height=HEIGHT)

    # What a viewer shows: v' = w0 v + (w1 + w2) (joint + R (v - joint)).
    v, w = character.vertices, character.weights
    turned = joint + (v - joint) @ r_world.T
    expected = w[:, :1] * v + (w[:, 1:2] + w[:, 2:3]) * turned
    dist, idx = matched(mesh.vertices, to_print(expected))
    assert dist < 1e-4 * HEIGHT, dist

    # The top link now sticks out sideways and the Z extent shrinks.
    # (x, y, z) -> glTF (x, 10 - z, y - 10) -> print (x, 10 - y, 10 - z): the link lies along print -Y.
    unit = HEIGHT / (character.joint_origins[1][1] + radius)  # mm per glTF unit: Z is now 0 .. 10 + r
    top = w[:, 1] + w[:, 2] > 0.999  # links 1 and 2 turn rigidly with the middle joint
    side = mesh.vertices[idx[top]]
    bind_side = bind.vertices[cKDTree(bind.vertices).query(to_print(v)[top])[1]]
    assert np.ptp(bind_side[:, 2]) > 1.5 * np.ptp(bind_side[:, 1])  # upright before
    assert np.ptp(side[:, 2]) == pytest.approx(2 * radius * unit, rel=1e-3)  # now only its width high
    assert np.ptp(side[:, 1]) > 0.9 * (length - v[top, 1].min()) * unit  # and its length sideways
    bottom = mesh.vertices[idx[w[:, 0] > 0.999]]
    assert side[:, 1].max() < bottom[:, 1].mean()  # turned towards print -Y, off the bottom link's axis
    ext = np.ptp(mesh.vertices, axis=0)
    assert ext[2] == pytest.approx(HEIGHT)
    assert ext[1] == pytest.approx((length - character.joint_origins[1][1] + radius) * unit, rel=1e-3)
    assert ext[0] == pytest.approx(2 * radius * unit, rel=1e-2)

    # Weights and links are those of the bind-pose file.
    assert mesh.link_names == bind.link_names and mesh.link_parent.tolist() == [-1, 0, 1]
    np.testing.assert_allclose(mesh.weights[idx], w, atol=1e-6)
    assert len(mesh.vertices) == len(bind.vertices) and len(mesh.faces) == len(bind.faces)


# ----------------------------------------------------------------------------
# 3. a joint list that skips a node of the skeleton
# ----------------------------------------------------------------------------


def test_joint_list_with_gap(base, tmp_path):
    """link1 dropped from skin.joints (still in the hierarchy); its vertices go to the root."""
    path, ref = base
    f = Glb(path)
    body = f.g.nodes[f.node("Body")]
    skin = f.g.skins[body.skin]
    names = [f.g.nodes[j].name for j in skin.joints]
    assert names == ["link0", "link1", "link2"]
    mid, root = 1, 0
    prim = f.g.meshes[body.mesh].primitives[0]
    joints = f.read(prim.attributes.JOINTS_0).astype(np.int64)
    joints[joints == mid] = root  # weights of link1 now count for link0 (same rest transform)
    joints[joints > mid] -= 1
    f.write(prim.attributes.JOINTS_0, joints)
    ibm = f.read(skin.inverseBindMatrices)
    skin.inverseBindMatrices = f.add(np.delete(ibm, mid, axis=0), 5126, "MAT4")
    skin.joints = [j for k, j in enumerate(skin.joints) if k != mid]
    out = f.save(tmp_path / "gap.glb")

    mesh = load_skinned(out, height=HEIGHT)
    assert mesh.link_names == ["link0", "link2"]
    assert mesh.link_parent.tolist() == [-1, 0]
    assert mesh.link_node.tolist() == [f.node("link0"), f.node("link2")]
    dist, idx = matched(mesh.vertices, ref.vertices)
    assert dist < 1e-6 * HEIGHT
    # link1's weight moved onto link0; link2 untouched.  The rigid box under link1
    # now belongs to link1's nearest joint ancestor that is a link: link0.
    expected = np.stack([ref.weights[:, 0] + ref.weights[:, 1], ref.weights[:, 2]], axis=1)
    np.testing.assert_allclose(mesh.weights[idx], expected, atol=1e-6)


# ----------------------------------------------------------------------------
# 4. a scaled armature (centimetre exports)
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("factor", [0.01, 100.0])
def test_armature_scale(base, tmp_path, factor):
    path, ref = base
    f = Glb(path)
    arm = f.g.nodes[f.node("Armature")]
    arm.scale = [s * factor for s in (arm.scale or [1.0, 1.0, 1.0])]
    mesh = load_skinned(f.save(tmp_path / "scaled.glb"), height=HEIGHT)
    dist, idx = matched(mesh.vertices, ref.vertices)
    assert dist < 1e-5 * HEIGHT, dist
    np.testing.assert_allclose(mesh.weights[idx], ref.weights, atol=1e-6)
    assert mesh.mm_per_unit == pytest.approx(ref.mm_per_unit / factor, rel=1e-6)
    assert mesh.pieces == ref.pieces


# ----------------------------------------------------------------------------
# 5. several scenes
# ----------------------------------------------------------------------------


def test_several_scenes(tmp_path):
    path = synthetic.skinned_cylinder(tmp_path / "ped.glb", outside_mesh=True)
    f = Glb(path)
    ped = f.node("Pedestal")
    scene0 = f.g.scenes[0]
    scene0.nodes = [n for n in scene0.nodes if n != ped]
    f.g.scenes.append(pygltflib.Scene(name="PedestalOnly", nodes=[ped]))

    f.g.scene = 0
    mesh = load_skinned(f.save(tmp_path / "scene0.glb"), height=HEIGHT)
    assert mesh.n_links == 3 and mesh.pieces == ["body/0"]
    assert any("pedestal" in lo.name.lower() for lo in mesh.left_out)

    f.g.scene = 1
    with pytest.raises(InputError, match="no mesh is skinned"):
        load_skinned(f.save(tmp_path / "scene1.glb"), height=HEIGHT)

    # A third scene with body and pedestal side by side: the pedestal is outside the skeleton.
    f.g.scenes.append(pygltflib.Scene(name="Both", nodes=list(scene0.nodes) + [ped]))
    f.g.scene = 2
    both = load_skinned(f.save(tmp_path / "scene2.glb"), height=HEIGHT)
    np.testing.assert_allclose(both.vertices, mesh.vertices)
    assert any("Pedestal" in lo.name or "pedestal" in lo.name for lo in both.left_out)
