"""The suite's one reader of ROS 2 params files, with one set of rules for every node and command.

Each node's defaults live in ``config/<node>.yaml`` of its package, in the params-file
format that ``--ros-args --params-file`` takes::

    design_node:
      ros__parameters:
        plant:
          mass_kg: 0.49

Nested mappings become dotted ROS parameter names (``plant.mass_kg``). The node declares
its parameters from the file and the project's commands read the same file with
:func:`load_ros_params`, so both see the same values.

Rules (those of ``rcl``'s parser where ROS has one)
---------------------------------------------------
* Sections: a top-level key is a node name (``design_node``, ``/design_node``), a fully
  qualified name (``/x/ballscrew_sim``) or a pattern with ``*`` (one name token) and ``**``
  (any number of tokens, ``/**`` is every node). A key without a leading ``/`` is taken
  from the root, as rcl does. Namespaces may also be written as nested keys
  (``x: {ballscrew_sim: {ros__parameters: ...}}``). A section applies when its name matches
  the node's fully qualified name; wildcard sections are applied first, so a node's own
  section wins.
* Values: ``1e-4`` and ``5.0e3`` are floats (YAML 1.2 and ROS; PyYAML's YAML 1.1 would
  read them as strings); arrays hold scalars of one kind; null, empty mappings and
  non-finite numbers are refused.
* Names: :func:`check_known` refuses a name a node does not have, with the closest known
  name ("did you mean ...?"), so a typo never passes silently.
* Size: a file above :data:`MAX_PARAMS_FILE_BYTES` is refused before it is parsed (a
  10 MB file took minutes to parse: the wrong file, not parameters); :func:`check_file_size`
  applies the same limit to the files a node is given on its command line.

Every error is a :class:`~hls_common.errors.ParameterFileError` (or the ``error`` class a
caller passes) naming the file and the key.
"""

from __future__ import annotations

import difflib
import math
import re
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Type, Union

import yaml

from .errors import ParameterError, ParameterFileError

__all__ = [
    "RosParams",
    "parse_ros_value",
    "flatten_parameters",
    "load_ros_params",
    "load_node_params",
    "check_known",
    "section_applies",
    "section_names",
    "parameter_comments",
    "nest_parameters",
    "dump_params_file",
    "MAX_PARAMS_FILE_BYTES",
    "check_file_size",
    "read_yaml_mapping",
]

PathLike = Union[str, Path]

_PARAMETERS_KEY = "ros__parameters"

#: The largest params file read [bytes]: the suite's own are a few kB, a machine's with its
#: gains and every axis some tens of kB.
MAX_PARAMS_FILE_BYTES = 2**20


def check_file_size(path: PathLike) -> None:
    """Refuse a params file above :data:`MAX_PARAMS_FILE_BYTES` before anything parses it.

    Raises
    ------
    ParameterFileError
        Naming the file, its size and the limit.
    """
    try:
        size = Path(path).stat().st_size
    except OSError as exc:
        raise ParameterFileError(str(path), f"cannot read the parameters file ({exc.strerror})") from exc
    if size > MAX_PARAMS_FILE_BYTES:
        raise ParameterFileError(
            str(path),
            f"is {size / 2**20:.1f} MiB; a parameters file may have at most "
            f"{MAX_PARAMS_FILE_BYTES // 2**20} MiB (the suite's own have a few kB): "
            "is it the right file? (refused before parsing it)",
        )


class RosParams(dict):
    """Flat ``{dotted_name: value}`` parameters read from a file.

    A plain ``dict`` except that a missing key raises :class:`ParameterFileError` naming
    the file and the key, instead of a bare ``KeyError``.
    """

    def __init__(self, values: Mapping[str, Any], source: str) -> None:
        super().__init__(values)
        self.source = source

    def __missing__(self, key: str) -> Any:
        raise ParameterFileError(f"{self.source}:{key}", f"the parameters file has no key {key!r}")


class _RosYamlLoader(yaml.SafeLoader):
    """SafeLoader that reads ``1e-4`` and ``1.0e3`` as floats, as the ROS params parser does.

    PyYAML follows YAML 1.1, where a float needs a dot and a signed exponent, so ``1e-4``
    and ``5.0e3`` would be strings and a command and a node would disagree about a file.
    """


_RosYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def parse_ros_value(text: str) -> Any:
    """Parse one parameter value written in YAML (``-p NAME:=VALUE``, ``--set NAME=VALUE``).

    Raises
    ------
    yaml.YAMLError
        Malformed YAML.
    """
    return yaml.load(text, Loader=_RosYamlLoader)  # noqa: S506 (SafeLoader subclass)


def flatten_parameters(tree: Mapping[str, Any], source: str, prefix: str = "") -> Dict[str, Any]:
    """Flatten nested ``ros__parameters`` mappings into dotted names.

    Parameters
    ----------
    tree : mapping
        The content of a ``ros__parameters`` section.
    source : str
        Where ``tree`` came from, for error messages.
    prefix : str
        Dotted prefix of ``tree`` (used in recursion).

    Returns
    -------
    dict
        ``{'plant.mass_kg': 0.49, ...}``. Lists stay lists.

    Raises
    ------
    ParameterFileError
        A key is not a string, a mapping is empty, or a value is not a ROS parameter value
        (null, non-finite, nested lists, mappings inside lists).
    """
    flat: Dict[str, Any] = {}
    for key, value in tree.items():
        if not isinstance(key, str) or not key:
            raise ParameterFileError(
                f"{source}:{prefix or '<root>'}", f"parameter names must be non-empty strings, got {key!r}"
            )
        name = f"{prefix}.{key}" if prefix else key
        if isinstance(value, Mapping):
            if not value:
                raise ParameterFileError(f"{source}:{name}", "is an empty mapping")
            flat.update(flatten_parameters(value, source, name))
        elif isinstance(value, list):
            if any(isinstance(item, (list, dict)) or item is None for item in value):
                raise ParameterFileError(
                    f"{source}:{name}",
                    "ROS parameter arrays hold scalars of one type; nested lists, mappings "
                    "and nulls are not allowed",
                )
            if any(isinstance(item, float) and not math.isfinite(item) for item in value):
                raise ParameterFileError(f"{source}:{name}", f"holds a non-finite number: {value!r}")
            flat[name] = list(value)
        elif value is None:
            raise ParameterFileError(f"{source}:{name}", "has no value (null)")
        elif isinstance(value, float) and not math.isfinite(value):
            raise ParameterFileError(f"{source}:{name}", f"is {value!r}; values must be finite")
        else:
            flat[name] = value
    return flat


def _fully_qualified(node_name: str, namespace: str) -> str:
    if node_name.startswith("/"):
        return node_name
    namespace = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{namespace}/{node_name}"


def _pattern(section: str) -> "re.Pattern[str]":
    """rcl's matching: ``/*`` is one name token, ``/**`` any number of them."""
    name = section if section.startswith("/") else "/" + section
    regex = ""
    for part in re.split(r"(/\*\*|/\*)", name):
        if part == "/**":
            regex += r"(?:/[A-Za-z0-9_~]+)*"
        elif part == "/*":
            regex += r"/[A-Za-z0-9_~]+"
        else:
            regex += re.escape(part)
    return re.compile(regex)


def section_applies(section: str, node_name: str, namespace: str = "/") -> bool:
    """Whether the params-file section ``section`` sets parameters of the node.

    Parameters
    ----------
    section : str
        A top-level (or namespace-joined) key of a params file.
    node_name : str
        The node's name, or its fully qualified name (starting with ``/``).
    namespace : str
        The node's namespace (ignored when ``node_name`` is fully qualified).
    """
    return _pattern(section).fullmatch(_fully_qualified(node_name, namespace)) is not None


def _sections(
    document: Mapping[Any, Any], source: str, prefix: str = ""
) -> List[Tuple[str, Mapping[str, Any]]]:
    """``(section name, ros__parameters mapping)`` of every section, namespaces joined."""
    found = []
    for key, body in document.items():
        name = f"{prefix}/{str(key).strip('/')}" if prefix else str(key)
        if not isinstance(body, Mapping):
            raise ParameterFileError(f"{source}:{name}", "section must contain a 'ros__parameters' mapping")
        if _PARAMETERS_KEY in body:
            params = body[_PARAMETERS_KEY]
            if params is not None and not isinstance(params, Mapping):
                raise ParameterFileError(
                    f"{source}:{name}.{_PARAMETERS_KEY}", f"must be a mapping, got {type(params).__name__}"
                )
            found.append((name, params or {}))
            if len(body) > 1:
                extra = sorted(str(k) for k in body if k != _PARAMETERS_KEY)
                raise ParameterFileError(f"{source}:{name}", f"has keys beside 'ros__parameters': {extra}")
        else:
            found.extend(_sections(body, source, name if name.startswith("/") else "/" + name))
    return found


def section_names(path: PathLike) -> List[str]:
    """The section names of a params file, namespace keys joined (``/x/ballscrew_sim``).

    Raises
    ------
    ParameterFileError
        The file is unreadable or malformed.
    """
    return [name for name, _params in _sections(_read_document(path), str(path))]


def read_yaml_mapping(path: PathLike) -> Mapping[Any, Any]:
    """A YAML file whose top level is a mapping, read with the params files' value rules
    (``1e-4`` a float): for the suite's other YAML formats (the axis file).

    Raises
    ------
    ParameterFileError
        The file is unreadable, not valid YAML, or not a mapping at the top.
    """
    return _read_document(path)


def _read_document(path: PathLike) -> Mapping[Any, Any]:
    source = str(path)
    check_file_size(path)
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ParameterFileError(source, f"cannot read the parameters file ({exc.strerror})") from exc
    try:
        document = yaml.load(text, Loader=_RosYamlLoader)  # noqa: S506 (SafeLoader subclass)
    except yaml.YAMLError as exc:
        raise ParameterFileError(source, f"is not valid YAML: {exc}") from exc
    if not isinstance(document, Mapping):
        raise ParameterFileError(
            source,
            "must be a mapping of node names to {ros__parameters: ...} sections, "
            f"got {type(document).__name__}",
        )
    return document


def load_ros_params(
    path: PathLike, node_name: str, namespace: str = "/", *, required: bool = True
) -> RosParams:
    """Read a ROS 2 params file and return the parameters of one node, flattened.

    Parameters
    ----------
    path : str or Path
        A params file (see the module docstring for the section rules).
    node_name : str
        Node name (``'design_node'``), or its fully qualified name (``'/x/ballscrew_sim'``).
    namespace : str
        The node's namespace, when ``node_name`` is not fully qualified.
    required : bool
        Refuse a file with no section for the node (default). With ``False`` such a file
        gives no parameters (a file with sections for other nodes of a graph).

    Returns
    -------
    RosParams
        ``{dotted_name: value}``; looking up a missing key raises
        :class:`ParameterFileError` naming the file and the key.

    Raises
    ------
    ParameterFileError
        The file is missing or unreadable, is not valid YAML, has no section for the node
        (with ``required``), or a section lacks ``ros__parameters`` or holds values ROS
        cannot represent.
    """
    source = str(path)
    sections = _sections(_read_document(path), source)
    matching = [(name, params) for name, params in sections if section_applies(name, node_name, namespace)]
    if not matching and required:
        raise ParameterFileError(
            source,
            f"has no section for node {_fully_qualified(node_name, namespace)!r} "
            f"(or '/**'); found {[name for name, _ in sections]}",
        )
    # Wildcard sections first, so that the node's own section wins.
    matching.sort(key=lambda item: "*" not in item[0])
    flat: Dict[str, Any] = {}
    for _name, params in matching:
        flat.update(flatten_parameters(params, source))
    return RosParams(flat, source)


def check_known(
    params: Iterable[str],
    known: Iterable[str],
    *,
    what: str = "parameter",
    source: str = "",
    error: Type[ParameterError] = ParameterError,
) -> None:
    """Refuse a name that is not in ``known``: typos would otherwise be ignored.

    Parameters
    ----------
    params : iterable of str
        Names to check (a mapping's keys).
    known : iterable of str
        The names the node or command has.
    what : str
        What a name is, for the message (``'design parameter'``).
    source : str
        Prefix of the parameter in the error (a file, ``'-p'``).
    error : type
        :class:`ParameterError` subclass to raise.

    Raises
    ------
    ParameterError
        (``error``) naming the first unknown name and the closest known one.
    """
    known = list(known)
    known_set = set(known)
    for name in params:
        if name not in known_set:
            close = difflib.get_close_matches(str(name), known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            where = f"{source}:{name}" if source else str(name)
            raise error(where, f"is not a {what}{hint}")


def load_node_params(
    defaults_path: PathLike,
    node_name: str,
    params_files: Sequence[PathLike] = (),
    *,
    namespace: str = "/",
    extra_names: Sequence[str] = (),
    what: str = "parameter",
) -> RosParams:
    """A node's parameters: its package's defaults file overlaid by other params files.

    Parameters
    ----------
    defaults_path : path
        The package's ``config/<node>.yaml``: every parameter the node has, with its default.
    node_name : str
        Section to read (name or fully qualified name).
    params_files : sequence of path
        Files whose values replace the defaults, in order (later ones win); each may list a
        subset, and may hold sections for other nodes.
    namespace : str
        The node's namespace.
    extra_names : sequence of str
        Names the node has without a default (they may appear in ``params_files`` only).
    what : str
        What a name is, for the "not a ..." message.

    Raises
    ------
    ParameterFileError
        A file is unreadable or malformed, or one of ``params_files`` has no section for the
        node at all.
    ParameterError
        A file names a parameter the node does not have ("did you mean ...?").
    """
    flat = load_ros_params(defaults_path, node_name, namespace)
    known = [*flat, *extra_names]
    for path in params_files:
        overlay = load_ros_params(path, node_name, namespace)
        check_known(overlay, known, what=what, source=str(path))
        flat.update(overlay)
    return RosParams(flat, str(defaults_path))


def nest_parameters(flat: Mapping[str, Any]) -> Dict[str, Any]:
    """Inverse of :func:`flatten_parameters`: ``{'a.b': 1}`` -> ``{'a': {'b': 1}}``."""
    nested: Dict[str, Any] = {}
    for dotted, value in flat.items():
        parts = dotted.split(".")
        level = nested
        for part in parts[:-1]:
            level = level.setdefault(part, {})
        level[parts[-1]] = value
    return nested


def dump_params_file(sections: Mapping[str, Mapping[str, Any]], path: PathLike) -> Path:
    """Write ``{node_name: {dotted_name: value}}`` as a params file that ROS and this module read.

    Floats are written so that they read back as floats (``1e-04`` would come back a
    string from PyYAML's own loader, ``0.0001`` does not).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    document = {node: {_PARAMETERS_KEY: nest_parameters(params)} for node, params in sections.items()}
    path.write_text(yaml.safe_dump(document, sort_keys=True))
    return path


_KEY = re.compile(r"^(\s*)([A-Za-z0-9_~/*]+):(.*)$")


def _trailing_comment(text: str) -> str:
    # A value may be a quoted string holding '#'; comments start at ' #' outside quotes.
    quote = None
    for i, ch in enumerate(text):
        if ch in "'\"":
            quote = None if quote == ch else (quote or ch)
        elif ch == "#" and quote is None and (i == 0 or text[i - 1].isspace()):
            return text[i + 1 :].strip()
    return ""


def parameter_comments(path: Union[str, Path], root: str = _PARAMETERS_KEY) -> Dict[str, str]:
    """``{dotted name: comment}`` of the ``ros__parameters`` of a params file (or of the
    mapping under the top-level key ``root`` of another YAML file, such as ``axis``).

    The comment of a key is the one on its line, else the block of comment lines directly
    above it, else (inside a group) the first block of its group (the comment that
    introduces, e.g., the ``plant`` keys); indented comment lines that follow a key
    continue its comment. A key with none gets ``''``.
    """
    stack: List[Tuple[int, str]] = []
    group_comment: Dict[Tuple[str, ...], str] = {}
    found: Dict[str, str] = {}
    block: List[str] = []
    last_leaf: Optional[Tuple[str, int]] = None
    inside = False
    for raw in Path(path).read_text().splitlines():
        stripped = raw.strip()
        if not stripped:
            block, last_leaf = [], None
            continue
        indent = len(raw) - len(raw.lstrip())
        if stripped.startswith("#"):
            text = stripped.lstrip("#").strip()
            if last_leaf is not None and indent > last_leaf[1] and not block:
                found[last_leaf[0]] = f"{found[last_leaf[0]]} {text}".strip()
            else:
                last_leaf = None
                block.append(text)
            continue
        match = _KEY.match(raw)
        if not match:
            block, last_leaf = [], None
            continue
        key, rest = match.group(2), match.group(3)
        while stack and stack[-1][0] >= indent:
            stack.pop()
        if key == root:
            inside, stack = True, []
            stack.append((indent, key))
            block = []
            continue
        path_keys = tuple(k for _i, k in stack if k != root)
        comment = " ".join(block).strip()
        trailing = _trailing_comment(rest)
        value = rest.strip()
        if trailing:
            value = value[: len(value) - len(trailing)].rstrip().rstrip("#").rstrip()
        if inside and comment and path_keys not in group_comment:
            group_comment[path_keys] = comment
        if inside and value:
            name = ".".join((*path_keys, key))
            # The opening comment of a group (plant, friction) describes its keys; the
            # file's top-level keys each need their own.
            found[name] = trailing or comment or (group_comment.get(path_keys, "") if path_keys else "")
            last_leaf = (name, indent)
        else:
            stack.append((indent, key))
            if inside and trailing:
                # "plant:  # Eq. 1" introduces its keys like a comment block above them.
                group_comment[(*path_keys, key)] = trailing
            last_leaf = None
        block = []
    return found
