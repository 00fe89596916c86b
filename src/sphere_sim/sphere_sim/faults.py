"""Rotor faults of the simulator: a rotor that stops doing what it is told (pure).

A fault is ``ROTOR KIND TIME [VALUE]`` (parameter ``rotor_faults`` of ``sphere_sim``, one string
per fault; rotors numbered 1..3 in the order of the joints):

- ``stuck``: from sim time TIME the rotor's speed relative to the shell stays at VALUE rad/s
  (default 0: a jammed wheel), whatever it is commanded. Its speed steps to VALUE at TIME with
  the momentum about the contact point conserved (the jam's impulse is internal), as an ideal
  rotor step does (docs/model.md).
- ``hold``: from TIME the rotor keeps the speed it has then (a driver that froze).
- ``free``: from TIME the motor gives no torque (a driver that cut out); the rotor runs on with
  its axial momentum, slowed only by its bearing friction VALUE [N m s] (default: the
  simulator's ``bearing_friction``): i (omega_k' + (n_k, Omega')) = -b omega_k.

The kernel (:func:`sphere_sim.dynamics.rhs_core`) holds the stuck rotors' speeds and adds the
free-running ones' rotor equation to the ball's, whatever the input mode of the others.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Iterable, Sequence

from sphere_common.errors import SimulationError
from sphere_sim.dynamics import FAULT_FREE, FAULT_NONE, FAULT_STUCK

KINDS = ('stuck', 'hold', 'free')


@dataclass(frozen=True)
class RotorFault:
    """One rotor's fault from ``time`` on.

    :param rotor: 0-based rotor index. :param kind: ``stuck``, ``hold`` or ``free``.
    :param time: sim time of its onset [s]. :param value: the stuck speed [rad/s] (``stuck``),
        the friction [N m s] (``free``; NaN: the floor's bearing friction); unused by ``hold``.
    """

    rotor: int
    kind: str
    time: float
    value: float = math.nan

    def __post_init__(self) -> None:
        if self.rotor not in (0, 1, 2):
            raise SimulationError(f'rotor fault: rotor must be 1, 2 or 3, got {self.rotor + 1}')
        if self.kind not in KINDS:
            raise SimulationError(f'rotor fault: kind must be one of {", ".join(KINDS)}, '
                                  f'got {self.kind!r}')
        if not (math.isfinite(self.time) and self.time >= 0):
            raise SimulationError(f'rotor fault: time must be >= 0 s, got {self.time!r}')
        if self.kind == 'stuck' and not math.isfinite(self.value):
            object.__setattr__(self, 'value', 0.0)
        if self.kind == 'free' and not (math.isnan(self.value) or self.value >= 0):
            raise SimulationError(f'rotor fault: friction must be >= 0, got {self.value!r}')

    @property
    def code(self) -> int:
        """The kernel's fault kind (``sphere_sim.dynamics.FAULT_*``)."""
        return FAULT_FREE if self.kind == 'free' else FAULT_STUCK

    def describe(self) -> str:
        """One line for the log."""
        what = {'stuck': f'stuck at {self.value:g} rad/s', 'hold': 'holding its speed',
                'free': 'free-running (no motor torque)'}[self.kind]
        return f'rotor {self.rotor + 1} {what} from t = {self.time:g} s'


def parse_fault(text: str) -> RotorFault:
    """Return the fault of one ``ROTOR KIND TIME [VALUE]`` string (rotor 1..3)."""
    parts = text.replace(',', ' ').split()
    if len(parts) not in (3, 4):
        raise SimulationError(f'rotor fault {text!r}: expected "ROTOR KIND TIME [VALUE]" '
                              f'(e.g. "2 stuck 3.0", "1 free 2.5 1e-5")')
    try:
        rotor = int(parts[0]) - 1
        time = float(parts[2])
        value = float(parts[3]) if len(parts) == 4 else math.nan
    except ValueError as exc:
        raise SimulationError(f'rotor fault {text!r}: {exc}') from None
    if len(parts) == 4 and not math.isfinite(value):
        raise SimulationError(f'rotor fault {text!r}: the value must be finite')
    return RotorFault(rotor, parts[1].lower(), time, value)


def parse_faults(texts: Iterable[str]) -> tuple[RotorFault, ...]:
    """Return the faults of the strings, sorted by onset; one fault per rotor."""
    faults = sorted((parse_fault(t) for t in texts if t.strip()), key=lambda f: f.time)
    rotors = [f.rotor for f in faults]
    if len(set(rotors)) != len(rotors):
        raise SimulationError('rotor faults: at most one fault per rotor')
    return tuple(faults)


def kernel_faults(active: Sequence[RotorFault], bearing_friction: float
                  ) -> tuple[tuple[int, float], ...]:
    """(kind, friction) per rotor for :func:`sphere_sim.dynamics.pack`."""
    out = [(FAULT_NONE, 0.0)] * 3
    for f in active:
        friction = bearing_friction if math.isnan(f.value) else f.value
        out[f.rotor] = (f.code, friction if f.kind == 'free' else 0.0)
    return tuple(out)
