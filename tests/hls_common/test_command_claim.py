"""The claim on a command topic (hls_common.command_claim), without DDS."""

from __future__ import annotations

import pytest

from hls_common.command_claim import (
    UNKNOWN_NODE,
    UNNAMED_GRACE_S,
    CommandClaim,
    Publisher,
    qualified_node_name,
)

CONTROLLER = "/ballscrew/hls_controller"
FIRST = Publisher(CONTROLLER, "01.aa")
SECOND = Publisher(CONTROLLER, "02.bb")  # a second controller in the same namespace
ROGUE = Publisher("/ballscrew/rogue_publisher", "03.cc")


def test_the_configured_controller_takes_the_claim_and_may_command():
    claim = CommandClaim(CONTROLLER)
    assert claim.update([], matched=0).holder is None and not claim.status.faulted
    status = claim.update([FIRST], matched=1)
    assert status.holder == FIRST and not status.faulted and claim.may_apply(1)
    assert not claim.may_apply(2)  # a second matched writer, however briefly: refused
    assert claim.faults == 0


def test_any_other_publisher_is_an_intruder_named_by_node_and_gid():
    claim = CommandClaim(CONTROLLER)
    claim.update([FIRST], matched=1)
    status = claim.update([FIRST, ROGUE], matched=2)
    assert status.faulted and status.intruders == (ROGUE,) and status.holder == FIRST
    assert status.describe_intruders() == "/ballscrew/rogue_publisher (GID 03.cc)"
    assert not claim.may_apply(2) and claim.faults == 1
    claim.update([FIRST, ROGUE], matched=2)  # the same episode: counted once
    assert claim.faults == 1
    assert not claim.update([FIRST], matched=1).faulted and claim.may_apply(1)
    claim.update([FIRST, ROGUE], matched=2)
    assert claim.faults == 2


def test_a_second_publisher_of_the_controllers_name_does_not_take_the_claim():
    claim = CommandClaim(CONTROLLER)
    claim.update([FIRST], matched=1)
    status = claim.update([FIRST, SECOND], matched=2)
    assert status.holder == FIRST and status.intruders == (SECOND,)
    # Two of them seen at once, with no holder yet: neither may command.
    fresh = CommandClaim(CONTROLLER)
    status = fresh.update([SECOND, FIRST], matched=2)
    assert status.holder is None and set(status.intruders) == {FIRST, SECOND}


def test_a_rogue_alone_is_a_fault_and_a_restarted_controller_takes_the_claim_again():
    claim = CommandClaim(CONTROLLER)
    claim.update([FIRST], matched=1)
    status = claim.update([ROGUE], matched=1)  # the controller left, a rogue came
    assert status.holder is None and status.intruders == (ROGUE,) and not claim.may_apply(1)
    status = claim.update([SECOND], matched=1)  # the controller restarted (new GID)
    assert status.holder == SECOND and claim.may_apply(1)


def test_a_writer_the_graph_does_not_name_is_applied_never_and_an_intruder_after_the_grace():
    claim = CommandClaim(CONTROLLER)
    claim.update([FIRST], matched=1, now_s=0.0)
    # Matched, but not listed yet: discovery on its way. Nothing applied, no fault yet.
    status = claim.update([FIRST], matched=2, now_s=0.0)
    assert not status.faulted and status.pending[0].node == UNKNOWN_NODE
    assert not claim.may_apply(2) and claim.faults == 0
    status = claim.update([FIRST], matched=2, now_s=UNNAMED_GRACE_S)
    assert status.faulted and status.intruders[0].node == UNKNOWN_NODE and claim.faults == 1
    # The controller's own writer before its node name arrives (start-up): no fault, no
    # command applied, and the claim is taken once the name is known.
    fresh = CommandClaim(CONTROLLER)
    unnamed = Publisher(UNKNOWN_NODE, FIRST.gid)
    status = fresh.update([unnamed], matched=1, now_s=10.0)
    assert not status.faulted and status.holder is None and not fresh.may_apply(1)
    status = fresh.update([FIRST], matched=1, now_s=10.5)
    assert not status.faulted and status.holder == FIRST and fresh.may_apply(1)
    assert fresh.faults == 0
    # A named rogue is an intruder at once, grace or not.
    assert fresh.update([FIRST, ROGUE], matched=2, now_s=10.6).faulted


def test_node_names_from_the_graph():
    assert qualified_node_name("hls_controller", "/ballscrew") == CONTROLLER
    assert qualified_node_name("recorder", "/") == "/recorder"
    assert qualified_node_name("_NODE_NAME_UNKNOWN_", "_NODE_NAMESPACE_UNKNOWN_") == UNKNOWN_NODE
    with pytest.raises(ValueError, match="fully qualified"):
        CommandClaim("hls_controller")
