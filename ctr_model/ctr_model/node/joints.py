"""The joints of the model node's tubes: their names, the commands' checks, and what
``solve()`` takes for them (no ROS, no rclpy).

A two-tube file (a TubeSet) has today's two joints, ``inner_rotation`` and
``inner_translation`` (the outer tube is fixed), checked by ``ctr_msgs_py.validate``'s
two-tube rules, word for word as before. An N-tube file (a TubeStack, docs/model.md §14.1)
has every tube's ``<name>_rotation`` and ``<name>_translation`` (``contract.joints_of``:
the rotations, then the translations, outermost first), checked by ``validate.Joints``, and
then the constraints between tube ends (``TubeStack.check_translations``).

The node keeps its joint values as one tuple in :attr:`JointLayout.names` order; a command
changes the joints it names (``{joint: value}``), the others stay where they are.
"""
from __future__ import annotations

from dataclasses import dataclass

from ctr_msgs_py import contract, validate
from ctr_msgs_py.parameters import ParameterSpec
from ctr_msgs_py.validate import CommandRejected

from ..mechanics import TubeError, TubeSet, TubeStack

__all__ = ['JointLayout', 'ZERO_WRENCH', 'INITIAL_PREFIX', 'initial_specs', 'initial_conflict']

ZERO_WRENCH = (0.0,) * 6
"""(fx, fy, fz, mx, my, mz): no load at the tip."""


@dataclass(frozen=True)
class JointLayout:
    """The joints of ``tubes`` (a TubeSet or a TubeStack).

    names: the joints, in the order of the node's joint values (what /ctr/model/joint_states
    names). tube_names: every tube, outermost first (what /ctr/model/tube_twists names).
    joints: their ``validate.Joints`` (names and each translation's limits).
    """

    tubes: object
    names: tuple
    tube_names: tuple
    joints: validate.Joints

    @classmethod
    def of(cls, tubes) -> 'JointLayout':
        if isinstance(tubes, TubeStack):
            joints = validate.Joints.of_tubes(tubes.names, tubes.translation_limits)
            return cls(tubes, joints.names, tuple(tubes.names), joints)
        if not isinstance(tubes, TubeSet):
            raise TypeError(f'expected a TubeSet or a TubeStack, got {type(tubes).__name__}')
        joints = validate.Joints.of_tubes(('inner',), (tubes.translation_limits,))
        assert joints.names == contract.JOINT_NAMES
        return cls(tubes, joints.names, ('outer', 'inner'), joints)

    @property
    def stack(self) -> bool:
        """Whether the tubes are an N-tube stack (every tube's joints)."""
        return isinstance(self.tubes, TubeStack)

    @property
    def count(self) -> int:
        """Tubes with joints: 1 for a TubeSet (the inner), N for a stack."""
        return len(self.names) // 2

    @property
    def innermost(self) -> str:
        return self.tube_names[-1]

    def twist_names(self) -> tuple[str, ...]:
        """/ctr/model/tube_twists' names: ``<tube>_distal_twist``, outermost first."""
        return tuple(contract.distal_twist_name(t) for t in self.tube_names)

    def command_topics(self) -> tuple[tuple[str, str], ...]:
        """(joint, Float64 command topic) of every joint: for a TubeSet today's two."""
        return tuple((joint, contract.joint_command_topic(joint)) for joint in self.names)

    def index(self, joint: str) -> int:
        return self.names.index(joint)

    # --- commands ----------------------------------------------------------------------------

    def from_joint_state(self, msg) -> dict[str, float]:
        """{joint: value} of a JointState command (decoded), or CommandRejected."""
        if not self.stack:
            command = validate.from_joint_state(msg, self.tubes.translation_limits)
            return _two_tube(command)
        return validate.joint_values(msg, self.joints)

    def from_float(self, joint: str, value: float) -> dict[str, float]:
        """{joint: value} of a Float64 command on ``joint``'s own topic, or CommandRejected."""
        if not self.stack:
            if joint == contract.INNER_ROTATION:
                return _two_tube(validate.from_rotation(value))
            return _two_tube(validate.from_translation(value, self.tubes.translation_limits))
        return validate.joint_value(joint, value, self.joints)

    def updated(self, values: tuple, changes: dict[str, float]) -> tuple[float, ...]:
        """``values`` with the joints ``changes`` names replaced, checked as a whole: the
        constraints between tube ends (N tubes), CommandRejected ``<joint>: reason``
        (kind ``constraint``) naming the joint the core names.
        """
        out = list(values)
        for joint, value in changes.items():
            out[self.names.index(joint)] = value
        out = tuple(out)
        if self.stack:
            try:
                self.tubes.check_translations(out[self.count:])
            except TubeError as exc:
                raise CommandRejected(exc.parameter, exc.reason, 'constraint') from None
        return out

    # --- what the core takes -----------------------------------------------------------------

    def solve_args(self, values: tuple) -> tuple:
        """(rotation, translation) for ``solve()``: the inner's two numbers for a TubeSet,
        every tube's rotations and translations (outermost first) for a stack.
        """
        if not self.stack:
            return values[0], values[1]
        n = self.count
        return tuple(values[:n]), tuple(values[n:])

    def check_start(self, values: tuple) -> None:
        """The start's joint values: TubeError naming ``initial.<joint>`` (a translation
        outside its limits, or the constraints between tube ends).
        """
        rotation, translation = self.solve_args(values)
        try:
            if self.stack:
                self.tubes.check_translations(translation)
            else:
                self.tubes.check_translation(translation)
        except TubeError as exc:
            joint = exc.parameter if self.stack else contract.INNER_TRANSLATION
            raise TubeError(f'initial.{joint}', exc.reason) from None

    def contact_translation(self, values: tuple) -> float:
        """m: the translation at which the reading model's distal contact is taken from the
        tubes (docs/model.md §14.9): the inner's for a TubeSet; for a stack the innermost's
        relative to the outermost's.
        """
        if not self.stack:
            return values[1]
        n = self.count
        return values[2 * n - 1] - values[n]

    def contact_tubes(self) -> TubeSet:
        """The pair the moment-friction contact is built from (docs/model.md §14.9): the
        TubeSet itself, or a stack's outermost and innermost tube, the innermost's range
        relative to the outermost's.
        """
        if not self.stack:
            return self.tubes
        return _contact_pair(self.tubes)

    def history_key(self, values: tuple, wrench: tuple) -> tuple:
        """The input as ``ctr_model.reading.ReadingHistory`` takes it, (rotation, translation):
        two unloaded tubes (the exact path, where a monotone move of the rotation moves the
        twist monotonically) as the two numbers; anything else as ((values, wrench), contact
        translation), every such input a turning point of the history.
        """
        if not self.stack and wrench == ZERO_WRENCH:
            return values[0], values[1]
        return (tuple(values), tuple(wrench)), self.contact_translation(values)

    def from_history_key(self, rotation, translation) -> tuple[tuple, tuple]:
        """(values, wrench) of a ``history_key``."""
        if isinstance(rotation, tuple):
            return rotation
        return (rotation, translation), ZERO_WRENCH


def _two_tube(command: validate.JointCommand) -> dict[str, float]:
    out = {}
    if command.rotation is not None:
        out[contract.INNER_ROTATION] = command.rotation
    if command.translation is not None:
        out[contract.INNER_TRANSLATION] = command.translation
    return out


_PAIRS: dict = {}


def _contact_pair(stack: TubeStack) -> TubeSet:
    pair = _PAIRS.get(stack)
    if pair is None:
        (low_1, high_1), (low_n, high_n) = stack.translation_limits[0], stack.translation_limits[-1]
        pair = TubeSet(stack.tubes[0], stack.tubes[-1], (low_n - high_1, high_n - low_1))
        if len(_PAIRS) > 16:
            _PAIRS.clear()
        _PAIRS[stack] = pair
    return pair


# --- the start: initial.<joint> ------------------------------------------------------------------

INITIAL_PREFIX = 'initial.'
LEGACY_INITIAL = {'rotation': 'initial_rotation', 'translation': 'initial_translation'}
"""Today's start parameters: the innermost tube's rotation and translation."""


def initial_specs(layout: JointLayout, legacy: dict | None = None) -> dict:
    """Full name -> ParameterSpec of ``initial.<joint>`` for every joint of ``layout``
    (read-only, default 0; the innermost tube's default to ``legacy``'s ``initial_rotation``
    and ``initial_translation`` values, so those keep meaning the innermost tube's start).
    """
    legacy = legacy or {}
    inner = (contract.rotation_joint(layout.innermost), contract.translation_joint(layout.innermost))
    specs = {}
    for joint in layout.names:
        rotation = joint.endswith(contract.ROTATION_SUFFIX)
        default = 0.0
        if joint == inner[0]:
            default = float(legacy.get(LEGACY_INITIAL['rotation'], 0.0))
        elif joint == inner[1]:
            default = float(legacy.get(LEGACY_INITIAL['translation'], 0.0))
        tube = joint[:-len(contract.ROTATION_SUFFIX if rotation else contract.TRANSLATION_SUFFIX)]
        note = '' if rotation else (f'within tubes.{tube}.translation_limits and the constraints '
                                    'between tube ends' if layout.stack else 'within translation_limits')
        also = f' (initial_{"rotation" if rotation else "translation"} is the same)' if joint in inner else ''
        specs[INITIAL_PREFIX + joint] = ParameterSpec(
            default, f'{joint} of the prediction published at start{also}', contract.joint_unit(joint),
            read_only=True, note=note)
    return specs


def initial_conflict(layout: JointLayout, values) -> TubeError | None:
    """A start given twice for the innermost tube (``initial_rotation`` and
    ``initial.<innermost>_rotation``, or the translations) with different values, or an
    ``initial.*`` that names no joint; None when there is none.
    """
    for key in values:
        if key.startswith(INITIAL_PREFIX) and key[len(INITIAL_PREFIX):] not in layout.names:
            return TubeError(key, f'no such joint (the joints: {", ".join(layout.names)})')
    for kind, legacy in LEGACY_INITIAL.items():
        joint = INITIAL_PREFIX + layout.innermost + '_' + kind
        if legacy in values and joint in values and values[legacy] != values[joint]:
            return TubeError(joint, f'{values[joint]!r} disagrees with {legacy} {values[legacy]!r} (both '
                             f'are the {layout.innermost} tube\'s start: give one)')
    return None
