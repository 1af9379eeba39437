"""Per-joint user settings (§5.2 "User-Intervention"): type, ranges, frame rotation.

:class:`JointSpec` is what the user asks of one joint; the *joint settings
file* (TOML, ``sdfjoint carve --joints FILE``) maps bone names to specs over
a global default::

    [defaults]                 # every joint not listed below
    type = "ball"
    beta_deg = 5.0

    [joints."LeftForeArm"]     # the joint whose child link is LeftForeArm
    type = "hinge"
    gamma_f_deg = 90.0
    gamma_b_deg = 10.0
    frame_rotation_deg = 30.0

    [joints."Tail3"]
    type = "none"              # fuse Tail3 to its parent: no joint

A joint's table overrides the ``[defaults]`` key by key; ``[defaults]``
overrides the command line (``--range`` is the default ``beta_deg``).
:func:`load_joint_settings` reads and validates a file (every problem is one
:class:`~sdfjoint.errors.SettingsError` line naming the file, the table and the
key); :func:`check_bones` checks its bone names against a loaded character;
:func:`format_joint_settings` writes one listing every joint with its
defaults, ready to edit (``sdfjoint inspect --write-joints``).
"""

from __future__ import annotations

import difflib
import math
import os
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from ..errors import SettingsError
from ..tolerances import defaults

#: The joint type that fuses the two links (no joint); the others are the registry's.
NO_JOINT = "none"
#: The reason reported for a joint the settings fuse.
FUSED = "fused by the joint settings"


def joint_type_choices() -> tuple[str, ...]:
    """The ``type`` values a user can ask for: the registered joint types and ``none``."""
    from .registry import joint_type_names

    return joint_type_names() + (NO_JOINT,)


@dataclass
class JointSpec:
    """What the user asks of one joint (degrees; None = the default of its type).

    ``beta_deg`` is the ball-and-socket's constant opening range β; ``phi_a_deg``
    and ``phi_b_deg``, when both set, make it elliptical (§5.2, the paper's
    φ(θ) = φa sin θ + φb cos θ: φ(90°) = φa, φ(0) = φb along f; see
    :mod:`sdfjoint.joints.ball` for the ellipse actually built).
    ``gamma_f_deg`` / ``gamma_b_deg`` are a hinge's forward and backward swings.
    ``frame_rotation_deg`` turns the joint frame's a (and f) about n (§5.2: the
    frame is fixed by the joint location up to this angle; a hinge turns about a).
    ``parent`` names, for an *ambiguous* transition (two links at the same depth
    of the bone tree, whose order §5.1 leaves to chance), the link that keeps the
    socket; the joint's own bone (the table's name) becomes the child.
    ``bumps``: friction bumps (§5.3) on this joint, None = the joint type's default.
    ``exclude_priority``: higher = excluded first when §5.4 must drop a joint.
    ``f_direction`` (beyond the paper; not a settings-file key): a world
    direction the frame's f is turned towards at the joint's location, set by
    a rig preset (:mod:`sdfjoint.rig.presets`: the side a knee's or an elbow's
    child folds to). Where the joint is designed, :meth:`at_normal` turns it
    into ``frame_rotation_deg`` for the location's n; a settings file's
    ``frame_rotation_deg`` clears it.
    """

    type: str = "ball"
    beta_deg: float = defaults.beta_deg
    phi_a_deg: float | None = None
    phi_b_deg: float | None = None
    gamma_f_deg: float = defaults.gamma_deg
    gamma_b_deg: float = defaults.gamma_deg
    frame_rotation_deg: float = 0.0
    parent: str | None = None
    bumps: int | None = None
    exclude_priority: float = 0.0
    extra: dict = field(default_factory=dict)
    f_direction: tuple[float, float, float] | None = None

    @property
    def elliptical(self) -> bool:
        """True when the ball's opening range is φ(θ) = φa sin θ + φb cos θ, not β."""
        return self.phi_a_deg is not None and self.phi_b_deg is not None

    def validate(self, where: str = "joint settings") -> "JointSpec":
        """Raise SettingsError (naming ``where`` and the key) on a value out of bounds."""
        for key, value in self.values().items():
            _check_value(key, value, where)
        if (self.phi_a_deg is None) != (self.phi_b_deg is None):
            raise SettingsError(f"{where}: phi_a_deg and phi_b_deg go together "
                                "(an elliptical opening range needs both semi-axes)")
        if self.elliptical and self.phi_a_deg != self.phi_b_deg and min(self.phi_a_deg, self.phi_b_deg) <= 0:
            raise SettingsError(f"{where}: phi_a_deg and phi_b_deg must both be > 0 degrees for an "
                                "elliptical opening range")
        return self

    def values(self) -> dict:
        """The user-visible fields (the TOML keys) and their values."""
        return {k: v for k, v in asdict(self).items() if k not in _NOT_KEYS}

    def at_normal(self, n) -> "JointSpec":
        """This spec at a location with normal n: ``frame_rotation_deg`` turning f towards ``f_direction``.

        With [a, n, f] = joint_frame(n, ρ) (:func:`sdfjoint.joints.frame.joint_frame`),
        a = n × f' for f' the direction projected onto the plane ⊥ n, and
        ρ = atan2(a·v, a·u) with (u, v) = plane_basis(n). Unchanged without
        ``f_direction``, or where it is (nearly) parallel to n.
        """
        if self.f_direction is None:
            return self
        import numpy as np

        from ..rig.locate import plane_basis

        n = np.asarray(n, dtype=np.float64)
        n = n / np.linalg.norm(n)
        a = np.cross(n, np.asarray(self.f_direction, dtype=np.float64))
        if np.linalg.norm(a) < 1e-6:
            return self
        u, v = plane_basis(n)
        return replace(self, frame_rotation_deg=round(math.degrees(math.atan2(float(a @ v), float(a @ u))), 6))


# ----------------------------------------------------------------------------
# the keys of a settings file
# ----------------------------------------------------------------------------

#: key -> (kind, bounds, one-line meaning with units), in the order written.
KEYS: dict[str, tuple[str, tuple, str]] = {
    "type": ("joint type", (),
             'joint type: "ball" (ball-and-socket), "hinge", another registered type, or "none" '
             '(fuse the two links, no joint)'),
    "beta_deg": ("angle", (0.0, 90.0, False),
                 "ball: opening range β in degrees, the same in every direction (0 <= β < 90)"),
    "phi_a_deg": ("angle?", (0.0, 90.0, False),
                  "ball: elliptical opening range instead of β: semi-axis φa in degrees, about the frame's "
                  "a (set with phi_b_deg)"),
    "phi_b_deg": ("angle?", (0.0, 90.0, False),
                  "ball: elliptical opening range: semi-axis φb in degrees, along the forward axis f (θ = 0)"),
    "gamma_f_deg": ("angle", (0.0, 180.0, True),
                    "hinge: forward swing γf in degrees, about the frame's axis a (0 to 180)"),
    "gamma_b_deg": ("angle", (0.0, 180.0, True),
                    "hinge: backward swing γb in degrees (0 to 180)"),
    "frame_rotation_deg": ("angle", (-360.0, 360.0, True),
                           "rotation in degrees of the joint frame [a, n, f] about n: turns a hinge's axis "
                           "and where θ = 0 of an elliptical opening lies"),
    "parent": ("bone", (),
               "ambiguous transitions only (both links at the same depth): the bone that keeps the socket"),
    "bumps": ("count?", (0, 64),
              "friction bumps on this joint (§5.3); leave out for the joint type's default, 0 for none"),
    "exclude_priority": ("number", (),
                         "when §5.4 must drop a colliding joint, higher values are dropped first"),
}

#: JointSpec fields that are not settings-file keys
_NOT_KEYS = frozenset({"extra", "f_direction"})
_SPEC_FIELDS = {f.name for f in fields(JointSpec)} - _NOT_KEYS
assert set(KEYS) == _SPEC_FIELDS, "KEYS and JointSpec out of step"


def _check_value(key: str, value, where: str):
    """Check one key's value; return it as the JointSpec field's type."""
    if key not in KEYS:
        raise SettingsError(f"{where}: unknown key '{key}'{_close(key, KEYS)}; known: {', '.join(KEYS)}")
    kind, bounds, _ = KEYS[key]
    if value is None and kind.endswith("?"):
        return None
    kind = kind.rstrip("?")
    if kind == "joint type":
        bounds = joint_type_choices()
    if kind in ("choice", "joint type"):
        if not isinstance(value, str) or value not in bounds:
            raise SettingsError(f"{where}: {key} must be one of {', '.join(repr(b) for b in bounds)}, "
                                f"got {value!r}")
        return value
    if kind == "bone":
        if value is None:
            return None
        if not isinstance(value, str) or not value:
            raise SettingsError(f"{where}: {key} must be a bone name (a string), got {value!r}")
        return value
    if kind == "count":
        if isinstance(value, bool) or not isinstance(value, int) or not bounds[0] <= value <= bounds[1]:
            raise SettingsError(f"{where}: {key} must be a whole number from {bounds[0]} to {bounds[1]}, "
                                f"got {value!r}")
        return int(value)
    # angles and plain numbers
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SettingsError(f"{where}: {key} must be a number, got {value!r} ({_toml_type(value)})")
    value = float(value)
    if not math.isfinite(value):
        raise SettingsError(f"{where}: {key} must be finite, got {value!r}")
    if kind == "angle":
        lo, hi, closed = bounds
        if not (lo <= value <= hi if closed else lo <= value < hi):
            raise SettingsError(f"{where}: {key} = {value:g}° is out of range "
                                f"[{lo:g}, {hi:g}{']' if closed else ')'} degrees")
    return value


def _toml_type(value) -> str:
    names = {str: "a string", bool: "a boolean", list: "an array", dict: "a table", int: "an integer",
             float: "a number"}
    return names.get(type(value), type(value).__name__)


def _close(name: str, known, n: int = 3) -> str:
    m = difflib.get_close_matches(name, list(known), n=n, cutoff=0.6)
    return f" (did you mean {', '.join(repr(x) for x in m)}?)" if m else ""


def _table(name: str) -> str:
    return f"[joints.{_toml_str(name)}]"


# ----------------------------------------------------------------------------
# reading
# ----------------------------------------------------------------------------


@dataclass
class JointSettings:
    """A validated joint settings file: the ``[defaults]`` overrides and each bone's.

    ``defaults`` and ``joints[bone]`` hold only the keys the file sets;
    :meth:`resolve` lays them over a base spec.
    """

    path: str
    defaults: dict
    joints: dict[str, dict]

    def resolve(self, base: JointSpec) -> tuple[JointSpec, dict[str, JointSpec]]:
        """(default spec, {bone: spec}): ``base`` < ``[defaults]`` < the bone's own table."""
        default = replace(base, **self.defaults)
        where = f"{self.path}: [defaults]"
        default.validate(where)
        out = {}
        for bone, keys in self.joints.items():
            spec = replace(default, **keys)
            spec.validate(f"{self.path}: {_table(bone)}")
            out[bone] = spec
        return default, out


def load_joint_settings(path: str | os.PathLike) -> JointSettings:
    """Read and validate a joint settings file (TOML, see the module docstring).

    Raises
    ------
    SettingsError
        One line naming the file, the table and the key: a missing or unreadable
        file, invalid TOML, an unknown table or key, a wrong type, a value out of
        bounds. Bone names are checked later, against the character
        (:func:`check_bones`).
    """
    import tomllib

    p = Path(path)
    name = str(path)
    if not p.is_file():
        raise SettingsError(f"joint settings file {name} does not exist")
    try:
        with open(p, "rb") as fh:
            doc = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"{name}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise SettingsError(f"{name}: not valid TOML: the file is not UTF-8 text") from None
    except OSError as exc:
        raise SettingsError(f"{name}: cannot read: {exc.strerror or exc}") from None
    for key, value in doc.items():
        if key not in ("defaults", "joints"):
            hint = f"; a bone's table is {_table(key)}" if isinstance(value, dict) else ""
            raise SettingsError(f"{name}: unknown {'table' if isinstance(value, dict) else 'key'} '{key}' "
                                f"(a joint settings file has [defaults] and [joints.\"BONE\"] tables{hint})")
    defaults = doc.get("defaults", {})
    if not isinstance(defaults, dict):
        raise SettingsError(f"{name}: 'defaults' must be a table ([defaults]), got {_toml_type(defaults)}")
    dflt = _read_table(defaults, f"{name}: [defaults]")
    if "parent" in dflt:
        raise SettingsError(f"{name}: [defaults] parent: the parent of an ambiguous transition belongs in "
                            "that joint's own table")
    joints = doc.get("joints", {})
    if not isinstance(joints, dict):
        raise SettingsError(f"{name}: 'joints' must hold one table per bone ([joints.\"BONE\"]), "
                            f"got {_toml_type(joints)}")
    per = {}
    for bone, table in joints.items():
        where = f"{name}: {_table(bone)}"
        if not isinstance(table, dict):
            raise SettingsError(f"{where}: must be a table of joint keys, got {_toml_type(table)} "
                                f"(write {_table(bone)} on its own line, then its keys)")
        per[bone] = _read_table(table, where)
        if per[bone].get("parent") == bone:
            raise SettingsError(f"{where}: parent names the joint's own bone")
    s = JointSettings(name, dflt, per)
    s.resolve(JointSpec())  # both-or-neither checks of the combined tables
    return s


def _read_table(table: dict, where: str) -> dict:
    out = {}
    for key, value in table.items():
        if isinstance(value, dict):
            raise SettingsError(f"{where}: unexpected table '{key}' inside a joint's table "
                                "(bone names with dots must be quoted: [joints.\"a.b\"])")
        out[key] = _check_value(key, value, where)
    return out


# ----------------------------------------------------------------------------
# bone names against a character
# ----------------------------------------------------------------------------


def check_bones(settings_path: str, joints: dict, link_names) -> list[str]:
    """Check the bones a settings file names against a character's links.

    Raises SettingsError on a bone (a table name or a ``parent``) the character
    does not have, listing close matches. Returns warnings (a name shared by
    several links, whose settings then apply to each).
    """
    names = list(link_names)
    known = set(names)
    warnings = []
    pinned: dict[frozenset, str] = {}
    for bone, spec in joints.items():
        if bone not in known:
            hint = _close(bone, known) or (f"; bones: {', '.join(names[:12])}" + (", ..." if len(names) > 12 else ""))
            raise SettingsError(f"{settings_path}: {_table(bone)}: the character has no bone named "
                                f"{bone!r}{hint}")
        if names.count(bone) > 1:
            warnings.append(f"joint settings for {bone!r} apply to all {names.count(bone)} links of that name")
        parent = spec.parent
        if parent is not None and parent not in known:
            raise SettingsError(f"{settings_path}: {_table(bone)} parent: the character has no bone named "
                                f"{parent!r}{_close(parent, known)}")
        if parent is not None:
            pair = frozenset((bone, parent))
            if pair in pinned and pinned[pair] != parent:
                raise SettingsError(f"{settings_path}: {_table(bone)} parent: {_table(parent)} already makes "
                                    f"{parent!r} the child of {bone!r}; keep one of the two")
            pinned[pair] = parent
    return warnings


def parent_overrides(joints: dict, link_names) -> dict[tuple[int, int], int]:
    """``{(lo, hi): parent}`` link indices for segment(): the ``parent`` keys of the specs."""
    index = {n: i for i, n in enumerate(link_names)}
    out = {}
    for bone, spec in joints.items():
        if spec.parent is None or bone not in index or spec.parent not in index:
            continue
        a, b = index[bone], index[spec.parent]
        out[(min(a, b), max(a, b))] = b
    return out


def check_parent_overrides(settings_path: str, joints: dict, mesh, seg) -> None:
    """Each ``parent`` key must name the other link of a transition, ambiguous or already its parent."""
    names = list(mesh.link_names)
    for bone, spec in joints.items():
        parent = getattr(spec, "parent", None)
        if parent is None:
            continue
        pair = {names.index(bone), names.index(parent)}
        t = next((t for t in seg.transitions if {t.parent, t.child} == pair), None)
        where = f"{settings_path}: {_table(bone)} parent"
        if t is None:
            raise SettingsError(f"{where}: {bone!r} and {parent!r} share no transition")
        if names[t.parent] != parent:
            raise SettingsError(f"{where}: the transition {names[t.parent]} -> {names[t.child]} is not "
                                f"ambiguous ({names[t.parent]} is nearer the root); its order cannot change")


def unused_joint_settings(joints: dict, mesh, seg) -> list[str]:
    """Warnings for bones whose settings no kept transition uses (not a kept transition's child)."""
    names = list(mesh.link_names)
    out = []
    for bone in joints:
        ts = [t for t in seg.transitions if names[t.child] == bone]
        if any(t.kept for t in ts):
            continue
        if ts:
            t = ts[0]
            out.append(f"joint settings for {bone!r} unused: its transition {names[t.parent]} -> {bone} "
                       f"was filtered ({t.reason})")
        else:
            out.append(f"joint settings for {bone!r} unused: no transition has {bone!r} as its child link")
    return out


# ----------------------------------------------------------------------------
# writing
# ----------------------------------------------------------------------------


def _toml_str(s: str) -> str:
    """A TOML basic string (quoted, escaped)."""
    out = []
    for ch in str(s):
        if ch == "\\":
            out.append("\\\\")
        elif ch == '"':
            out.append('\\"')
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append({"\n": "\\n", "\t": "\\t", "\r": "\\r"}.get(ch, f"\\u{ord(ch):04X}"))
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, int):
        return str(v)
    return repr(float(v))


#: Values shown (commented out) for keys whose default is "unset".
_EXAMPLES = {"phi_a_deg": 10.0, "phi_b_deg": 5.0, "bumps": 0}


def _comment_block(lines: list[str], key: str, value, active: bool, width: int = 28) -> None:
    text = f"{key} = {_toml_value(value if value is not None else _EXAMPLES[key])}"
    if not active:
        text = "# " + text
    lines.append(f"{text:<{width}} # {KEYS[key][2]}")


def format_joint_settings(joints: list[dict], *, defaults: JointSpec | None = None, source: str = "") -> str:
    """A joint settings file listing every joint with its defaults, ready to edit.

    ``joints``: one dict per kept transition with ``child``, ``parent`` (bone
    names) and optionally ``ambiguous`` (bool), ``center`` and ``normal`` (mm).
    ``[defaults]`` carries ``defaults``' values; each joint's table has its
    keys commented out (so it follows ``[defaults]``): uncomment and edit.
    """
    d = defaults if defaults is not None else JointSpec()
    d.validate("defaults")
    lines = [
        "# sdfjoint joint settings (Bächer et al. 2012, §5.2 \"User-Intervention\")",
        f"# written by sdfjoint inspect{' from ' + source if source else ''}; use: sdfjoint carve CHARACTER "
        "--joints THIS_FILE -o OUT.stl",
        "#",
        "# [defaults] applies to every joint; a [joints.\"BONE\"] table (BONE = the joint's child link)",
        "# overrides it key by key. Angles are in degrees. The joint frame [a, n, f]: n points from the",
        "# parent link to the child, a hinge turns about a, frame_rotation_deg turns a and f about n.",
        "# Keys of the other joint type are ignored (gamma_* for a ball, beta_deg and phi_* for a hinge).",
        "",
        "[defaults]",
    ]
    for key in KEYS:
        if key == "parent":
            continue
        value = getattr(d, key)
        _comment_block(lines, key, value, active=value is not None)
    by_child: dict[str, list[dict]] = {}
    for j in joints:  # a link can be the child of more than one transition: one table for all
        by_child.setdefault(j["child"], []).append(j)
    for child, group in by_child.items():
        lines.append("")
        lines.append(_table(child))
        for j in group:
            desc = f"# transition {j['parent']} -> {j['child']}"
            if j.get("center") is not None:
                desc += ", centre (" + ", ".join(f"{x:.2f}" for x in j["center"]) + ") mm"
            if j.get("normal") is not None:
                desc += ", n (" + ", ".join(f"{x:.3f}" for x in j["normal"]) + ")"
            lines.append(desc)
        if len(group) > 1:
            lines.append(f"# {child} is the child link of {len(group)} transitions: these settings apply to each")
        j = next((g for g in group if g.get("ambiguous")), group[0])
        for key in KEYS:
            if key == "parent":
                if j.get("ambiguous") and len(group) == 1:
                    lines.append(f"# {j['parent']} and {j['child']} are at the same depth of the bone tree: "
                                 "the order was drawn by --seed. To turn it round, delete this")
                    lines.append(f"# table and write parent = {_toml_str(j['child'])} in "
                                 f"[joints.{_toml_str(j['parent'])}].")
                    _comment_block(lines, key, j["parent"], active=True)
                continue
            _comment_block(lines, key, getattr(d, key), active=False)
    return "\n".join(lines) + "\n"


def write_joint_settings(path: str | os.PathLike, joints: list[dict], *, defaults: JointSpec | None = None,
                         source: str = "") -> Path:
    """Write :func:`format_joint_settings` to ``path`` atomically."""
    from ..io.atomic import write_bytes_atomic

    p = Path(path)
    if p.suffix.lower() != ".toml":
        raise SettingsError(f"joint settings file must end in .toml, got '{p.name}'")
    if not p.parent.exists() and str(p.parent) not in ("", "."):
        raise SettingsError(f"output folder {p.parent} does not exist")
    write_bytes_atomic(p, format_joint_settings(joints, defaults=defaults, source=source).encode("utf-8"))
    return p


# ----------------------------------------------------------------------------
# the carve's side (pipeline.CarveSettings)
# ----------------------------------------------------------------------------


def default_spec(settings) -> JointSpec:
    """The spec of a joint the settings file does not list: ``[defaults]`` over ``--range``."""
    if settings.default_joint is not None:
        return settings.default_joint
    return JointSpec(beta_deg=settings.opening_range_deg)


def validate_joint_specs(settings) -> list[str]:
    """Check a carve's joint specs before any work; SettingsError naming the file and bone.

    Returns warnings (features asked for that this build does not make yet).
    """
    src = settings.joints_file or "joint settings"
    specs = [("[defaults]", default_spec(settings))] + [(_table(b), s) for b, s in settings.joints.items()]
    warnings = []
    for where, spec in specs:
        if not isinstance(spec, JointSpec):
            raise SettingsError(f"{src}: {where}: expected a JointSpec, got {type(spec).__name__}")
        spec.validate(f"{src}: {where}")
    return warnings


def check_joint_settings(settings, mesh, seg, warnings: list[str]):
    """Check the joint settings against the loaded character (before ``seg``) or its transitions.

    With ``seg=None`` (after loading): bone names must exist (SettingsError with
    close matches); returns the link-order overrides for
    :func:`~sdfjoint.rig.segment.segment`. With a segmentation: the ``parent`` keys
    must fit their transitions; settings no kept transition uses are appended to
    ``warnings``.
    """
    if not settings.joints:
        return {}
    src = settings.joints_file or "joint settings"
    if seg is None:
        warnings.extend(check_bones(src, settings.joints, mesh.link_names))
        return parent_overrides(settings.joints, mesh.link_names)
    check_parent_overrides(src, settings.joints, mesh, seg)
    warnings.extend(unused_joint_settings(settings.joints, mesh, seg))
    return {}


def joint_settings_report(settings) -> dict:
    """The joint settings a carve used (§5.2): file, defaults, and each bone's spec (the report's entry)."""
    dflt = default_spec(settings)
    return {"file": settings.joints_file, "defaults": dflt.values(),
            "joints": {b: s.values() for b, s in settings.joints.items()}}
