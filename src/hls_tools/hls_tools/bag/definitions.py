"""Message definitions for bag connections: rosbags' Jazzy typestore, then installed ``.msg``
and ``.action`` files.

A rosbag2 MCAP connection carries the ros2msg text of its type and its type hash, so that
outside readers (rosbags ``AnyReader``, Foxglove, ``mcap-ros2-support``) decode the bag with
no registration. This module finds that text for any type the graph publishes, the topics of
an action server included: ``<action>/_action/status`` is ``action_msgs/msg/GoalStatusArray``
(in the store), ``<action>/_action/feedback`` is ``pkg/action/<Name>_FeedbackMessage``, which
rosidl makes of a goal id (``unique_identifier_msgs/UUID``) and the feedback section of
``share/<pkg>/action/<Name>.action``; its hash is rosidl's.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Tuple, Union

from hls_common.ament import ament_prefixes

from .errors import BagError

__all__ = ["MessageDefinitionInfo", "jazzy_typestore", "message_definition", "hash_of_definition"]

PathLike = Union[str, "os.PathLike[str]"]


@functools.lru_cache(maxsize=1)
def jazzy_typestore():
    """The rosbags typestore of ROS 2 Jazzy (built once per process)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


@dataclass(frozen=True)
class MessageDefinitionInfo:
    """What a bag connection needs to describe a message type.

    Attributes
    ----------
    msgtype : str
        ``pkg/msg/Name``.
    msgdef : str
        ros2msg text (the type followed by its dependencies); ``''`` when unknown.
    rihs01 : str
        Type hash ``RIHS01_<hex>`` computed from ``msgdef``.
    source : str
        ``'typestore'`` (rosbags' Jazzy store), ``'share'`` (``.msg`` files found in the
        installed packages' share directories) or ``'unknown'`` (no definition: the raw
        CDR bytes are still recorded, but readers cannot decode the topic).
    """

    msgtype: str
    msgdef: str
    rihs01: str
    source: str


def _split_msgtype(msgtype: str) -> Tuple[str, str, str]:
    parts = msgtype.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise BagError(f"message type {msgtype!r} is not of the form 'pkg/msg/Name'")
    return parts[0], parts[1], parts[2]


def _share_file(package: str, kind: str, filename: str, share_dirs: Sequence[Path]) -> Optional[Path]:
    candidates = [*share_dirs, *(prefix / "share" for prefix in ament_prefixes())]
    for share in candidates:
        candidate = share / package / kind / filename
        if candidate.is_file():
            return candidate
    return None


def _share_msg_file(msgtype: str, share_dirs: Sequence[Path]) -> Optional[Path]:
    package, kind, name = _split_msgtype(msgtype)
    return _share_file(package, kind, f"{name}.msg", share_dirs)


def _referenced_types(fielddefs: Mapping[str, Any]) -> set:
    """Names of the complex types that the fields of a typesdict refer to."""
    from rosbags.typesys.base import Nodetype

    found = set()

    def visit(desc: Any) -> None:
        kind, rest = desc
        if kind == Nodetype.NAME:
            found.add(rest)
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            visit(rest[0])

    for _consts, fields in fielddefs.values():
        for _name, desc in fields:
            visit(desc)
    return found


def _register_from_share(msgtype: str, typestore, share_dirs: Sequence[Path]) -> bool:
    """Register ``msgtype`` and its unknown dependencies from ``.msg`` files; True on success."""
    from rosbags.typesys import get_types_from_msg

    pending, collected = [msgtype], {}
    while pending:
        name = pending.pop()
        if name in collected or name in typestore.fielddefs:
            continue
        path = _share_msg_file(name, share_dirs)
        if path is None:
            return False
        types = get_types_from_msg(path.read_text(), name)
        collected.update(types)
        pending.extend(_referenced_types(types))
    typestore.register(collected)
    return True


#: The sections of an ``.action`` file, in order.
ACTION_PARTS = ("Goal", "Result", "Feedback")


def _register_action_from_share(msgtype: str, typestore, share_dirs: Sequence[Path]) -> bool:
    """Register ``pkg/action/<Name>_<Goal|Result|Feedback|FeedbackMessage>`` (and the
    messages its fields need) from ``<Name>.action``; True on success."""
    from rosbags.typesys import get_types_from_msg
    from rosbags.typesys.base import Nodetype

    package, _kind, name = _split_msgtype(msgtype)
    base, _, part = name.rpartition("_")
    if part not in (*ACTION_PARTS, "FeedbackMessage"):
        return False
    path = _share_file(package, "action", f"{base}.action", share_dirs)
    if path is None:
        return False
    sections = [""]
    for line in path.read_text().splitlines():
        if line.strip() == "---":
            sections.append("")
        else:
            sections[-1] += line + "\n"
    if len(sections) != len(ACTION_PARTS):
        return False
    types = {}
    for section, text in zip(ACTION_PARTS, sections):
        # Parsed as pkg/msg/...: a bare type name in a section is a message of the package.
        parsed = get_types_from_msg(text, f"{package}/msg/{base}_{section}")
        types[f"{package}/action/{base}_{section}"] = next(iter(parsed.values()))
    types[f"{package}/action/{base}_FeedbackMessage"] = (
        [],
        [
            ("goal_id", (Nodetype.NAME, "unique_identifier_msgs/msg/UUID")),
            ("feedback", (Nodetype.NAME, f"{package}/action/{base}_Feedback")),
        ],
    )
    for dependency in _referenced_types(types):
        if dependency not in types and dependency not in typestore.fielddefs:
            if not _register_from_share(dependency, typestore, share_dirs):
                return False
    typestore.register(types)
    return True


def _type_text(desc: Any) -> str:
    """The ros2msg spelling of a field type of a typesdict."""
    from rosbags.typesys.base import Nodetype

    kind, rest = desc
    if kind == Nodetype.BASE:
        name, bound = rest
        return f"{name}<={bound}" if bound else name
    if kind == Nodetype.NAME:
        return rest.replace("/msg/", "/")
    inner, size = rest
    if kind == Nodetype.ARRAY:
        return f"{_type_text(inner)}[{size}]"
    return f"{_type_text(inner)}[{f'<={size}' if size else ''}]"


def _msgdef_text(msgtype: str, typestore) -> str:
    """The ros2msg text of ``msgtype`` and every type it contains (``MSG:`` sections), from
    the store's field definitions; also for the ``pkg/action/...`` types, which rosbags'
    own generator does not take."""
    separator = "=" * 80 + "\n"

    def own(name: str) -> str:
        consts, fields = typestore.fielddefs[name]
        lines = [f"{kind} {const}={value}" for const, kind, value in consts]
        lines += [f"{_type_text(desc)} {field}" for field, desc in fields]
        return "\n".join(lines) + "\n"

    order, pending = [], [msgtype]
    while pending:
        name = pending.pop(0)
        if name in order:
            continue
        order.append(name)
        pending += sorted(_referenced_types({name: typestore.fielddefs[name]}))
    text = own(msgtype)
    for name in order[1:]:
        text += f"{separator}MSG: {name.replace('/msg/', '/')}\n{own(name)}"
    return text


def hash_of_definition(msgtype: str, msgdef: str) -> str:
    """rihs01 of a ros2msg definition, as rosbags' reader recomputes it when opening a bag."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(msgdef, msgtype))
    return store.hash_rihs01(msgtype)


def message_definition(
    msgtype: str, typestore=None, share_dirs: Sequence[PathLike] = ()
) -> MessageDefinitionInfo:
    """The ros2msg definition and type hash of ``msgtype`` for a bag connection.

    Looks in rosbags' Jazzy typestore first, then for ``<Name>.msg`` in
    ``<share>/<pkg>/msg/`` for ``share_dirs`` and the ament prefixes
    (:func:`hls_common.ament.ament_prefixes`), and registers what it finds, so later calls
    are fast. When both fail the definition is empty and :attr:`MessageDefinitionInfo.source`
    is ``'unknown'``: the caller should warn and may still record the raw bytes.

    Parameters
    ----------
    msgtype : str
        ``pkg/msg/Name`` (``pkg/Name`` is accepted).
    typestore : rosbags Typestore, optional
        Store to use and extend; default :func:`jazzy_typestore`.
    share_dirs : sequence of path
        Extra share directories to search before the ament index.

    Raises
    ------
    BagError
        ``msgtype`` is not a message type name.
    """
    package, kind, name = _split_msgtype(msgtype)
    msgtype = f"{package}/{kind}/{name}"
    store = jazzy_typestore() if typestore is None else typestore
    source = "typestore"
    dirs = [Path(p) for p in share_dirs]
    if msgtype not in store.fielddefs:
        source = "share"
        register = _register_action_from_share if kind == "action" else _register_from_share
        if not register(msgtype, store, dirs):
            return MessageDefinitionInfo(msgtype, "", hash_of_definition(msgtype, ""), "unknown")
    if kind == "action":
        msgdef = _msgdef_text(msgtype, store)
    else:
        msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
    return MessageDefinitionInfo(msgtype, msgdef, store.hash_rihs01(msgtype), source)
