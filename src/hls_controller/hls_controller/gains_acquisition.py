"""How the controller node gets its gains and keeps them: a state machine without ROS.

The controller node feeds this machine the events it sees and carries out the actions it
returns; the machine itself sends nothing and holds no ROS object, so every rule below is
tested without DDS (``tests/hls_controller/test_gains_acquisition.py``).

Sources (``gains_source``)
--------------------------
* ``design_node``: one ``GetParameters`` call on the design node (:data:`DESIGN_GAINS_REQUEST`)
  at start and whenever ``design_revision`` changes on ``/parameter_events``;
* ``pid`` following the design's crossover (``pid.crossover_rad_s: 0``): the same, with
  :data:`PID_REQUEST`, and the PID rule applied to the answer;
* ``parameters``, ``design_json``, ``pid`` with its own crossover: computed at once.

Rules
-----
* At most one request is outstanding; one that has not been answered after
  ``request_timeout_s`` is given up and sent again at the next retry.
* An answer that is not for the outstanding request (the source changed meanwhile) is
  ignored.
* A failed call, a short answer, a design that is not served yet, or a served set that is
  incomplete or inconsistent (refused as a whole: never half of two revisions) leaves the
  gains in force (or 0 A when there are none) and asks again at the next retry. A design
  the PID rule cannot be tuned to is reported and not asked for again until the design
  changes.
* An answer with the revision and source already in force changes nothing.
* While the node has gains from a design node, the retry timer also watches whether
  that node is still in the graph: when it goes, the gains are kept and a warning names
  the node and the revision; when it is back, its design is fetched again.
* A problem is logged once when it changes: as a warning when the node must do without
  (0 A, or the gains in force are kept), at info level while merely waiting.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, List, Mapping, Optional, Sequence, Tuple, Union

from hls_common.topics import qualify

from .controller_config import ControllerNodeConfig
from .errors import ControllerError
from .gains import ControllerGains, gains_from_params
from .gains_sources import (
    DESIGN_GAINS_REQUEST,
    PID_REQUEST,
    GainsUnavailable,
    gains_from_design_json,
    gains_from_design_values,
    pid_from_design_values,
    pid_standalone,
)
from .pid import PidGains

__all__ = [
    "GainsAcquisition",
    "SendRequest",
    "ApplyGains",
    "Log",
    "PublishDiagnostics",
    "Action",
    "pid_text",
    "REQUEST_TIMEOUT_S",
]

#: An unanswered request is given up after this long [s] (wall time).
REQUEST_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class SendRequest:
    """Call ``GetParameters`` on :attr:`GainsAcquisition.service_name` with ``names``."""

    request_id: int
    names: Tuple[str, ...]


@dataclass(frozen=True)
class ApplyGains:
    """Install ``gains`` in the runtime, then report the outcome with
    :meth:`GainsAcquisition.after_apply`."""

    gains: ControllerGains


@dataclass(frozen=True)
class Log:
    """Log ``text`` at ``level`` (``'info'``, ``'warning'`` or ``'error'``)."""

    level: str
    text: str


@dataclass(frozen=True)
class PublishDiagnostics:
    """Publish the diagnostics now, not at the next period (a supervisor may be waiting)."""


Action = Union[SendRequest, ApplyGains, Log, PublishDiagnostics]


def pid_text(pid: PidGains) -> str:
    """One line describing the PID baseline's gains, for the log."""
    return (
        f"PID baseline: Kp {pid.kp:.6g} A/m, Ki {pid.ki:.6g} A/(m s), Kd {pid.kd:.6g} "
        f"A s/m, derivative filter {pid.filter_rad_s:.6g} rad/s, crossover "
        f"{pid.crossover_rad_s:.6g} rad/s"
    )


def follows_design_node(config: ControllerNodeConfig) -> bool:
    """Whether ``config`` takes its gains from the design node over ROS."""
    return config.gains_source == "design_node" or (
        config.gains_source == "pid" and config.pid_crossover_rad_s == 0.0
    )


class GainsAcquisition:
    """The gains-acquisition rules of the module docstring.

    Every event method takes ``current``, the gains the runtime holds (``None`` without),
    and returns the actions to carry out, in order.

    Parameters
    ----------
    config : ControllerNodeConfig
        The configuration in force (:meth:`start` takes a new one).
    request_timeout_s : float
        See :data:`REQUEST_TIMEOUT_S`.
    """

    def __init__(
        self, config: ControllerNodeConfig, request_timeout_s: float = REQUEST_TIMEOUT_S, namespace: str = "/"
    ) -> None:
        self._config = config
        self._namespace = namespace
        self._timeout_s = request_timeout_s
        #: Why there are no gains, or why the source's latest gains are not in force.
        self.problem: Optional[str] = "no gains yet"
        #: The problem is an error, not a wait: gains for another sample time were refused.
        self.problem_is_error = False
        #: What is said while the design node is absent, else None.
        self.design_node_gone: Optional[str] = None
        self._pending: Optional[int] = None
        self._sent_s = 0.0
        self._last_id = 0
        self._fetch_wanted = False

    # -- what the node asks ---------------------------------------------------------------
    @property
    def follows_design_node(self) -> bool:
        return follows_design_node(self._config)

    @property
    def design_node(self) -> str:
        """The design node's fully qualified name: ``design_node_name`` resolved in the
        controller's namespace as ROS resolves a relative name (``design_node`` seen from
        ``/x`` is ``/x/design_node``; an absolute name stays as it is)."""
        return qualify(self._config.design_node_name, self._namespace)

    @property
    def service_name(self) -> Optional[str]:
        """The design node's parameter service while following it, else None."""
        return f"{self.design_node}/get_parameters" if self.follows_design_node else None

    @property
    def request_pending(self) -> bool:
        return self._pending is not None

    @property
    def _request_names(self) -> Tuple[str, ...]:
        return PID_REQUEST if self._config.gains_source == "pid" else DESIGN_GAINS_REQUEST

    # -- events ---------------------------------------------------------------------------
    def start(
        self,
        config: ControllerNodeConfig,
        params: Mapping[str, Any],
        current: Optional[ControllerGains],
        *,
        service_ready: bool,
        now_s: float,
    ) -> List[Action]:
        """(Re)start getting gains from ``config``'s source.

        Parameters
        ----------
        params : mapping
            The node's flat parameters (``gains_source: parameters`` reads the gains there).
        service_ready : bool
            The design node's parameter service is available.
        now_s : float
            Wall time [s].
        """
        self._config = config
        self._pending = None
        self._fetch_wanted = False
        self.design_node_gone = None
        if self.follows_design_node:
            self._fetch_wanted = True
            return self._request(current, service_ready, now_s)
        actions: List[Action] = []
        try:
            if config.gains_source == "parameters":
                gains = gains_from_params(params, source="parameters")
            elif config.gains_source == "design_json":
                gains = gains_from_design_json(config.design_json_path)
            else:
                gains, pid = pid_standalone(
                    config.pid_rule,
                    config.pid_crossover_rad_s,
                    config.control_period_s,
                    str(params.get("axis_file", "")),
                )
                actions.append(Log("info", pid_text(pid)))
        except ControllerError as exc:
            return actions + self._no_gains(str(exc), current)
        return actions + [ApplyGains(gains)]

    def on_response(
        self,
        request_id: int,
        values: Optional[Sequence[Any]],
        error: Optional[BaseException],
        current: Optional[ControllerGains],
    ) -> List[Action]:
        """The answer to :class:`SendRequest` ``request_id``.

        Parameters
        ----------
        values : sequence or None
            The parameter values in request order, converted to Python (``None`` for an
            unset one); ``None`` when the call gave no response.
        error : exception or None
            Why the call failed, if it did.
        """
        if request_id != self._pending:
            return []  # superseded by a source change or a timeout
        self._pending = None
        names = self._request_names
        node = self.design_node
        if error is not None:
            self._fetch_wanted = True
            return self._no_gains(f"GetParameters on {node} failed: {error}", current)
        if values is None or len(values) != len(names):
            self._fetch_wanted = True
            return self._no_gains(
                f"{node} returned {0 if values is None else len(values)} of {len(names)} values", current
            )
        served = dict(zip(names, values))
        source = "pid" if names is PID_REQUEST else "design_node"
        if (
            current is not None
            and served.get("design_revision") == current.revision
            and current.source == source
            and self.problem is None
        ):
            self._fetch_wanted = False
            return []
        actions: List[Action] = []
        try:
            if names is PID_REQUEST:
                gains, pid = pid_from_design_values(
                    served, self._config.pid_rule, self._config.pid_crossover_rad_s
                )
                actions.append(Log("info", pid_text(pid)))
            else:
                gains = gains_from_design_values(served)
        except GainsUnavailable as exc:
            self._fetch_wanted = True
            return self._no_gains(str(exc), current, quiet=True)
        except ControllerError as exc:
            self._fetch_wanted = False
            return self._no_gains(str(exc), current)
        self._fetch_wanted = False
        return actions + [ApplyGains(gains)]

    def after_apply(
        self,
        gains: ControllerGains,
        refusal: Optional[str],
        current: Optional[ControllerGains],
        *,
        while_running: bool = False,
        error: bool = False,
    ) -> List[Action]:
        """The runtime took ``gains`` (``refusal`` None) or refused them with ``refusal``.

        ``while_running``: the loop had already run, so the gains were switched bumplessly.
        ``error``: the refusal is an error (a sample-time mismatch), logged at ERROR level.
        """
        if refusal is not None:
            return self._no_gains(f"gains refused: {refusal}", current, error=error)
        self.problem = None
        self.problem_is_error = False
        return [
            Log(
                "info",
                f"gains from {gains.source}"
                f"{f' (design revision {gains.revision})' if gains.revision else ''}: "
                f"{gains.n_states} states, {gains.n_inputs} inputs, "
                f"dt {gains.sample_time_s:g} s"
                f"{', bumpless switch' if while_running else ''}",
            ),
            PublishDiagnostics(),
        ]

    def on_parameter_event(
        self,
        node: str,
        names: Sequence[str],
        current: Optional[ControllerGains],
        *,
        service_ready: bool,
        now_s: float,
    ) -> List[Action]:
        """Parameters ``names`` of node ``node`` were declared or changed."""
        if not self.follows_design_node or node != self.design_node or "design_revision" not in names:
            return []
        self._fetch_wanted = True
        return self._request(current, service_ready, now_s)

    def on_timer(
        self,
        now_s: float,
        current: Optional[ControllerGains],
        *,
        service_ready: bool,
        design_node_present: Callable[[], bool],
    ) -> List[Action]:
        """The retry timer: time out a request, ask again, or watch the design node.

        ``design_node_present`` is called only when it matters (it walks the ROS graph).
        """
        if self._pending is not None:
            if now_s - self._sent_s > self._timeout_s:
                self._pending = None
                self._fetch_wanted = True
            return []
        if not self.follows_design_node:
            return []
        if self._fetch_wanted:
            return self._request(current, service_ready, now_s)
        if current is None:
            return []
        name = self.design_node
        present = design_node_present()
        if not present and self.design_node_gone is None:
            self.design_node_gone = (
                f"design node {name} is gone; keeping the gains of design revision {current.revision}"
            )
            return [Log("warning", self.design_node_gone), PublishDiagnostics()]
        if present and self.design_node_gone is not None:
            self.design_node_gone = None
            self._fetch_wanted = True
            return [Log("info", f"design node {name} is back; fetching its design")] + self._request(
                current, service_ready, now_s
            )
        return []

    # -- rules ----------------------------------------------------------------------------
    def _request(self, current: Optional[ControllerGains], service_ready: bool, now_s: float) -> List[Action]:
        if self._pending is not None:
            return []
        if not service_ready:
            return self._no_gains(
                f"waiting for {self.design_node} (parameter service not available)", current, quiet=True
            )
        self._last_id += 1
        self._pending = self._last_id
        self._sent_s = now_s
        return [SendRequest(self._last_id, self._request_names)]

    def _no_gains(
        self, reason: str, current: Optional[ControllerGains], quiet: bool = False, error: bool = False
    ) -> List[Action]:
        changed = reason != self.problem
        self.problem = reason
        self.problem_is_error = error
        if not changed:
            return []
        if quiet:
            return [Log("info", reason)]
        return [
            Log(
                "error" if error else "warning",
                f"{reason}; "
                + ("commanding 0 A until gains arrive" if current is None else "keeping the gains in force"),
            )
        ]
