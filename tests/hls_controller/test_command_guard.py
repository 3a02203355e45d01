"""The controller's watch on its command topic (hls_controller.command_guard), without DDS."""

from __future__ import annotations

from hls_common.command_claim import Publisher
from hls_controller.command_guard import (
    CLEAR,
    INTRUDER,
    WITHDRAW,
    CommandGuard,
    own_gids,
    reference_publishers,
)

ME = Publisher("/ballscrew/hls_controller", "01")
TWIN = Publisher("/ballscrew/hls_controller", "02")
ROGUE = Publisher("/ballscrew/rogue_publisher", "03")


def test_own_publisher_is_told_apart_from_a_twin_of_the_same_name():
    assert own_gids([TWIN], [TWIN, ME], "/ballscrew/hls_controller") == {"01"}
    assert own_gids([], [ROGUE], "/ballscrew/hls_controller") == set()


def test_a_rival_seen_early_means_this_controller_came_second():
    guard = CommandGuard(refuse_within_s=3.0)
    guard.claimed({"01"}, now_s=100.0)
    assert guard.look([ME], 100.5).action == CLEAR
    verdict = guard.look([TWIN, ME], 101.0)
    assert verdict.action == WITHDRAW and verdict.rivals == (TWIN,)
    assert guard.faults == 0


def test_a_rival_seen_late_is_an_intruder_for_as_long_as_it_stays():
    guard = CommandGuard(refuse_within_s=3.0)
    guard.claimed({"01"}, now_s=100.0)
    assert guard.look([ME, ROGUE], 104.0).action == INTRUDER and guard.faults == 1
    assert guard.look([ME, ROGUE, TWIN], 104.1).action == INTRUDER and guard.faults == 1
    assert guard.look([ME], 105.0).action == CLEAR
    guard.restart(200.0)  # configured again: any rival now means it came second
    assert guard.look([ME, ROGUE], 201.0).action == WITHDRAW
    guard.released()
    assert guard.look([ROGUE], 300.0).action == CLEAR and not guard.has_publisher


def test_reference_publishers_are_counted_and_named_once():
    count, nodes = reference_publishers([ROGUE, ME, Publisher("/ballscrew/hls_controller", "04")])
    assert count == 3 and nodes == ["/ballscrew/hls_controller", "/ballscrew/rogue_publisher"]
