"""The controller's event counters read as the run goes: an observer beside the recorder (``engine.simulate``'s
``observers``) that watches the recorded ``ppf_violations`` and ``guard_active`` of any instance at the
recorder's points and names what they counted as typed events (first time and count)."""

from __future__ import annotations

#: the controller's counters (any instance's) -> the event they name
COUNTERS = {"ppf_violations": "ppf_bound_violated", "guard_active": "thetaG_guard_active"}


class CounterEvents:
    """The PPF-bound violations and theta_G guard activity of a run, from the recorded counters: the engine
    binds it to the slots of ``Y`` the recorder reads (``bind``), it sees every point (``observe``) and keeps
    those the recorder keeps (every ``every``-th), and ``events()`` are those whose counter ended above 0."""

    def __init__(self):
        self._watched: list[tuple[str, str, int]] = []  #: (instance, event, slot of Y)
        self._every = 1
        self._first: dict[str, float] = {}  #: recorded name -> time of the first sample above 0
        self._last: dict[str, float] = {}  #: recorded name -> its last recorded value

    def bind(self, slots: dict[str, int], every: int) -> None:
        """``slots``: each recorded ``"instance.variable"`` -> its entry of ``Y``, in the recorder's order;
        ``every``: the recorder keeps every this many points."""
        self._every = every
        for name, slot in slots.items():
            inst, _, var = name.rpartition(".")
            if var in COUNTERS:
                self._watched.append((name, COUNTERS[var], slot))

    def observe(self, n: int, t: float, Y) -> None:
        if n % self._every or not self._watched:
            return
        for name, _, slot in self._watched:
            value = float(Y[slot])
            self._last[name] = value
            if value > 0 and name not in self._first:
                self._first[name] = t

    def events(self) -> list[dict]:
        out = []
        for name, event, _ in self._watched:
            if self._last.get(name, 0.0) > 0:
                out.append(
                    {
                        "event": event,
                        "instance": name.rpartition(".")[0],
                        "first_time": float(self._first[name]),
                        "count": int(self._last[name]),
                        "note": "controller sub-steps that started in this condition",
                    }
                )
        return out
