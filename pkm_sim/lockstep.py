"""The stamp rules of the control loop, in one place for the three nodes (no rclpy).

Lockstep protocol (``mode: lockstep``, docs/architecture.md and docs/ros.md); every stamp is
sim time in integer nanoseconds, the header stamp of the message:

1. the simulator publishes ``/clock`` = t_k and the state stamped t_k;
2. the planner publishes the setpoints of the control grid up to ``lookahead_steps``
   periods ahead of ``/clock`` (open loop in time: publishing ahead changes nothing);
3. the controller, holding the state and the setpoint stamped t_k (pairing by stamp: the
   order in which DDS delivers the two cannot change the result), publishes the efforts
   stamped t_k (:class:`StampPairer`);
4. the simulator, on the efforts stamped t_k (:func:`answers`), steps to t_k+1.  An answer
   with another stamp answers an older state (one re-published): it was used already.

What a receiver does with a stamp depends only on how it compares with the last one it
handled (:func:`classify`, :class:`StampSequence`):

* later (:attr:`Arrival.NEW`): the next period, handled as usual;
* the same again (:attr:`Arrival.REPEAT`): the simulator re-published it because no
  efforts came within ``effort_timeout`` (wall s), e.g. while a controller or a planner
  was restarted.  The receiver re-sends what it already sent for it (the controller the
  same efforts, without a second PID step; the planner its setpoints from that stamp on),
  so a restarted node picks up the run;
* earlier (:attr:`Arrival.BACK`): time went back, the simulation was reset.  The receiver
  forgets what it held from before (the pending messages newer than the new stamp stay:
  they may belong to the new run) and restarts its core.

Only the newest state waits for its setpoint: a newer one supersedes it (an answer to an
old state, e.g. from a backlog after a restart, would reach the simulator as a loop delay
the gains cannot stabilise).

Realtime (``mode: realtime``) pairs by stamp too, with ages instead of equality
(:func:`realtime_answer`, :func:`held_answer_current`): efforts apply while the state
they answer is at most ``effort_max_age`` periods old, never an answer to an older state
than the applied one, nor to a state not simulated yet.
"""
from __future__ import annotations

import enum
from typing import Generic, TypeVar

__all__ = ["Arrival", "Freshness", "RealtimeAnswers", "StampPairer", "StampSequence", "answers", "classify",
           "held_answer_current", "realtime_answer"]

S = TypeVar("S")  #: what the pairer holds of a state
P = TypeVar("P")  #: what it holds of a setpoint
M = TypeVar("M")  #: a message kept for re-sending


class Arrival(enum.Enum):
    """How a stamp compares with the last one a receiver handled."""

    NEW = "new"  #: later (or nothing handled yet): handle it
    REPEAT = "repeat"  #: the same again (re-published after a timeout): re-send the answer
    BACK = "back"  #: earlier: the simulation was reset, restart


def classify(last: int | None, stamp: int) -> Arrival:
    """The one comparison of the protocol: ``stamp`` (ns) against the ``last`` handled (None: none yet).

    >>> classify(None, 0), classify(200_000, 400_000), classify(400_000, 400_000), classify(400_000, 0)
    (<Arrival.NEW: 'new'>, <Arrival.NEW: 'new'>, <Arrival.REPEAT: 'repeat'>, <Arrival.BACK: 'back'>)
    """
    if last is None or stamp > last:
        return Arrival.NEW
    return Arrival.REPEAT if stamp == last else Arrival.BACK


class StampSequence(Generic[M]):
    """A receiver's side of the protocol: the last stamp it handled and what it sent, by stamp.

    :meth:`arrive` classifies a stamp and, when time went back, forgets everything (the
    caller then restarts its core); :meth:`mark` records the stamp handled; :meth:`sent`
    keeps a published message for :meth:`resend`, which returns, in stamp order, the
    messages from a stamp on (the answer to a repeated stamp).  The planner uses it as it
    is (stamp: ``/clock``; sent: the setpoints published ahead), the controller through
    :class:`StampPairer`.

    >>> seq = StampSequence()
    >>> seq.arrive(0), seq.mark(0), seq.sent(0, "a"), seq.sent(5, "b"), seq.sent(9, "c")
    (<Arrival.NEW: 'new'>, None, None, None, None)
    >>> seq.arrive(0), seq.resend(5)
    (<Arrival.REPEAT: 'repeat'>, ['b', 'c'])
    >>> seq.mark(9); seq.arrive(3), seq.last, seq.resend(0)
    (<Arrival.BACK: 'back'>, None, [])
    """

    def __init__(self) -> None:
        self.last: int | None = None  #: stamp (ns) of the last one handled; None: none since the start or a reset
        self._sent: dict[int, M] = {}

    def arrive(self, stamp: int) -> Arrival:
        """Classify ``stamp`` (:func:`classify`); on :attr:`Arrival.BACK` forget the last stamp and what was sent."""
        a = classify(self.last, stamp)
        if a is Arrival.BACK:
            self.last = None
            self._sent.clear()
        return a

    def mark(self, stamp: int) -> None:
        """``stamp`` was handled: later arrivals are compared with it."""
        self.last = stamp

    def sent(self, stamp: int, message: M) -> None:
        """Keep ``message``, published for ``stamp``, for :meth:`resend`."""
        self._sent[stamp] = message

    def resend(self, stamp: int) -> list[M]:
        """The messages kept for ``stamp`` and later ones, in stamp order."""
        return [self._sent[k] for k in sorted(self._sent) if k >= stamp]

    def forget_before(self, stamp: int) -> None:
        """Drop the messages kept for stamps before ``stamp`` (never re-sent again: stamps only grow)."""
        for k in [k for k in self._sent if k < stamp]:
            del self._sent[k]

    def sent_count(self) -> int:
        """How many messages are kept."""
        return len(self._sent)

    def forget_sent(self) -> None:
        """Drop every kept message."""
        self._sent.clear()


class StampPairer(StampSequence[M], Generic[S, P, M]):
    """The controller's side: states and setpoints paired by stamp, the last answer re-sent.

    :meth:`arrive` is called with the stamp of each state (against the last state
    *answered*); :meth:`put_state` and :meth:`put_setpoint` hold the messages and say when
    the pair of that stamp is complete; :meth:`take` hands the pair over and
    :meth:`answered` records the answer (the one :meth:`resend` returns for a repeated state).
    Only the newest state is pending (:meth:`put_state` supersedes); setpoints may come
    ahead, in any order, and are kept by stamp (bounded: ``keep``).

    >>> p = StampPairer()
    >>> p.put_setpoint(10, "sp10"), p.put_setpoint(20, "sp20"), p.put_state(20, "x20")  # out of order
    (False, False, True)
    >>> p.take(20), p.answered(20, "u20"), p.arrive(20), p.resend(20)
    (('x20', 'sp20'), None, <Arrival.REPEAT: 'repeat'>, ['u20'])
    """

    def __init__(self, keep: int = 2000, prune_from: int = 64) -> None:
        super().__init__()
        self.keep = keep  #: setpoints kept at least (old ones beyond it are refused, twice as many trimmed)
        self.prune_from = prune_from  #: setpoints held before older ones are dropped after an answer
        self._states: dict[int, S] = {}
        self._setpoints: dict[int, P] = {}

    def arrive(self, stamp: int) -> Arrival:
        """Classify a state's stamp; on :attr:`Arrival.BACK` (a reset) also drop the pending state and
        the setpoints before ``stamp`` (the new run's setpoints may have come already)."""
        a = super().arrive(stamp)
        if a is Arrival.BACK:
            self._states.clear()
            self._setpoints = {k: v for k, v in self._setpoints.items() if k >= stamp}
        return a

    def put_state(self, stamp: int, state: S) -> bool:
        """Hold ``state`` (superseding an unanswered one); True if its setpoint is there."""
        self._states.clear()
        self._states[stamp] = state
        return stamp in self._setpoints

    def put_setpoint(self, stamp: int, setpoint: P) -> bool:
        """Hold ``setpoint``; True if it completes the pair with the pending state."""
        # an old setpoint (re-sent after a restart, or from before a reset); keep only what can
        # still be used: after a reset the states start again from 0
        old = self.last is not None and stamp <= self.last and stamp not in self._states
        if old and len(self._setpoints) > self.keep:
            return False
        self._setpoints[stamp] = setpoint
        if len(self._setpoints) > 2 * self.keep:
            for k in sorted(self._setpoints)[:self.keep]:
                del self._setpoints[k]
        return stamp in self._states

    def ready(self) -> int | None:
        """The stamp of the pending state if its setpoint is there (else None)."""
        s = next(iter(self._states), None)  # at most one (put_state)
        return s if s is not None and s in self._setpoints else None

    def take(self, stamp: int) -> tuple[S, P]:
        """Remove and return the state and the setpoint stamped ``stamp`` (both must be held)."""
        return self._states.pop(stamp), self._setpoints.pop(stamp)

    def answered(self, stamp: int, answer: M) -> None:
        """The state stamped ``stamp`` was answered with ``answer`` (re-sent if it comes again)."""
        self.mark(stamp)
        self.forget_sent()
        self.sent(stamp, answer)
        # setpoints older than this state can never be used (states arrive in order)
        if len(self._setpoints) > self.prune_from:
            for k in [k for k in self._setpoints if k < stamp]:
                del self._setpoints[k]

    def held(self) -> tuple[int, int]:
        """(states, setpoints) held now."""
        return len(self._states), len(self._setpoints)


# ----------------------------------------------------------------------------- the simulator's side
def answers(answer_stamp: int, state_stamp: int) -> bool:
    """Lockstep: do efforts stamped ``answer_stamp`` answer the state published at ``state_stamp``?
    Only the same stamp does; any other answers an older (re-published) state, used already."""
    return answer_stamp == state_stamp


class Freshness(enum.Enum):
    """Realtime: what efforts answering a state are, seen at the simulator's current stamp."""

    FRESH = "fresh"  #: apply them
    OUT_OF_ORDER = "out of order"  #: they answer an older state than the applied efforts do
    LATE = "late"  #: they answer a state more than ``effort_max_age`` periods old
    AHEAD = "ahead"  #: they answer a state not simulated yet


def realtime_answer(answer_stamp: int, state_stamp: int, applied_stamp: int | None, max_age_ns: int) -> Freshness:
    """Realtime: may efforts answering the state stamped ``answer_stamp`` be applied at ``state_stamp``,
    when the applied efforts answer ``applied_stamp`` (None: none since the start or a reset)?

    Late answers, applied as they come (a restarted controller working through a backlog of
    states, a stalled one catching up), are a sustained loop delay the gains cannot stabilise.

    >>> [realtime_answer(a, 20, 17, 3).name for a in (16, 17, 20, 21)], realtime_answer(16, 20, None, 3).name
    (['OUT_OF_ORDER', 'FRESH', 'FRESH', 'AHEAD'], 'LATE')
    """
    if applied_stamp is not None and answer_stamp < applied_stamp:
        return Freshness.OUT_OF_ORDER
    age = state_stamp - answer_stamp
    if age > max_age_ns:
        return Freshness.LATE
    if age < 0:
        return Freshness.AHEAD
    return Freshness.FRESH


def held_answer_current(applied_stamp: int | None, state_stamp: int, max_age_ns: int) -> bool:
    """Realtime: do the held efforts (answering ``applied_stamp``) still apply at ``state_stamp``?
    A held command goes stale like a late one: after ``max_age_ns`` zero efforts apply instead.

    >>> held_answer_current(17, 20, 3), held_answer_current(16, 20, 3), held_answer_current(None, 0, 3)
    (True, False, False)
    """
    return applied_stamp is not None and state_stamp - applied_stamp <= max_age_ns


class RealtimeAnswers:
    """Realtime, the simulator's side: the stamp of the state the applied efforts answer, the
    verdicts of :func:`realtime_answer` and :func:`held_answer_current` on new and held efforts,
    and the line the node logs about them (None: nothing to say).  ``max_age`` in control
    periods of ``period_ns`` (``effort_max_age``); every stamp in ns.

    >>> ra = RealtimeAnswers()
    >>> ra.accept(17, 20, 3, 1), ra.accept(16, 20, 3, 1)[0], ra.applied
    ((True, None), False, 17)
    >>> ra.current(20, 3), ra.current(21, 3)[0], ra.current(22, 3)   # stale after 3 periods, said once
    ((True, None), False, (False, None))
    """

    def __init__(self) -> None:
        self.applied: int | None = None  #: ns, the state the applied efforts answer (None: none since start or reset)
        self._stale_said = False

    def accept(self, answer: int, state: int, max_age: int, period_ns: int) -> tuple[bool, str | None]:
        """May efforts answering the state stamped ``answer`` be applied at ``state``? If so they
        are the applied ones from now on; else why they are ignored (None for out-of-order ones).

        Applied as they came, late answers threw the robot through singular poses until the
        position projection diverged.  A late answer counts as none: the last efforts are held,
        and zeroed after ``effort_timeout``.
        """
        verdict = realtime_answer(answer, state, self.applied, max_age * period_ns)
        if verdict is Freshness.FRESH:
            self.applied = answer
            self._stale_said = False
            return True, None
        if verdict is Freshness.OUT_OF_ORDER:
            return False, None
        return False, (f"ignored efforts answering the state at t = {answer * 1e-9:.6f} s at t = {state * 1e-9:.6f} s: "
                       + (f"more than {max_age} periods late" if verdict is Freshness.LATE
                          else "a state not simulated yet"))

    def current(self, state: int, max_age_ns: int) -> tuple[bool, str | None]:
        """Do the held efforts still apply at ``state`` (:func:`held_answer_current`)? If not, the
        first time since they were applied, the line saying zero efforts apply instead.

        A held command goes stale like a late one: a stalled controller's last efforts held over
        tens of periods while the robot moves (a restarted process stalls for some ms on a loaded
        machine) threw the robot through singular poses; zero efforts let it coast instead.
        """
        a = self.applied
        if held_answer_current(a, state, max_age_ns):
            return True, None
        if a is None or self._stale_said:
            return False, None
        self._stale_said = True
        return False, (f"efforts answering t = {a * 1e-9:.6f} s are stale at t = {state * 1e-9:.6f} s: "
                       "applying zero efforts until fresh ones come")
