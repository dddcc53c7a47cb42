"""The node sections of a ROS 2 params file, and which apply to a node, as rcl and rclpy
read them (ROS-free).

The file (rcl_yaml_param_parser, rcl 9.2.0 = Jazzy: src/parse.c parse_key() and
parse_file_events(), src/namespace.c add_name_to_ns(), find_node()):

- every mapping key above `ros__parameters` is one level of a node name, nested keys
  joined with '/' (none added after a key that ends with one): `vcable: {ik_node:
  {ros__parameters: ...}}` is the section `vcable/ik_node`; a key may hold '/' itself
  (`/vcable/ik_node`, `/**/ik_node`).  Each name is checked (_validate_name): tokens of
  letters, digits and '_' not starting with a digit, `*` or `**`, no '//';
- a value above `ros__parameters` is an error ("Cannot have a value before
  ros__parameters"), and so is `ros__parameters` with no node name above it;
- below `ros__parameters`, a mapping is a parameter namespace: `{pid: {p: 1}}` is the
  parameter `pid.p`;
- a node name met again adds to the section of its first appearance (find_node):
  sections keep the order in which their names first appear, and a parameter given twice
  keeps the later value.

Which sections a node takes (rclpy 7.1.3, src/rclpy/node.cpp,
_populate_node_parameters_from_rcl_params(); rclcpp's parameter_map_from() does the
same): a section name gets a leading '/' if it has none, every `/*` becomes the regex
`(/\\w+)` (so `/**` becomes `(/\\w+)*`), and the section applies when that regex matches
the node's whole fully qualified name; the sections that apply are read in file order,
a later value overriding an earlier one.  So `ik_node:` is the node `/ik_node`, not
`/vcable/ik_node`.
"""

import re

import yaml

PARAMS_KEY = 'ros__parameters'
_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*\Z')


class ParamsFileError(ValueError):
    """A file that rcl would refuse; the message says where."""


def read_sections(text):
    """[(node name as written, {parameter: value})] of a params file's text, in rcl's
    order (above).  Raises yaml.YAMLError for invalid YAML, ParamsFileError for a file
    rcl refuses."""
    loader = yaml.SafeLoader(text)
    try:
        root = loader.get_single_node()
        if root is None:
            return []
        if not isinstance(root, yaml.MappingNode):
            raise ParamsFileError('must map node names to ros__parameters')
        sections = {}
        _node_level(loader, root, '', sections)
        return list(sections.items())
    finally:
        loader.dispose()


def _node_level(loader, mapping, prefix, sections):
    for key_node, value_node in mapping.value:
        key = _key(key_node)
        if key == PARAMS_KEY:
            if not prefix:
                raise ParamsFileError(f'{PARAMS_KEY} with no node name above it (line '
                                      f'{key_node.start_mark.line + 1})')
            _check_name(prefix)
            if not isinstance(value_node, yaml.MappingNode):
                raise ParamsFileError(f'section {prefix!r}: {PARAMS_KEY} needs a map of '
                                      f'parameters (line {value_node.start_mark.line + 1})')
            _parameter_level(loader, value_node, '', sections.setdefault(prefix, {}))
        elif isinstance(value_node, yaml.MappingNode):
            joined = prefix + ('' if not prefix or prefix.endswith('/') else '/') + key
            _node_level(loader, value_node, joined, sections)
        else:
            raise ParamsFileError(f'{(prefix + "/" if prefix else "") + key!r} has a value '
                                  f'but no {PARAMS_KEY} above it (line '
                                  f'{value_node.start_mark.line + 1})')


def _parameter_level(loader, mapping, prefix, parameters):
    for key_node, value_node in mapping.value:
        name = prefix + _key(key_node)
        if isinstance(value_node, yaml.MappingNode):
            _parameter_level(loader, value_node, name + '.', parameters)
        else:
            parameters[name] = loader.construct_object(value_node, deep=True)


def _key(node):
    if not isinstance(node, yaml.ScalarNode) or not node.value:
        raise ParamsFileError(f'a key must be a name (line {node.start_mark.line + 1})')
    return node.value


def _check_name(name):
    """rcl's _validate_name: '/**' and '/*' as they are, else every token valid or a
    wildcard."""
    for token in (name[1:] if name.startswith('/') else name).split('/'):
        if token not in ('*', '**') and not _TOKEN.match(token):
            raise ParamsFileError(f'section {name!r} is not a node name: {token!r} is not a '
                                  'token (letters, digits, _; not starting with a digit), * '
                                  'or **')


def applies(name, fqn):
    """Whether the section `name` applies to the node whose fully qualified name is
    `fqn` (rclpy's regex, above)."""
    absolute = name if name.startswith('/') else '/' + name
    pattern = ''.join('(/\\w+)*' if token == '**' else '(/\\w+)' if token == '*'
                      else '/' + re.escape(token) for token in absolute[1:].split('/'))
    # ASCII: std::regex's \w is [A-Za-z0-9_].
    return re.fullmatch(pattern, fqn, re.ASCII) is not None


def is_wildcard(name):
    """A section that names no node by its own name (its last token a wildcard)."""
    return name.rsplit('/', 1)[-1] in ('*', '**')
