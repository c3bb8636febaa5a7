"""Robot model: a Pinocchio model plus what the manipulability needs to know about its joints.

A :class:`RobotModel` knows, for every movable joint, where it sits in ``q`` (size nq) and ``v``
(size nv), which velocity DoF are actuated (the selection ``B`` of the specification: every DoF
except the free-flyer and joints declared passive) and the effort limit of each actuated DoF
(N m for revolute joints, N for prismatic ones).
"""

from __future__ import annotations

import codecs
import contextlib
import logging
import math
import numbers
import os
import re
import sys
import tempfile
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, Sequence, Union

import numpy as np
import pinocchio as pin

from ..exceptions import (
    ConfigurationError,
    ModelError,
    PlaceholderLimitWarning,
    TorqueLimitError,
    UnknownFrameError,
    UnknownJointError,
)
from .files import read_regular_file

LOG = logging.getLogger(__name__)

#: Effort limits at or above this (N m or N) are taken for URDF placeholders (Solo12 says 1000).
PLACEHOLDER_EFFORT = 1000.0
#: Effort limits above this (N m or N) are refused where limits are used (:meth:`RobotModel.torque_limits`):
#: a million times the strongest joint of example-robot-data (5e4), and far from where the matrices
#: overflow (the ellipsoid's ``Jtau diag(tau_max^2) Jtau^T`` near 1e154 N m, the zonotope's volume, a cube
#: of generators, near 1e100): an effort of 1e300 gave radii 0, an area NaN and then a bare ValueError.
MAX_EFFORT_LIMIT = 1e12
#: Effort limits more than this times the smallest of the model's are refused too (:meth:`RobotModel.torque_limits`):
#: beside one such joint the others' generators of the torque-limit zonotope fall below its tolerance (1e-9 of
#: the longest, for columns of ``Jtau`` hundreds of times apart) and are dropped, and the ellipsoid's small
#: radii below round-off: one joint at 1e8 N m beside Talos's 1 to 300 lost 0.1 % of the volume, at 1e12 the
#: zonotope was a segment (rank 1, volume 0). Example-robot-data's limits span at most 300 (Talos, 1 to 300 N m).
MAX_LIMIT_SPREAD = 1e6

UrdfSource = Union[str, bytes, Path]

_FLOAT64 = np.dtype(np.float64)  # builtin dtypes are singletons: an identity test is the fast one
_isfinite = math.isfinite
_isNormalized = pin.isNormalized  # (bound once: check_configuration is on the per-cycle path)

#: A string longer than this, or of several lines, is URDF text, never a file name.
_MAX_PATH = 4096

#: Bytes at most in a URDF file (64 MiB), far more than any needs (the largest of example-robot-data,
#: TIAGo dual, is 0.2 MB; meshes are files of their own): /dev/zero or a log named by mistake would
#: otherwise be read until the memory runs out.
MAX_URDF_FILE_BYTES = 64 * 2**20


@dataclass(frozen=True)
class JointInfo:
    """One movable joint of the model and its place in ``q`` and ``v``.

    ``continuous`` joints (URDF ``continuous``) take two configuration values in Pinocchio,
    ``(cos(angle), sin(angle))``, for one velocity DoF.
    """

    name: str
    joint_id: int
    type: str
    idx_q: int
    nq: int
    idx_v: int
    nv: int
    actuated: bool

    @property
    def q_slice(self) -> slice:
        return slice(self.idx_q, self.idx_q + self.nq)

    @property
    def v_slice(self) -> slice:
        return slice(self.idx_v, self.idx_v + self.nv)

    @property
    def continuous(self) -> bool:
        return self.nq == 2 and self.nv == 1

    @property
    def single_dof(self) -> bool:
        """True for joints a ``sensor_msgs/JointState`` entry describes (revolute, prismatic, continuous)."""
        return self.nv == 1


def _quoted(text: str, limit: int = 60) -> str:
    """``text`` for a message: at most ``limit`` characters, repr-quoted."""
    return repr(text[:limit]) + (" ..." if len(text) > limit else "")


_DECLARATION = re.compile(r"""^(\s*<\?xml\b[^>]*?\bencoding\s*=\s*)(["'])([A-Za-z0-9._-]+)\2""")
_BOMS = ((codecs.BOM_UTF32_LE, "utf-32"), (codecs.BOM_UTF32_BE, "utf-32"), (codecs.BOM_UTF8, "utf-8-sig"),
         (codecs.BOM_UTF16_LE, "utf-16"), (codecs.BOM_UTF16_BE, "utf-16"))


def _normalized_xml(text: str) -> str:
    """URDF text as Pinocchio and the XML parser take it: no BOM, and an XML declaration that
    names another encoding than UTF-8 made to say UTF-8 (the text is handed on as UTF-8)."""
    text = text.lstrip("\ufeff")
    match = _DECLARATION.match(text)
    if match and match.group(3).lower().replace("_", "-") not in ("utf-8", "utf8"):
        text = f"{match.group(1)}{match.group(2)}UTF-8{match.group(2)}{text[match.end():]}"
    return text


def decode_urdf(data: bytes, name: str = "URDF") -> str:
    """The text of URDF bytes, decoded as XML says: a byte-order mark, else the encoding of the
    XML declaration, else UTF-8. :raises ModelError: binary data, bytes that are not text in that
    encoding, an unknown encoding."""
    encoding = None
    for bom, codec in _BOMS:
        if data.startswith(bom):
            encoding = codec
            break
    if encoding is None:
        if b"\x00" in data[:4096]:
            raise ModelError(f"{name} is binary data, not a URDF (XML text)")
        match = _DECLARATION.match(data[:512].decode("latin-1"))
        encoding = match.group(3) if match else "utf-8"
    try:
        text = data.decode(encoding)
    except LookupError:
        raise ModelError(f"{name} declares an unknown encoding '{encoding}'") from None
    except UnicodeDecodeError as exc:
        raise ModelError(f"{name} is not {encoding} text (byte {exc.start}: {data[exc.start:exc.start + 1]!r}); "
                         f"declare its encoding in <?xml ... encoding=...?>") from None
    return _normalized_xml(text)


def read_urdf_text(source: UrdfSource) -> str:
    """The URDF text of ``source``: a file path (``str`` or ``os.PathLike``), the XML text itself
    (a ``str`` starting with ``<``, or ``bytes``). Files are decoded as XML says (:func:`decode_urdf`).

    :raises ModelError: an unreadable file, one that is not a regular file (a folder, a device such as
        /dev/zero, a FIFO) or is over :data:`MAX_URDF_FILE_BYTES`, a file or string that is not URDF
        text, a string that is neither XML nor a plausible file name; the message names the file
        (shortened for a string).
    """
    if isinstance(source, (bytes, bytearray, memoryview)):
        return decode_urdf(bytes(source))
    if isinstance(source, str):
        stripped = source.lstrip("\ufeff \t\r\n")
        if stripped.startswith("<"):
            return _normalized_xml(stripped)
        if "\n" in source or "\x00" in source or len(source) > _MAX_PATH or not source.strip():
            raise ModelError(f"URDF string is neither XML (it does not start with '<') nor a file name: "
                             f"{_quoted(source)}")
        path = Path(source)
    elif isinstance(source, os.PathLike):
        path = Path(os.fspath(source))
    else:
        raise ModelError(f"URDF source must be a path or an XML string, not {type(source).__name__}")
    data = read_regular_file(path, "URDF file", ModelError, MAX_URDF_FILE_BYTES)
    text = decode_urdf(data, f"URDF file '{path}'")
    if not text.lstrip().startswith("<"):
        raise ModelError(f"URDF file '{path}' is not XML (it starts with {_quoted(text.lstrip(), 30)}); "
                         f"a URDF file is expected")
    return text


@contextlib.contextmanager
def _captured_stderr(lines: list):
    """Collect what C++ code (urdfdom) writes to the process's stderr meanwhile into ``lines``.
    Where the descriptor cannot be redirected, nothing is collected."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):
        yield
        return
    with tempfile.TemporaryFile() as capture:
        os.dup2(capture.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            capture.seek(0)
            lines.extend(capture.read().decode("utf-8", "replace").splitlines())


def _build_model(xml: str, floating_base: bool, name: str) -> pin.Model:
    """Pinocchio's model of the URDF text; urdfdom's own messages (its ``Error:`` lines on stderr)
    become one line of the :class:`ModelError`, and its other output goes on to stderr."""
    output: list = []
    try:
        with _captured_stderr(output):
            if floating_base:
                return pin.buildModelFromXML(xml, pin.JointModelFreeFlyer())
            return pin.buildModelFromXML(xml)
    except (RuntimeError, ValueError) as exc:
        errors = [line.strip() for line in output if line.strip()]
        urdfdom = [line.split(":", 1)[1].strip() for line in errors if line.startswith("Error:")]
        reason = "; ".join(urdfdom) or " ".join(str(exc).split())
        where = _position_of(xml, reason)
        raise ModelError(f"{name}{where}: Pinocchio cannot build a model from it: {reason}") from exc
    finally:
        other = [line for line in output if line.strip() and not line.startswith(("Error:", "         at line"))]
        if other and sys.stderr is not None:  # what else it said goes on to stderr
            print("\n".join(other), file=sys.stderr)


def _position_of(xml: str, reason: str) -> str:
    """`` line N`` of the first element urdfdom's message names (``[name]``), when it is in the text."""
    for name in re.findall(r"\[([^\[\]]+)\]", reason):
        match = re.search(r"""<\w+\s[^>]*\bname\s*=\s*["']""" + re.escape(name) + r"""["']""", xml)
        if match:
            return f" line {xml.count(chr(10), 0, match.start()) + 1}"
    return ""


def _parse_urdf(xml: str, name: str = "URDF") -> tuple[str, dict[str, float | None], str]:
    """Robot name, ``{joint: effort or None}`` and root link, read from the URDF text itself.

    Read here rather than from ``model.effortLimit`` because Pinocchio versions differ in what they
    store for a joint without ``<limit>`` (0, inf or DBL_MAX), and we must tell "missing" apart.
    """
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise ModelError(f"{name} is not well-formed XML: {exc}") from exc
    if root.tag != "robot":
        raise ModelError(f"{name}: the root element must be <robot>, found <{root.tag}>")
    efforts: dict[str, float | None] = {}
    # Only the robot's own joints: <transmission> blocks also hold <joint name=...> elements.
    for joint in root.findall("joint"):
        joint_name = joint.get("name")
        if joint_name is None:
            continue
        limit = joint.find("limit")
        effort = None if limit is None else limit.get("effort")
        try:
            efforts[joint_name] = None if effort is None else float(effort)
        except ValueError:
            efforts[joint_name] = math.nan
    children = {c.get("link") for j in root.findall("joint") for c in j.findall("child")}
    roots = [link.get("name") for link in root.findall("link") if link.get("name") not in children]
    return root.get("name", ""), efforts, ((roots[0] or "") if roots else "")  # (a link without a name: none)


def real_array(values, name: str, error=ConfigurationError) -> np.ndarray:
    """``values`` as a float array; :raises error: naming ``name`` for anything that is not real
    numbers (complex, strings, booleans, objects, ragged lists)."""
    try:
        arr = np.asarray(values)
    except (ValueError, TypeError) as exc:
        raise error(f"{name} must be an array of real numbers: {exc}") from None
    kind = arr.dtype.kind
    if kind in "iuf":
        return arr.astype(float)
    if kind == "O":
        try:
            if all(isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_)) for x in arr.flat):
                return arr.astype(float)
        except (ValueError, TypeError, OverflowError):
            pass
    what = {"c": "complex numbers", "b": "booleans", "U": "strings", "S": "bytes",
            "O": "objects other than real numbers"}
    raise error(f"{name} must be an array of real numbers, got {what.get(kind, arr.dtype.name)}: {_short(values)}")


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _flag(value, name: str) -> bool:
    """A true/false argument: a bool (``"false"`` is not one)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise ModelError(f"{name} must be True or False, got {_short(value)}")


def _names(value, name: str) -> tuple:
    """A list of names; one name alone is taken as a list of one (not as its characters)."""
    if isinstance(value, str):
        return (value,) if value else ()
    try:
        names = tuple(value)
    except TypeError:
        raise ModelError(f"{name} must be a name or a list of names, got {_short(value)}") from None
    bad = [n for n in names if not isinstance(n, str)]
    if bad:
        raise ModelError(f"{name} must be names (strings), got {_short(bad[0])}")
    return names


def _require_finite(x: np.ndarray, ones: np.ndarray, name: str) -> None:
    """The sum (a dot product with ones, the cheapest numpy call) is the finiteness test: NaN or
    inf for any NaN or inf, without a warning (unlike ``x @ x``, it overflows only for values near
    the largest float, which the element-wise test then finds finite); the element-wise test names
    the culprit."""
    if not math.isfinite(x.dot(ones)):
        bad = np.flatnonzero(~np.isfinite(x)).tolist()
        if bad:
            raise ConfigurationError(f"{name} has non-finite entries at indices {bad}")


class RobotModel:
    """A Pinocchio model with joint bookkeeping, actuation selection and effort limits.

    Build it with :meth:`from_urdf`. Attributes:

    - ``model``: the ``pinocchio.Model`` (gravity ``model.gravity``, default -9.81 m/s^2 along z).
    - ``floating_base``: whether the first joint is a free-flyer (6 unactuated DoF first in ``v``).
    - ``joints``: the movable joints (free-flyer excluded), in Pinocchio order.
    - ``actuated_dofs``: indices in ``v`` of the actuated DoF, the columns ``B`` selects (size k).
    - ``effort_limits``: effort limit of each actuated DoF (size k), NaN where none is known; read-only
      (:meth:`set_effort_limits` makes a new array).
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        floating_base: bool,
        passive_joints: Iterable[str] = (),
        urdf_efforts: Mapping[str, float | None] | None = None,
        effort_limits: Mapping[str, float] | None = None,
        name: str = "",
        root_link: str = "",
    ):
        self.model = model
        #: The URDF's root link (the base link of a legged robot): the default output frame.
        self.root_link = root_link or (model.frames[1].name if len(model.frames) > 1 else "world")
        self.floating_base = _flag(floating_base, "floating_base")
        self.name = name or model.name
        passive = _names(passive_joints, "passive_joints")
        first = 2 if floating_base else 1
        movable = [model.names[i] for i in range(first, model.njoints)]
        for joint_name in passive:
            if joint_name not in movable:
                raise UnknownJointError(joint_name, movable)
        joints = []
        for jid in range(first, model.njoints):
            jm = model.joints[jid]
            joints.append(
                JointInfo(
                    name=model.names[jid],
                    joint_id=jid,
                    type=jm.shortname(),
                    idx_q=jm.idx_q,
                    nq=jm.nq,
                    idx_v=jm.idx_v,
                    nv=jm.nv,
                    actuated=model.names[jid] not in passive,
                )
            )
        self.joints: tuple[JointInfo, ...] = tuple(joints)
        _require_mass(model, self.joints)
        self.passive_joints = passive
        self._by_name = {j.name: j for j in self.joints}
        self.actuated_dofs = np.array(
            [j.idx_v + i for j in self.joints if j.actuated for i in range(j.nv)], dtype=int
        )
        self.actuated_names: tuple[str, ...] = tuple(
            j.name if j.nv == 1 else f"{j.name}[{i}]" for j in self.joints if j.actuated for i in range(j.nv)
        )
        self._urdf_efforts = dict(urdf_efforts or {})
        self.effort_limits = np.full(len(self.actuated_dofs), np.nan)
        self.set_effort_limits(effort_limits or {})
        # Joints whose configuration lives on a manifold (free-flyer quaternion, continuous
        # joints' (cos, sin)) must be normalised before Pinocchio uses q.
        self.needs_normalization = model.nq != model.nv
        self._q_shape, self._v_shape = (model.nq,), (model.nv,)
        self._ones_q, self._ones_v = np.ones(model.nq), np.ones(model.nv)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        urdf: UrdfSource,
        floating_base: bool = True,
        passive_joints: Sequence[str] = (),
        effort_limits: Mapping[str, float] | None = None,
        gravity: Sequence[float] | None = None,
    ) -> "RobotModel":
        """Load a model from a URDF file path or XML string.

        :param urdf: path (``str`` or ``Path``) or the URDF XML itself (a string starting with ``<``).
        :param floating_base: add a free-flyer root joint (legged robots) or keep the root fixed.
        :param passive_joints: names of joints that have no actuator (excluded from ``B``).
        :param effort_limits: ``{joint: limit}`` overrides of the URDF effort limits (N m or N).
        :param gravity: world gravity vector in m/s^2; default ``(0, 0, -9.81)``.
        """
        floating_base = _flag(floating_base, "floating_base")
        xml = read_urdf_text(urdf)
        name = "URDF"
        is_text = isinstance(urdf, str) and urdf.lstrip("\ufeff \t\r\n").startswith("<")
        if isinstance(urdf, os.PathLike) or (isinstance(urdf, str) and not is_text):
            name = f"URDF file '{os.fspath(urdf)}'"
        g = None
        if gravity is not None:
            g = real_array(gravity, "gravity", ModelError)
            if g.shape != (3,) or not np.all(np.isfinite(g)):
                raise ModelError(f"gravity must be 3 finite numbers, got {gravity!r}")
        robot_name, urdf_efforts, root_link = _parse_urdf(xml, name)
        model = _build_model(xml, floating_base, name)
        if g is not None:
            model.gravity.linear = g
        return cls(
            model,
            floating_base=floating_base,
            passive_joints=passive_joints,
            urdf_efforts=urdf_efforts,
            effort_limits=effort_limits,
            name=robot_name,
            root_link=root_link,
        )

    # ------------------------------------------------------------------ sizes and names
    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def num_actuated(self) -> int:
        """k, the number of actuated DoF (columns of ``Jtau``)."""
        return len(self.actuated_dofs)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def joint(self, name: str) -> JointInfo:
        try:
            return self._by_name[name]
        except (KeyError, TypeError):  # TypeError: not even hashable
            raise UnknownJointError(name if isinstance(name, str) else repr(name), list(self._by_name)) from None

    def has_frame(self, name: str) -> bool:
        return isinstance(name, str) and self.model.existFrame(name)

    def frame_id(self, name: str) -> int:
        if not self.has_frame(name):
            raise UnknownFrameError(name if isinstance(name, str) else repr(name))
        return self.model.getFrameId(name)

    # ------------------------------------------------------------------ effort limits
    def set_effort_limits(self, overrides: Mapping[str, float]) -> None:
        """Recompute ``effort_limits`` from the URDF values and ``{joint: limit}`` overrides.

        :raises ModelError: not a mapping, a value that is not a real number, a passive joint;
            :class:`UnknownJointError` for an unknown joint.
        """
        if not isinstance(overrides, Mapping):
            raise ModelError(f"effort_limits must be a mapping {{joint: limit}}, not {type(overrides).__name__}")
        for joint_name, value in overrides.items():
            if not isinstance(joint_name, str):
                raise ModelError(f"effort_limits: joint names must be strings, got {joint_name!r}")
            joint = self.joint(joint_name)
            if not joint.actuated:
                raise ModelError(f"effort limit given for passive joint '{joint_name}'")
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ModelError(f"effort limit of joint '{joint_name}' must be a real number (N m or N), "
                                 f"got {value!r}")
        limits = []
        for j in self.joints:
            if not j.actuated:
                continue
            limit = overrides[j.name] if j.name in overrides else self._urdf_efforts.get(j.name)
            limits.extend([math.nan if limit is None else float(limit)] * j.nv)
        effort_limits = np.array(limits, dtype=float)
        # Read-only: a change is a new array (this method), so that a result keeps the limits it was
        # computed with by holding the array, and the analyzer sees a change by an identity test.
        effort_limits.flags.writeable = False
        self.effort_limits = effort_limits
        self.effort_overrides = dict(overrides)

    def torque_limits(self, effort_limits: np.ndarray | None = None) -> np.ndarray:
        """Effort limit of every actuated DoF (size k, N m or N), checked.

        :param effort_limits: the limits to check, as :attr:`effort_limits` holds them (an earlier value of it:
            what an evaluation captured); default the model's own now.
        :raises TorqueLimitError: naming every joint whose limit is missing, zero, negative, not finite,
            above :data:`MAX_EFFORT_LIMIT` or above :data:`MAX_LIMIT_SPREAD` times the smallest. Warns
            (:class:`PlaceholderLimitWarning`) when limits look like URDF placeholders.
        """
        limits = self.effort_limits if effort_limits is None else effort_limits
        bad = [
            (name, None if math.isnan(value) and self._urdf_efforts.get(name.split("[")[0]) is None else value)
            for name, value in zip(self.actuated_names, limits.tolist())
            if not 0.0 < value <= MAX_EFFORT_LIMIT  # (False for NaN)
        ]
        if bad:
            raise TorqueLimitError(bad, maximum=MAX_EFFORT_LIMIT)
        if limits.size:
            ceiling = MAX_LIMIT_SPREAD * float(limits.min())
            wide = [(name, value) for name, value in zip(self.actuated_names, limits.tolist()) if value > ceiling]
            if wide:
                raise TorqueLimitError(wide, maximum=ceiling, why=(
                    f", within {MAX_LIMIT_SPREAD:g} times the smallest ({float(limits.min()):g}): beyond it the other "
                    f"joints' torques are lost to round-off beside it and the sets lose their width"))
        placeholders = [n for n, value in zip(self.actuated_names, limits.tolist())
                        if value >= PLACEHOLDER_EFFORT and n.split("[")[0] not in self.effort_overrides]
        if placeholders:
            message = (
                f"{len(placeholders)} of {len(limits)} effort limits are >= {PLACEHOLDER_EFFORT:g} "
                f"({', '.join(placeholders[:4])}{' ...' if len(placeholders) > 4 else ''}): they look like URDF "
                f"placeholders, not actuator limits; give real ones as effort_limits overrides"
            )
            LOG.warning(message)
            warnings.warn(message, PlaceholderLimitWarning, stacklevel=3)
        return limits.copy()

    # ------------------------------------------------------------------ configurations
    def neutral(self) -> np.ndarray:
        """Pinocchio's neutral configuration (base at the origin, level; joints at zero)."""
        return pin.neutral(self.model)

    def random_configuration(self, rng: np.random.Generator, joint_range: float = math.pi) -> np.ndarray:
        """A random ``q``: joints uniform within their URDF limits (clipped to +-joint_range),
        a random base position in the unit cube and a uniformly random base orientation."""
        q = self.neutral()
        lo = np.maximum(self.model.lowerPositionLimit, -joint_range)
        hi = np.minimum(self.model.upperPositionLimit, joint_range)
        for j in self.joints:
            if j.continuous:
                angle = rng.uniform(-math.pi, math.pi)
                q[j.idx_q:j.idx_q + 2] = (math.cos(angle), math.sin(angle))
            elif j.nq == j.nv:
                s = j.q_slice
                q[s] = rng.uniform(lo[s], hi[s])
        if self.floating_base:
            q[:3] = rng.uniform(-1.0, 1.0, 3)
            quat = rng.normal(size=4)
            q[3:7] = quat / np.linalg.norm(quat)
        return q

    def check_configuration(self, q, v=None) -> tuple[np.ndarray, np.ndarray]:
        """Validate sizes and finiteness; return ``(q, v)`` as float arrays (``v`` zero if None).

        Unit quaternions and continuous joints' (cos, sin) pairs are renormalised (a copy).
        :raises ConfigurationError: wrong length, NaN or inf, or a zero quaternion.
        """
        if type(q) is np.ndarray and q.dtype is _FLOAT64:
            q = q.copy()  # the result keeps the q it was computed at
        else:
            q = real_array(q, "q", ConfigurationError).copy()
        if q.shape != self._q_shape:
            raise ConfigurationError(f"q must have shape ({self.nq},), got {q.shape}")
        # (the finiteness tests inlined, _require_finite's sum: a call less on the per-cycle path)
        if not _isfinite(q.dot(self._ones_q)):
            _require_finite(q, self._ones_q, "q")
        if self.needs_normalization and not _isNormalized(self.model, q, 1e-10):
            q = pin.normalize(self.model, q)
            if not _isNormalized(self.model, q, 1e-6):
                raise ConfigurationError("q has a zero quaternion or (cos, sin) pair that cannot be normalised")
        if v is None:
            return q, np.zeros(self.nv)
        if type(v) is not np.ndarray or v.dtype is not _FLOAT64:
            v = real_array(v, "v", ConfigurationError)
        if v.shape != self._v_shape:
            raise ConfigurationError(f"v must have shape ({self.nv},), got {v.shape}")
        if not _isfinite(v.dot(self._ones_v)):
            _require_finite(v, self._ones_v, "v")
        return q, v

    def __repr__(self) -> str:
        base = "floating" if self.floating_base else "fixed"
        return f"RobotModel('{self.name}', {base} base, nq={self.nq}, nv={self.nv}, actuated={self.num_actuated})"


def _require_mass(model: pin.Model, joints: tuple[JointInfo, ...]) -> None:
    """Refuse a model with a DoF that moves no mass (its links, and those after it, without inertia about
    its motion, and no armature): the mass matrix ``M`` is then singular at every configuration, and no
    ellipsoid exists (``M^-1`` is in every equation). Checked on ``M``'s diagonal at the neutral
    configuration, relative to its largest entry.

    :raises ModelError: naming the joints.
    """
    if model.nv == 0:
        return
    diagonal = pin.crba(model, model.createData(), pin.neutral(model)).diagonal()
    floor = 1e-12 * float(diagonal.max())
    massless = [j.name for j in joints if not np.all(diagonal[j.idx_v:j.idx_v + j.nv] > floor)]
    if massless:
        raise ModelError(
            f"joint{'s' if len(massless) > 1 else ''} {', '.join(massless)} move{'' if len(massless) > 1 else 's'} no "
            f"mass (no inertia about {'their' if len(massless) > 1 else 'its'} motion in the links after it, no "
            f"armature): the mass matrix is singular and no ellipsoid exists; give the links it moves their "
            f"<inertial> in the URDF, or make the joint fixed")
