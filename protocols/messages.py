"""Message types of the fleet bus and their MessagePack codec, with validation on receipt.

Every message is one MessagePack map::

    {"v": SCHEMA_VERSION, "kind": "nav", "sender": "sim", "seq": 17, "stamp_ns": 5000000000,
     "body": {...}}

``stamp_ns`` is integer nanoseconds of simulation time. Arrays travel as maps
``{"dtype": "<f8", "shape": [n, 3], "data": <bytes>}`` (little-endian float64, float32 or
int64) so that a generic msgpack decoder still shows their shape. :func:`decode` checks the
schema version, the kind, every field's type, finiteness, range and size, and refuses unknown
fields; what fails raises :class:`MessageRejected` (never anything else) so a receiver can count
it and carry on.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields
from typing import Any, ClassVar

import msgpack
import numpy as np

from protocols.errors import MessageRejected, ProtocolError  # noqa: F401  (re-exported)
from protocols.vehicles import VehicleKind

SCHEMA_VERSION = 1
MAX_PAYLOAD = 64 * 1024 * 1024          # bytes: a forecast of 4 M float32 values fits
MAX_ARRAY = 8 * 1024 * 1024             # elements of one array
MAX_TEXT = 256                          # characters of an id, a mode or an event detail
MAX_NS = 2 ** 62                        # about 146 years of sim time
_DTYPES = {"<f8": np.float64, "<f4": np.float32, "<i8": np.int64}


# ---- field specifications --------------------------------------------------------------------

@dataclass(frozen=True)
class Spec:
    """What one body field must be.

    Attributes
    ----------
    kind : str
        ``text``, ``int``, ``float``, ``bool``, ``array`` or ``texts`` (a list of text).
    lo, hi : float, optional
        Bounds of a number and of every element of an array.
    shape : tuple
        An array's shape: fixed sizes, or None for any size (capped by ``max_len``).
    max_len : int
        Most elements of an array, or entries of a list of text.
    choices : tuple of str, optional
        The values a text may take.
    dtype : str
        An array's wire dtype: ``<f8``, ``<f4`` or ``<i8``.
    """

    kind: str
    lo: float | None = None
    hi: float | None = None
    shape: tuple[int | None, ...] = ()
    max_len: int = MAX_ARRAY
    choices: tuple[str, ...] | None = None
    dtype: str = "<f8"


def _check_number(name: str, value: Any, spec: Spec) -> float | int:
    if spec.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise MessageRejected(f"{name}: expected an integer, got {type(value).__name__}")
    else:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise MessageRejected(f"{name}: expected a number, got {type(value).__name__}")
        value = float(value)
        if not math.isfinite(value):
            raise MessageRejected(f"{name}: not finite ({value})")
    if spec.lo is not None and value < spec.lo:
        raise MessageRejected(f"{name}: {value} below {spec.lo}")
    if spec.hi is not None and value > spec.hi:
        raise MessageRejected(f"{name}: {value} above {spec.hi}")
    return value


def _check_text(name: str, value: Any, spec: Spec) -> str:
    if not isinstance(value, str):
        raise MessageRejected(f"{name}: expected text, got {type(value).__name__}")
    if len(value) > MAX_TEXT:
        raise MessageRejected(f"{name}: text longer than {MAX_TEXT} characters")
    if spec.choices is not None and value not in spec.choices:
        raise MessageRejected(f"{name}: {value!r} is not one of {', '.join(spec.choices)}")
    return value


def _check_array(name: str, value: Any, spec: Spec) -> np.ndarray:
    if not isinstance(value, dict) or set(value) != {"dtype", "shape", "data"}:
        raise MessageRejected(f"{name}: expected an array map with dtype, shape and data")
    dtype, shape, data = value["dtype"], value["shape"], value["data"]
    if dtype not in _DTYPES or (spec.dtype == "<i8") != (dtype == "<i8"):
        raise MessageRejected(f"{name}: dtype {dtype!r} not allowed here")
    if (not isinstance(shape, list) or len(shape) != len(spec.shape)
            or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape)):
        raise MessageRejected(f"{name}: shape {shape!r} does not have {len(spec.shape)} dimensions")
    for n, want in zip(shape, spec.shape, strict=True):
        if want is not None and n != want:
            raise MessageRejected(f"{name}: shape {shape} does not match {list(spec.shape)}")
    count = math.prod(shape)
    if count > spec.max_len:
        raise MessageRejected(f"{name}: {count} elements exceed the limit of {spec.max_len}")
    if not isinstance(data, bytes) or len(data) != count * np.dtype(_DTYPES[dtype]).itemsize:
        raise MessageRejected(f"{name}: data does not hold {count} values of {dtype}")
    array = np.frombuffer(data, dtype=_DTYPES[dtype]).reshape(shape)
    if dtype != "<i8" and not np.all(np.isfinite(array)):
        raise MessageRejected(f"{name}: holds non-finite values")
    if count and spec.lo is not None and array.min() < spec.lo:
        raise MessageRejected(f"{name}: values below {spec.lo}")
    if count and spec.hi is not None and array.max() > spec.hi:
        raise MessageRejected(f"{name}: values above {spec.hi}")
    return array


def _check(name: str, value: Any, spec: Spec) -> Any:
    if spec.kind in ("int", "float"):
        return _check_number(name, value, spec)
    if spec.kind == "text":
        return _check_text(name, value, spec)
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise MessageRejected(f"{name}: expected true or false, got {type(value).__name__}")
        return value
    if spec.kind == "texts":
        if not isinstance(value, list) or len(value) > spec.max_len:
            raise MessageRejected(f"{name}: expected a list of at most {spec.max_len} texts")
        return tuple(_check_text(f"{name}[{i}]", v, spec) for i, v in enumerate(value))
    return _check_array(name, value, spec)


def _pack_array(a: np.ndarray, dtype: str) -> dict:
    a = np.ascontiguousarray(a, dtype=_DTYPES[dtype])
    return {"dtype": dtype, "shape": list(a.shape), "data": a.tobytes()}


# ---- messages --------------------------------------------------------------------------------

ID = Spec("text")
VEC3 = Spec("array", -1e9, 1e9, (3,))
STAMP_NS = Spec("int", 0, MAX_NS)
MODES = ("idle", "surveying", "waiting-plan", "following", "holding", "surfacing", "arrived",
         "lost-link")
KINDS = tuple(VehicleKind)
EVENTS = ("vehicle-joined", "vehicle-lost", "replanned", "recovery-request", "arrived",
          "mission-complete", "leader", "plan-rejected")


@dataclass(frozen=True, eq=False)
class Message:
    """Base of every message: a frozen dataclass whose fields are the message body.

    Attributes
    ----------
    KIND : str
        The message kind in the header (class attribute).
    SPECS : dict of str to Spec
        What each body field must be (class attribute).
    """

    KIND: ClassVar[str] = ""
    SPECS: ClassVar[dict[str, Spec]] = {}

    def body(self) -> dict:
        """The body map to encode: arrays packed, numbers as Python int or float."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            spec = self.SPECS[f.name]
            if spec.kind == "array":
                out[f.name] = _pack_array(value, spec.dtype)
            elif spec.kind == "texts":
                out[f.name] = list(value)
            elif spec.kind == "float":
                out[f.name] = float(value)
            elif spec.kind == "int":
                out[f.name] = int(value)
            else:
                out[f.name] = value
        return out


@dataclass(frozen=True, eq=False)
class NavSample(Message):
    """``sim/<id>/nav``: the vehicle's own navigation solution, from the simulator (its sensors).

    Attributes
    ----------
    vehicle : str
        The vehicle's id.
    tick : int
        The lockstep tick it belongs to.
    position, velocity : ndarray, shape (3,)
        Position (m) and velocity over ground (m/s).
    heading : float
        Water-referenced heading, rad from east, counter-clockwise.
    current : ndarray, shape (3,)
        The current measured at the vehicle (DVL-like), m/s.
    energy : float
        Energy used so far, sum V^3 K dt (5-9).
    speed_water : float
        Speed through the water, m/s.
    detections : bool
        An obstacle report of the same tick went out before it on ``sim/<id>/detections``:
        the agent answers the tick only once it has that report (whatever order the two
        arrive in).
    target : bool
        The moving target's report of the same tick went out before it on ``ocean/target``:
        the agent answers the tick only once it has that too.
    peers : tuple of str
        The other vehicles whose state reports the simulator held when it published this
        tick (in lockstep): the agent keeping apart answers the tick only once it holds, of each,
        the report stamped ``peer_stamps[i]`` and the plan that report names (or once it has
        waited ``AgentSettings.peer_wait`` wall seconds for them). Empty in old messages.
    peer_stamps : ndarray, shape (len(peers),), int64
        The stamp (sim ns) of each peer's newest state report the simulator held, all before
        this tick's.
    """

    KIND: ClassVar[str] = "nav"
    SPECS: ClassVar[dict[str, Spec]] = {
        "vehicle": ID, "tick": Spec("int", 0, MAX_NS), "position": VEC3, "velocity": VEC3,
        "heading": Spec("float", -10.0, 10.0), "current": VEC3,
        "energy": Spec("float", 0.0, 1e15), "speed_water": Spec("float", 0.0, 100.0),
        "detections": Spec("bool"), "target": Spec("bool"),
        "peers": Spec("texts", max_len=10_000),
        "peer_stamps": Spec("array", 0, MAX_NS, (None,), 10_000, dtype="<i8")}
    vehicle: str
    tick: int
    position: np.ndarray
    velocity: np.ndarray
    heading: float
    current: np.ndarray
    energy: float
    speed_water: float
    detections: bool = False
    target: bool = False
    peers: tuple[str, ...] = ()
    peer_stamps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def __post_init__(self) -> None:
        if len(self.peers) != len(self.peer_stamps):
            raise ValueError(f"{len(self.peers)} peers with {len(self.peer_stamps)} stamps")


@dataclass(frozen=True, eq=False)
class VehicleState(Message):
    """``fleet/<id>/state``: what a vehicle reports to the fleet at a fixed rate.

    Attributes
    ----------
    vehicle, kind : str
        The vehicle's id and kind (:data:`KINDS`).
    position, velocity : ndarray, shape (3,)
        m and m/s over ground.
    heading, speed_water, energy : float
        As in :class:`NavSample`.
    mode : str
        The agent's mode (:data:`MODES`).
    plan_epoch, plan_seq : int
        The (epoch, sequence) of the plan it follows; 0, 0 without one.
    arrived_ns : int
        When it arrived at the rendezvous point, sim ns; -1 until then.
    obstacles_reported : bool
        A report of what its sensor detected, stamped like this state, went out before it on
        ``fleet/<id>/obstacles``: the coordinator decides its round only once it has it.
    """

    KIND: ClassVar[str] = "state"
    SPECS: ClassVar[dict[str, Spec]] = {
        "vehicle": ID, "kind": Spec("text", choices=KINDS), "position": VEC3, "velocity": VEC3,
        "heading": Spec("float", -10.0, 10.0), "speed_water": Spec("float", 0.0, 100.0),
        "energy": Spec("float", 0.0, 1e15), "mode": Spec("text", choices=MODES),
        "plan_epoch": Spec("int", 0, MAX_NS), "plan_seq": Spec("int", 0, MAX_NS),
        "arrived_ns": Spec("int", -1, MAX_NS), "obstacles_reported": Spec("bool")}
    vehicle: str
    kind: str
    position: np.ndarray
    velocity: np.ndarray
    heading: float
    speed_water: float
    energy: float
    mode: str
    plan_epoch: int
    plan_seq: int
    arrived_ns: int = -1
    obstacles_reported: bool = False


@dataclass(frozen=True, eq=False)
class Command(Message):
    """``sim/<id>/command``: what the vehicle's actuators are to hold.

    Attributes
    ----------
    vehicle : str
        The vehicle's id.
    tick : int
        The lockstep tick it answers.
    water_velocity : ndarray, shape (3,)
        Water-referenced velocity, m/s.
    state : bool
        A state report of the same tick went out before it on ``fleet/<id>/state``: the
        simulator counts the tick answered only once it has that report too (the mission's
        end is decided on the states), whatever order the two arrive in.
    """

    KIND: ClassVar[str] = "command"
    SPECS: ClassVar[dict[str, Spec]] = {
        "vehicle": ID, "tick": Spec("int", 0, MAX_NS),
        "water_velocity": Spec("array", -100.0, 100.0, (3,)), "state": Spec("bool")}
    vehicle: str
    tick: int
    water_velocity: np.ndarray
    state: bool = False


@dataclass(frozen=True, eq=False)
class Plan(Message):
    """``fleet/<id>/plan``: the path one vehicle is to follow from ``valid_from_ns``.

    A receiver applies a plan only with a newer (epoch, sequence) than it holds.

    Attributes
    ----------
    vehicle, plan_id : str
        Whose plan, and the plan's name.
    epoch, sequence : int
        The coordinator's leadership term and the plan's number within it.
    valid_from_ns : int
        Sim time from which it holds.
    path : ndarray, shape (K, 3)
        Points to pass, m.
    times_ns : ndarray of int64, shape (K,)
        The sim time at which the vehicle is planned to pass each point.
    speed_mps : float
        Its planned water speed.
    rendezvous_point : ndarray, shape (3,)
        The fleet's meeting point, m.
    rendezvous_time_ns : int
        The fleet's meeting time, sim ns.
    fleet : tuple of str
        The vehicles of this plan.
    """

    KIND: ClassVar[str] = "plan"
    SPECS: ClassVar[dict[str, Spec]] = {
        "vehicle": ID, "plan_id": ID, "epoch": Spec("int", 0, MAX_NS),
        "sequence": Spec("int", 0, MAX_NS), "valid_from_ns": STAMP_NS,
        "path": Spec("array", -1e9, 1e9, (None, 3), 100_000),
        "times_ns": Spec("array", 0, MAX_NS, (None,), 100_000, dtype="<i8"),
        "speed_mps": Spec("float", 0.0, 100.0), "rendezvous_point": VEC3,
        "rendezvous_time_ns": STAMP_NS, "fleet": Spec("texts", max_len=1000)}
    vehicle: str
    plan_id: str
    epoch: int
    sequence: int
    valid_from_ns: int
    path: np.ndarray
    times_ns: np.ndarray
    speed_mps: float
    rendezvous_point: np.ndarray
    rendezvous_time_ns: int
    fleet: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class CurrentForecast(Message):
    """``ocean/currents``: a gridded current field, as :class:`sim_ocean.model.grid.CurrentGrid`.

    Attributes
    ----------
    issued_ns : int
        When it was issued, sim ns.
    x, y, z : ndarray
        The grid's axes, m.
    t : ndarray
        Its times, s of sim time.
    u, v, w : ndarray of float32, shape (nt, nz, ny, nx)
        East, north and up currents, m/s.
    """

    KIND: ClassVar[str] = "forecast"
    _axis = Spec("array", -1e12, 1e12, (None,), 100_000)
    _field = Spec("array", -50.0, 50.0, (None, None, None, None), dtype="<f4")
    SPECS: ClassVar[dict[str, Spec]] = {
        "issued_ns": STAMP_NS, "x": _axis, "y": _axis, "z": _axis, "t": _axis,
        "u": _field, "v": _field, "w": _field}
    issued_ns: int
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    t: np.ndarray
    u: np.ndarray
    v: np.ndarray
    w: np.ndarray


@dataclass(frozen=True, eq=False)
class CurrentProfile(Message):
    """``sim/<id>/adcp``: currents measured ahead of a vehicle (an H-ADCP-like profile).

    Attributes
    ----------
    vehicle : str
        The vehicle that measured them.
    points : ndarray, shape (n, 3)
        The profiler's cells, m.
    velocities : ndarray, shape (n, 3)
        The current in each, m/s.
    """

    KIND: ClassVar[str] = "adcp"
    SPECS: ClassVar[dict[str, Spec]] = {
        "vehicle": ID, "points": Spec("array", -1e9, 1e9, (None, 3), 10_000),
        "velocities": Spec("array", -50.0, 50.0, (None, 3), 10_000)}
    vehicle: str
    points: np.ndarray
    velocities: np.ndarray


@dataclass(frozen=True, eq=False)
class ObstacleReport(Message):
    """``ocean/obstacles`` (all known) or ``sim/<id>/detections`` (within sensor range).

    Each obstacle as at the message's ``stamp_ns``, as in (2-8)..(2-11).

    Attributes
    ----------
    ids : tuple of str
        Their names.
    positions, velocities : ndarray, shape (K, 3)
        m and m/s.
    sigmas : ndarray, shape (K,)
        1-sigma position uncertainty, m.
    sigma_growth : ndarray, shape (K,)
        Its growth, m/s.
    """

    KIND: ClassVar[str] = "obstacles"
    SPECS: ClassVar[dict[str, Spec]] = {
        "ids": Spec("texts", max_len=10_000),
        "positions": Spec("array", -1e9, 1e9, (None, 3), 30_000),
        "velocities": Spec("array", -100.0, 100.0, (None, 3), 30_000),
        "sigmas": Spec("array", 0.0, 1e8, (None,), 10_000),
        "sigma_growth": Spec("array", 0.0, 1e3, (None,), 10_000)}
    ids: tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray
    sigmas: np.ndarray
    sigma_growth: np.ndarray


@dataclass(frozen=True, eq=False)
class TargetState(Message):
    """``ocean/target``: the moving rendezvous target's state G of (2-13), as at the
    message's ``stamp_ns`` (the ship reports its own navigation; the simulator plays it).

    Attributes
    ----------
    target : str
        Its name.
    position : ndarray, shape (3,)
        m (z = 0: it is at the surface).
    speed : float
        Over ground, m/s.
    heading : float
        Of its course, rad from east, counter-clockwise.
    turn_rate : float
        Its constant rate of turn d_a of (2-14), rad/s.
    """

    KIND: ClassVar[str] = "target"
    SPECS: ClassVar[dict[str, Spec]] = {
        "target": ID, "position": VEC3, "speed": Spec("float", 0.0, 100.0),
        "heading": Spec("float", -10.0, 10.0), "turn_rate": Spec("float", -10.0, 10.0)}
    target: str
    position: np.ndarray
    speed: float
    heading: float
    turn_rate: float = 0.0


@dataclass(frozen=True, eq=False)
class Clock(Message):
    """``sim/clock``: tick ``tick`` starts at sim time ``stamp_ns`` and lasts ``dt_ns``.

    Attributes
    ----------
    tick : int
        The tick's number.
    dt_ns : int
        Its length, ns.
    lockstep : bool
        The simulator waits for every participant's answer before the next tick.
    warp : float
        Otherwise, sim time runs at ``warp`` times wall-clock speed.
    running : bool
        False on the last clock message, when the simulation has stopped.
    """

    KIND: ClassVar[str] = "clock"
    SPECS: ClassVar[dict[str, Spec]] = {
        "tick": Spec("int", 0, MAX_NS), "dt_ns": Spec("int", 1, MAX_NS),
        "lockstep": Spec("bool"), "warp": Spec("float", 0.0, 1e9), "running": Spec("bool")}
    tick: int
    dt_ns: int
    lockstep: bool
    warp: float
    running: bool = True


@dataclass(frozen=True, eq=False)
class Ack(Message):
    """``sim/ack/<participant>``: a lockstep participant other than a vehicle is done.

    Attributes
    ----------
    participant : str
        Its name (the coordinator).
    tick : int
        The tick it is done with.
    """

    KIND: ClassVar[str] = "ack"
    SPECS: ClassVar[dict[str, Spec]] = {"participant": ID, "tick": Spec("int", 0, MAX_NS)}
    participant: str
    tick: int


@dataclass(frozen=True, eq=False)
class PlanReceipt(Message):
    """``fleet/<id>/receipt``: a vehicle has taken in a plan (applied, pending or refused).

    The coordinator holds its lockstep answer until every live vehicle of a new plan has sent
    its receipt, so that no sim time passes while a plan is still on its way.

    Attributes
    ----------
    vehicle : str
        The vehicle's id.
    plan_id : str
        The plan it received.
    sequence : int
        The plan's sequence number.
    accepted : bool
        False when the vehicle refused it (an older epoch or sequence than it holds).
    """

    KIND: ClassVar[str] = "receipt"
    SPECS: ClassVar[dict[str, Spec]] = {"vehicle": ID, "plan_id": ID,
                                        "sequence": Spec("int", 0, MAX_NS),
                                        "accepted": Spec("bool")}
    vehicle: str
    plan_id: str
    sequence: int
    accepted: bool


@dataclass(frozen=True, eq=False)
class FleetEvent(Message):
    """``fleet/events``: something the fleet should know.

    Attributes
    ----------
    event : str
        One of :data:`EVENTS`: a vehicle lost or joined, a re-plan, an AUV asking for recovery,
        an arrival, ...
    subject : str
        The vehicle (or coordinator) it concerns.
    detail : str
        Free text, e.g. why a re-plan happened.
    value : float
        A figure that goes with it, e.g. the rendezvous time of a re-plan.
    """

    KIND: ClassVar[str] = "event"
    SPECS: ClassVar[dict[str, Spec]] = {
        "event": Spec("text", choices=EVENTS), "subject": ID, "detail": Spec("text"),
        "value": Spec("float", -1e18, 1e18)}
    event: str
    subject: str
    detail: str = ""
    value: float = 0.0


MESSAGE_TYPES: dict[str, type[Message]] = {
    cls.KIND: cls for cls in (NavSample, VehicleState, Command, Plan, CurrentForecast,
                              CurrentProfile, ObstacleReport, Clock, Ack, PlanReceipt,
                              FleetEvent, TargetState)}


@dataclass(frozen=True, eq=False)
class Envelope:
    """A decoded message with its header.

    Attributes
    ----------
    message : Message
        The message.
    sender : str
        Who sent it.
    seq : int
        The sender's sequence number.
    stamp_ns : int
        Its sim-time stamp.
    extras : dict
        Room for what a receiver attaches (the fleet's own code leaves it empty).
    """

    message: Message
    sender: str
    seq: int
    stamp_ns: int
    extras: dict = field(default_factory=dict)


def encode(message: Message, sender: str, seq: int, stamp_ns: int) -> bytes:
    """One message as MessagePack bytes, with the schema version and header.

    Parameters
    ----------
    message : Message
        The message.
    sender : str
        Who sends it.
    seq : int
        The sender's sequence number.
    stamp_ns : int
        Its sim-time stamp.

    Returns
    -------
    bytes
        The payload.
    """
    return msgpack.packb({"v": SCHEMA_VERSION, "kind": message.KIND, "sender": sender,
                          "seq": int(seq), "stamp_ns": int(stamp_ns), "body": message.body()},
                         use_bin_type=True)


def _unpacked(payload: bytes) -> dict:
    """The top-level map of a payload, with exactly the header keys."""
    if not isinstance(payload, (bytes, bytearray, memoryview)):
        raise MessageRejected(f"payload is {type(payload).__name__}, not bytes")
    if len(payload) > MAX_PAYLOAD:
        raise MessageRejected(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    try:
        raw = msgpack.unpackb(payload, raw=False, strict_map_key=True,
                              max_bin_len=MAX_PAYLOAD, max_str_len=1 << 20,
                              max_array_len=1 << 20, max_map_len=1 << 16)
    except Exception as exc:  # msgpack raises many types for malformed input
        raise MessageRejected(f"not MessagePack: {type(exc).__name__}: {exc}"[:200]) from None
    if not isinstance(raw, dict):
        raise MessageRejected(f"top level is {type(raw).__name__}, not a map")
    if set(raw) != {"v", "kind", "sender", "seq", "stamp_ns", "body"}:
        raise MessageRejected(f"header keys {sorted(map(str, raw))} are not "
                              "v, kind, sender, seq, stamp_ns, body")
    return raw


def _message_type(raw: dict, expect: type[Message] | None) -> type[Message]:
    """The message class a header names, checked against the schema version and ``expect``."""
    if raw["v"] != SCHEMA_VERSION or isinstance(raw["v"], bool):
        raise MessageRejected(f"schema version {raw['v']!r}, this build speaks {SCHEMA_VERSION}")
    kind = raw["kind"]
    cls = MESSAGE_TYPES.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise MessageRejected(f"unknown message kind {kind!r}")
    if expect is not None and cls is not expect:
        raise MessageRejected(f"a {kind!r} message where {expect.KIND!r} was expected")
    return cls


def _message(cls: type[Message], body: Any) -> Message:
    """The message of class ``cls`` a body map holds, every field checked."""
    kind = cls.KIND
    if not isinstance(body, dict):
        raise MessageRejected("body is not a map")
    unknown = set(body) - set(cls.SPECS)
    if unknown:
        raise MessageRejected(f"{kind}: unknown fields {sorted(map(str, unknown))}")
    values = {}
    for f in fields(cls):
        if f.name in body:
            values[f.name] = _check(f"{kind}.{f.name}", body[f.name], cls.SPECS[f.name])
        elif f.default is MISSING and f.default_factory is MISSING:
            raise MessageRejected(f"{kind}: missing field {f.name!r}")
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise MessageRejected(f"{kind}: {exc}") from None


def decode(payload: bytes, expect: type[Message] | None = None) -> Envelope:
    """Validate and decode one message.

    Parameters
    ----------
    payload : bytes
        What arrived on the bus.
    expect : type of Message, optional
        The only message class accepted (any when None).

    Returns
    -------
    Envelope
        The message with its sender, sequence number and stamp.

    Raises
    ------
    MessageRejected
        Naming what was wrong; never any other exception.
    """
    raw = _unpacked(payload)
    cls = _message_type(raw, expect)
    sender = _check_text("sender", raw["sender"], ID)
    seq = int(_check_number("seq", raw["seq"], Spec("int", 0, MAX_NS)))
    stamp = int(_check_number("stamp_ns", raw["stamp_ns"], STAMP_NS))
    return Envelope(_message(cls, raw["body"]), sender, seq, stamp)


def readable(payload: bytes) -> dict:
    """A message as plain JSON-able data, for people and zenoh-cli.

    Parameters
    ----------
    payload : bytes
        An encoded message.

    Returns
    -------
    dict
        Its header and body, arrays as nested lists.

    Raises
    ------
    MessageRejected
        When it does not decode.
    """
    env = decode(payload)
    body = {}
    for f in fields(env.message):
        value = getattr(env.message, f.name)
        body[f.name] = value.tolist() if isinstance(value, np.ndarray) else (
            list(value) if isinstance(value, tuple) else value)
    return {"v": SCHEMA_VERSION, "kind": env.message.KIND, "sender": env.sender,
            "seq": env.seq, "stamp_ns": env.stamp_ns, "body": body}
