"""Every link and every command that README.md and docs/ show works.

Links: each relative markdown link or image, `[text](target)`, of README.md,
bags/README.md and docs/**/*.md names an existing file or folder of the repository, and
its `#anchor` a heading of the target, slugged as GitHub slugs headings (github-slugger:
the heading's text lower-cased, every character but letters, marks, numbers, `_`, `-`
and spaces dropped, each space a hyphen; a repeated slug gets -1, -2, ...).

Commands: every line of a code block (fenced or indented) and every code span is split
into shell words (shlex, with pipes, redirections and `&` as separators); where a
command starts (a segment's first word after any VAR=value) it is checked against
reality:
- `make X`: the Makefile has the target X;
- a console script, bare or `.venv/bin/X` or `ros2 run vcable_ros X`: setup.py declares
  it (a `.venv/bin/X` the venv has of its own, python or pip, is not one), and every
  option before `--ros-args` appears in its `--help` (run through the installed entry
  point with the venv's python, once per executable); a code block that starts
  `vcable_*` or `*_node` names a console script;
- after `--ros-args`: every `-p [node:]name:=value` names a parameter that the node
  declares (params.NODE_SPECS; vcable_bringup's own rule check, a node run alone only
  the plain form, which rcl gives it), a `--params-file` path exists, and a node run alone
  has `-r __ns:=/vcable` (no node hard-codes its namespace: without it, it is in `/`);
- `ros2 launch vcable_ros F`: launch/F exists.

Blocks of shell: README's tour and every block that starts one of the package's nodes
run as written, their nodes up in /vcable and the names of the prose around them on the
live graph, then stopped with SIGINT, every process exiting 0
(test_the_page_runs_as_written); blocks with a `ros2` command cannot run here.
"""

import functools
import itertools
import os
import re
import shlex
import signal
import subprocess
import sys
import unicodedata
from dataclasses import dataclass, field
from importlib.metadata import distribution
from operator import itemgetter
from pathlib import Path

import pytest

from support.package_files import BIN, ROOT, executables
from support.processes import children
from vcable_ros.contract import NAMESPACE
from vcable_ros.nodes.bringup import NODE_SCHEMAS, WINCH_NODE_NAMES
from vcable_ros.param_rules import END_OF_ROS_ARGS, ROS_ARGS, own_arguments, param_rules
from vcable_ros.params import NODE_SPECS

PAGES = sorted([ROOT / 'README.md', ROOT / 'bags' / 'README.md', *(ROOT / 'docs').rglob('*.md')])
FRONT_PAGE_LIMIT = 8500    # bytes: README.md is a front page, the reference is in docs/
FENCE = re.compile(r'^ {0,3}(```|~~~)')
LINK = re.compile(r'!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+"[^"]*")?\s*\)')
CODE_SPAN = re.compile(r'(`+)(.+?)\1', re.S)
SEPARATORS = set('|&;<>()')
VENV_BIN = re.compile(r'^(?:\./)?\.venv/bin/')
PACKAGE = 'vcable_ros'
NAMESPACE_PATH = f'/{NAMESPACE}'


def read(page):
    return page.read_text(encoding='utf-8')


def runs(text):
    """The page's lines as runs, [(language, lines)]: one run of code lines per fenced or
    indented code block, its language the fence's info string ('' if none; 'indented'),
    the prose between them with language None (a fence line is a blank prose line)."""
    tagged = []
    fenced = None
    previous_blank = True
    for line in text.split('\n'):
        fence = FENCE.match(line)
        if fence:
            fenced = line[fence.end():].strip() if fenced is None else None
            tagged.append((None, ''))
        elif fenced is not None or (line.startswith(('    ', '\t')) and previous_blank
                                    and line.strip()):
            tagged.append((fenced if fenced is not None else 'indented', line))
            # An indented block goes on while lines stay indented.
            previous_blank = fenced is None
            continue
        else:
            tagged.append((None, line))
        previous_blank = not line.strip()
    return [(language, [line for _, line in group])
            for language, group in itertools.groupby(tagged, key=itemgetter(0))]


def joined(lines):
    """Code lines, a line continued with a backslash joined to the next."""
    result = []
    for line in lines:
        if result and result[-1].endswith('\\'):
            result[-1] = result[-1][:-1] + ' ' + line.strip()
        else:
            result.append(line)
    return result


def split_blocks(text):
    """(prose, code lines): the page without its code blocks, and the lines of its fenced
    and indented code blocks, a line continued with a backslash joined to the next."""
    pieces = runs(text)
    prose = [line if language is None else '' for language, lines in pieces for line in lines]
    return '\n'.join(prose), [line for language, lines in pieces if language is not None
                              for line in joined(lines)]


def prose_without_code_spans(text):
    return CODE_SPAN.sub('', split_blocks(text)[0])


# ---- links


def slug(heading):
    """GitHub's anchor of a heading (github-slugger, on the rendered text)."""
    text = re.sub(r'!?\[([^\]]*)\]\([^)]*\)', r'\1', heading)   # links: their text
    text = text.replace('`', '').replace('*', '').strip().lower()
    kept = ''.join(c for c in text if c in ' -_' or unicodedata.category(c)[0] in 'LMN')
    return kept.replace(' ', '-')


@functools.cache
def anchors(page):
    found, seen = set(), {}
    for line in split_blocks(read(page))[0].split('\n'):
        heading = re.match(r'^ {0,3}#{1,6}\s+(.*?)\s*#*\s*$', line)
        if heading:
            base = slug(heading.group(1))
            count = seen.get(base, 0)
            seen[base] = count + 1
            found.add(base if count == 0 else f'{base}-{count}')
    return found


def links(page):
    return [match.group(1) for match in LINK.finditer(prose_without_code_spans(read(page)))]


def test_the_slugs_are_githubs():
    assert slug('6. Dynamics and cable tensions (`dynamics.py`, beyond the paper)') == \
        '6-dynamics-and-cable-tensions-dynamicspy-beyond-the-paper'
    assert slug("Worked example: the paper's mechanism at α = 0.7") == \
        'worked-example-the-papers-mechanism-at-α--07'
    assert slug('8. vcable_record: highest lossless rate') == \
        '8-vcable_record-highest-lossless-rate'
    assert slug('Feeding a ros2_control JointTrajectoryController') == \
        'feeding-a-ros2_control-jointtrajectorycontroller'


def test_links_are_read_from_prose_only():
    text = 'a [b](c.md) `[d](e.md)`\n\n```\n[f](g.md)\n```\n\n    [h](i.md)\n![j](k.png#l)\n'
    assert LINK.findall(prose_without_code_spans(text)) == ['c.md', 'k.png#l']


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    broken = []
    for target in links(page):
        if re.match(r'^[a-z][a-z0-9+.-]*:', target):      # http:, https:, mailto:
            continue
        path, _, anchor = target.partition('#')
        resolved = (page.parent / path).resolve() if path else page
        if not resolved.exists() or ROOT not in [resolved, *resolved.parents]:
            broken.append(f'{target}: no file {resolved}')
        elif anchor and (resolved.suffix != '.md' or anchor not in anchors(resolved)):
            broken.append(f'{target}: no heading #{anchor} in {resolved.relative_to(ROOT)}')
    assert not broken, f'{page.relative_to(ROOT)}: ' + '; '.join(broken)


# ---- commands


def make_targets():
    return set(re.findall(r'^([a-z][\w.-]*):(?!=)', read(ROOT / 'Makefile'), re.M))


@functools.cache
def console_scripts():
    """{name: (module, function)} of the installed entry points; setup.py's EXECUTABLES."""
    scripts = {entry.name: (entry.module, entry.attr)
               for entry in distribution(PACKAGE).entry_points
               if entry.group == 'console_scripts'}
    assert set(scripts) == set(executables()), 'the venv is not installed from this setup.py'
    return scripts


@functools.cache
def help_text(name):
    """`name --help`, through its entry point, in a subprocess of the venv's python."""
    module, function = console_scripts()[name]
    result = subprocess.run(
        [sys.executable, '-c', f'import sys; sys.argv[0] = {name!r}; '
         f'from {module} import {function}; sys.exit({function}())', '--help'],
        capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert result.returncode == 0, f'{name} --help: {result.stderr}'
    return result.stdout


def shell_words(snippet):
    """One line of shell as words and separators (`&`, `|`, `;`, ...), its comment dropped.
    A `|` inside a word (`constant|smooth`, a synopsis's alternatives) is not a pipe."""
    lexer = shlex.shlex(re.sub(r'(?<=\S)\|(?=\S)', '/', snippet), posix=True,
                        punctuation_chars=True)
    lexer.whitespace_split = True
    return list(lexer)


def commands(snippet):
    """The commands of one line of shell: lists of words, split at separators."""
    segments = [[]]
    for word in shell_words(snippet):
        if set(word) <= SEPARATORS:
            segments.append([])
        else:
            segments[-1].append(word)
    for words in segments:
        while words and re.match(r'^[A-Z_][A-Z0-9_]*=', words[0]):
            words.pop(0)
        if words:
            yield words


def executable(words):
    """(console script, its arguments) if the command runs one of the package's, else None.
    A `.venv/bin/X` is one unless the venv has X of its own (python, pip)."""
    if words[:3] == ['ros2', 'run', PACKAGE] and len(words) > 3:
        return words[3], words[4:]
    name = VENV_BIN.sub('', words[0])
    if name in console_scripts() or (name != words[0] and not (BIN / name).exists()):
        return name, words[1:]
    return None


def looks_like_an_executable(word):
    return bool(re.match(r'^(vcable_\w+|\w+_node)$', VENV_BIN.sub('', word)))


def remaps(arguments):
    """The values of every -r/--remap of a command's ROS arguments."""
    return [value for flag, value in zip(arguments, arguments[1:]) if flag in ('-r', '--remap')]


def check_ros_args(name, arguments):
    """What is wrong with the ROS arguments (after `--ros-args`) of a console script."""
    problems = []
    if name in NODE_SPECS and f'__ns:={NAMESPACE_PATH}' not in remaps(arguments):
        problems.append(f'{name} runs in /: a node run alone needs -r __ns:={NAMESPACE_PATH} '
                        '(no node hard-codes its namespace)')
    rules = param_rules([ROS_ARGS, *arguments])
    if name == 'vcable_bringup':
        from vcable_ros.nodes.bringup import FIXED
        try:
            own_arguments(rules, NODE_SCHEMAS, FIXED)
        except ValueError as error:
            problems.append(str(error))
    elif name in NODE_SPECS:
        for rule in rules:
            if rule.node:
                problems.append(f'-p {rule}: a node run alone takes no node name (rcl '
                                f'gives the rule to no node in a namespace): -p {rule.name}:=...')
            else:
                try:
                    own_arguments([rule], {name: name})
                except ValueError as error:
                    problems.append(str(error))
    elif rules:
        problems.append(f'{name} has no ROS parameters: {rules}')
    for flag, value in zip(arguments, arguments[1:]):
        # `$X` and a placeholder (NAME in bags/NAME.yaml) stand for any file.
        if flag == '--params-file' and '/' in value and not re.search(r'^\$|\b[A-Z]+\b', value):
            if not (ROOT / value).is_file():
                problems.append(f'--params-file {value}: no such file')
    return problems


def check_command(words, in_code_block):
    """What is wrong with one command, as strings."""
    if words[0] == 'make':
        targets = [w for w in words[1:] if not w.startswith('-') and '=' not in w]
        return [f'make {t}: no such target' for t in targets if t not in make_targets()]
    if words[:3] == ['ros2', 'launch', PACKAGE] and len(words) > 3:
        return [] if (ROOT / 'launch' / words[3]).is_file() else [f'no launch/{words[3]}']
    found = executable(words)
    if found is None:
        unknown = in_code_block and looks_like_an_executable(words[0])
        return [f'{words[0]}: not a console script of setup.py'] if unknown else []
    name, arguments = found
    if name not in console_scripts():
        return [f'{name}: not a console script of setup.py']
    own, ros = arguments, None
    if ROS_ARGS in arguments:
        at = arguments.index(ROS_ARGS)
        own, ros = arguments[:at], arguments[at + 1:]
        if END_OF_ROS_ARGS in ros:
            ros = ros[:ros.index(END_OF_ROS_ARGS)]
    problems = []
    options = [word.strip('[]').split('=')[0] for word in own]
    for option in options:
        if re.match(r'^(--[a-z][\w-]*|-[A-Za-z])$', option) and not re.search(
                rf'(?<![\w-]){re.escape(option)}(?![\w-])', help_text(name)):
            problems.append(f'{name} {option}: not in `{name} --help`')
    return problems + ([] if ros is None else check_ros_args(name, ros))


def shown_commands(page):
    """(line of shell, whether it is from a code block) for every command-like snippet."""
    prose, code = split_blocks(read(page))
    spans = [re.sub(r'\s+', ' ', match.group(2)).strip() for match in CODE_SPAN.finditer(prose)]
    for snippet, in_code_block in [*((line, True) for line in code),
                                   *((span, False) for span in spans)]:
        first = snippet.split()[0] if snippet.split() else ''
        if first == 'make' or first == 'ros2' or looks_like_an_executable(first) or \
                VENV_BIN.match(first) or ' --ros-args' in snippet:
            yield snippet, in_code_block


def test_commands_are_read_as_a_shell_reads_them():
    line = 'A=1 .venv/bin/vcable_ik --samples 3 > cycle.csv  # one [--x] cycle'
    assert list(commands(line)) == [['.venv/bin/vcable_ik', '--samples', '3'], ['cycle.csv']]
    assert list(commands('vcable_ik --profile constant|smooth [--samples N] | head')) == [
        ['vcable_ik', '--profile', 'constant/smooth', '[--samples', 'N]'], ['head']]
    assert executable(['ros2', 'run', 'vcable_ros', 'ik_node', '--ros-args']) == \
        ('ik_node', ['--ros-args'])
    assert check_command(['vcable_ik', '--no-such-option'], True) == [
        'vcable_ik --no-such-option: not in `vcable_ik --help`']
    assert check_command(['make', 'runn'], False) == ['make runn: no such target']
    assert check_command(['vcable_iq'], True) == ['vcable_iq: not a console script of setup.py']
    assert check_command(['ik_node', '--ros-args', '-p', 'ik_node:speed_max:=1.0'], True)
    assert check_command(['vcable_bringup', '--ros-args', '-p', 'trajectory_node.cycles:=1'],
                         True)
    assert not check_command(['vcable_bringup', '--ros-args', '-p',
                              'trajectory_node:cycles:=1'], True)
    assert check_command(['.venv/bin/ik_node', '--ros-args', '--params-file',
                          'config/vcable.yaml'], True) == [
        'ik_node runs in /: a node run alone needs -r __ns:=/vcable (no node hard-codes its '
        'namespace)']
    assert not check_command(['ik_node', '--ros-args', '-r', '__ns:=/vcable'], True)
    assert executable(['.venv/bin/python', '-m', 'bags.record_all']) is None


def test_the_readme_is_a_front_page():
    assert len((ROOT / 'README.md').read_bytes()) < FRONT_PAGE_LIMIT
    readme = read(ROOT / 'README.md')
    for command in ('make run', 'make test'):
        assert f'\n{command} ' in readme
    for page in ('nodes', 'stream', 'bags', 'tensions', 'mobility', 'performance',
                 'development'):
        assert f'(docs/{page}.md)' in readme, page


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_command_shown_works(page):
    problems = []
    for snippet, in_code_block in shown_commands(page):
        try:
            for words in commands(snippet):
                problems += [f'{snippet!r}: {problem}'
                             for problem in check_command(words, in_code_block)]
        except ValueError as error:     # shlex: an unclosed quote
            problems.append(f'{snippet!r}: {error}')
    assert not problems, f'{page.relative_to(ROOT)}:\n' + '\n'.join(problems)


def test_the_pages_show_every_kind_of_command():
    """The scan sees what it checks: make targets, options, ROS parameter rules, ros2 run."""
    shown = [words for page in PAGES for snippet, _ in shown_commands(page)
             for words in commands(snippet)]
    assert {'run', 'test', 'bench'} <= {w[1] for w in shown if w[0] == 'make' and len(w) > 1}
    assert any(w[:3] == ['ros2', 'run', PACKAGE] for w in shown)
    run = [executable(w) for w in shown if executable(w)]
    assert any(name == 'vcable_validate' and '--tensions' in args for name, args in run)
    assert any(name == 'vcable_bringup' and any(a.startswith('trajectory_node:') for a in args)
               for name, args in run)


# ---- the blocks of shell, run as written


STARTS_NODES = {**{name: (name,) for name in NODE_SPECS}, 'vcable_record': ('vcable_recorder',),
                'vcable_bringup': tuple(NODE_SCHEMAS)}   # console script: the nodes it starts
SHELL = ('sh', 'bash', 'indented')     # the code blocks that may be shell
TOUR = (ROOT / 'README.md', 'A five-minute tour')   # the section whose every block runs
HEADING = re.compile(r'^ {0,3}(#{1,6})\s+(.*?)\s*#*\s*$')
SHELL_TAG = re.compile(r'#.*\bshell (\d+)')
ROS_NAME = re.compile(rf'(?<![\w/.-]){NAMESPACE_PATH}(?:/[A-Za-z_]\w*)+(?![\w<])')
MOTION_STARTED = 'motion started'
GRAPH_TIMEOUT = 30.0    # s for a block's nodes to come up (slow imports, a loaded machine)
END_TIMEOUT = 60.0      # s for a shell that starts no node to end (`make run`: a 22 s cycle)
STOP_TIMEOUT = 15.0     # s for a shell and its nodes to end after SIGINT
EXIT = '[docs test] exit'


def ros_names(snippets):
    """{name: what it must be} for every /vcable name of the snippets: a node, topic or
    service ('name'); the node a `ros2 lifecycle` command names, a managed node (its
    change_state service); what `ros2 service call` calls, a service."""
    wanted = {}
    for snippet in snippets:
        for name in ROS_NAME.findall(snippet):
            if re.search(rf'\bros2 lifecycle \w+ {re.escape(name)}\b', snippet):
                wanted[f'{name}/change_state'] = 'service'
            elif re.search(rf'\bros2 service call {re.escape(name)}\b', snippet):
                wanted[name] = 'service'
            else:
                wanted.setdefault(name, 'name')
    return wanted


@dataclass
class Block:
    """A block of shell, with the prose around it (back to the previous block or heading,
    on to the next), and `later`: the names of the `ros2` blocks after it, which speak of
    its graph ("against the running graph") and cannot run here."""
    page: Path
    line: int
    lines: list
    prose: str = ''
    later: dict = field(default_factory=dict)

    def __str__(self):
        return f'{self.page.relative_to(ROOT)}:{self.line}'

    def words(self, lines=None):
        """The commands of its lines; a line shlex cannot split is no shell (a block of
        Python or YAML), and test_every_command_shown_works reports one that looks like it."""
        found = []
        for line in self.lines if lines is None else lines:
            try:
                found += commands(line)
            except ValueError:
                continue
        return found

    def runs_ros2(self):
        return any(words[0] == 'ros2' for words in self.words())

    def shells(self):
        """The block's lines shell by shell, in order: a `# shell N` comment puts its line
        and the untagged lines after it in shell N."""
        shells, current = {}, '1'
        for line in self.lines:
            tag = SHELL_TAG.search(line)
            current = tag.group(1) if tag else current
            shells.setdefault(current, []).append(line)
        return list(shells.values())

    def key(self):
        """What it runs, shell by shell, without comments: two blocks alike run once."""
        return tuple(tuple(map(tuple, self.words(lines))) for lines in self.shells())

    def nodes(self, lines=None):
        """The fully qualified name of every node its commands (or those of `lines`) start:
        in /vcable, as the docs promise (a `-r __node:=` remap renames it)."""
        names = []
        for words in self.words(lines):
            found = executable(words)
            if found and found[0] in STARTS_NODES:
                renamed = [rule.partition(':=')[2] for rule in remaps(found[1])
                           if rule.startswith('__node:=')]
                names += renamed or STARTS_NODES[found[0]]
        return {f'{NAMESPACE_PATH}/{name}' for name in names}

    def names(self):
        """The /vcable names of its prose's code spans and of `later` (ros_names); none for
        a block that starts no node (the prose after it leads to the next block)."""
        if not self.nodes():
            return {}
        spans = [match.group(2) for match in CODE_SPAN.finditer(self.prose)]
        return {**ros_names(spans), **self.later}


def run_blocks(page):
    """The blocks of the page that run, in order: every block of shell (a fenced ```sh
    block, an indented one) that starts one of the package's nodes, and every block of
    README's tour; none with a `ros2` command (ros2cli is not installed here), whose
    names go to the last block before it that starts nodes."""
    pieces = runs(read(page))
    starts = itertools.accumulate((len(lines) for _, lines in pieces), initial=1)
    section, blocks = None, []
    for at, ((language, lines), line) in enumerate(zip(pieces, starts)):
        if language is None:
            for heading in filter(None, map(HEADING.match, lines)):
                section = heading.group(2)
            continue
        if language not in SHELL:
            continue
        before = pieces[at - 1][1] if at > 0 else []
        after = pieces[at + 1][1] if at + 1 < len(pieces) else []
        cut = max([i + 1 for i, text in enumerate(before) if HEADING.match(text)], default=0)
        end = next((i for i, text in enumerate(after) if HEADING.match(text)), len(after))
        block = Block(page, line, joined(lines), '\n'.join(before[cut:] + after[:end]))
        if block.runs_ros2():
            carrier = next((earlier for earlier in reversed(blocks) if earlier.nodes()), None)
            if carrier and not block.nodes():
                carrier.later.update(ros_names(block.lines))
        elif block.nodes() or (page, section) == TOUR:
            blocks.append(block)
    return blocks


RUN_PAGES = [page for page in PAGES if run_blocks(page)]


def test_the_blocks_that_run_are_found():
    """README's tour runs, step by step, with the names its prose gives; so do the blocks
    that start nodes elsewhere, bags/README.md's recording by hand among them.  A block
    with a `ros2` command does not: its names are looked up on the graph of the block
    before it, and its commands get the static checks above."""
    tour = run_blocks(ROOT / 'README.md')
    assert [sorted(block.nodes()) for block in tour] == [
        sorted(f'/vcable/{name}' for name in NODE_SCHEMAS),
        ['/vcable/vcable_recorder'], [], [],
        ['/vcable/ik_node', '/vcable/mobility_node', '/vcable/trajectory_node',
         '/vcable/winch_sim_2']], tour
    assert [block.names() for block in tour] == [
        {}, {'/vcable/check_mobility': 'service'}, {}, {},
        {'/vcable/winch_1/setpoint': 'name', '/vcable/winch_1/state': 'name',
         '/vcable/ik_node/change_state': 'service', '/vcable/cable_setpoints': 'name'}]
    assert [len(block.shells()) for block in tour] == [1, 2, 1, 1, 1]
    (by_hand,) = run_blocks(ROOT / 'bags' / 'README.md')
    assert len(by_hand.shells()) == 2
    assert by_hand.names() == {'/vcable/vcable_config': 'name', '/vcable/ik_node': 'name'}
    assert {page.relative_to(ROOT).as_posix() for page in RUN_PAGES} == {
        'README.md', 'bags/README.md', 'docs/bags.md', 'docs/nodes.md'}


def repository_view(directory):
    """`directory` made to look like the repository's root with its venv set up: each
    top-level entry linked, and `.venv` the venv this test runs in (the clone's own in CI),
    its entries linked, with a stamp newer than the files it is made from, so that a make
    target sets nothing up.  A block writes its output (a bag) here, not in the repository."""
    for entry in ROOT.iterdir():
        if entry.name not in ('.git', '.venv'):
            (directory / entry.name).symlink_to(entry)
    venv = directory / '.venv'
    venv.mkdir()
    for entry in BIN.parent.iterdir():
        if entry.name != '.installed':
            (venv / entry.name).symlink_to(entry)
    (venv / '.installed').touch()
    return directory


def graph(node):
    """{name: kind} of the live graph as `node` sees it: nodes, topics and services."""
    found = {f'{namespace.rstrip("/")}/{name}': 'node'
             for name, namespace in node.get_node_names_and_namespaces()}
    found.update((name, 'topic') for name, _ in node.get_topic_names_and_types())
    found.update((name, 'service') for name, _ in node.get_service_names_and_types())
    return found


def missing(nodes, names, seen, log):
    """What the graph `seen` and the output `log` do not show yet: the `nodes`, the
    `names` (ros_names), and, where trajectory_node and both winches run, the motion."""
    absent = sorted(nodes - {name for name, kind in seen.items() if kind == 'node'})
    absent += [name for name, kind in names.items()
               if name not in seen or kind == 'service' and seen[name] != 'service']
    moving = {f'{NAMESPACE_PATH}/{name}' for name in ('trajectory_node', *WINCH_NODE_NAMES)}
    if moving <= nodes and MOTION_STARTED not in log:
        absent.append(f'the "{MOTION_STARTED}" log line')
    return absent


class Shell:
    """One shell of a block: its lines in bash, as written, in a process group of its own.
    Each stops at its first failing command (`set -e`), as a reader would; after the lines
    it reports the exit code of the last command, then of each background job (the shell's
    children before the stop; the foreground one, not a child any more, answers 127)."""

    EPILOGUE = (f'\nset +e; echo "{EXIT} $? (the last command)"\n'
                f'for job in $(cat "$DOCS_TEST_JOBS"); do wait "$job" 2>/dev/null; code=$?\n'
                f'  [ $code = 127 ] || echo "{EXIT} $code (job $job)"; done\n')

    def __init__(self, lines, cwd, log, jobs_path):
        self.jobs_path = jobs_path
        jobs_path.write_text('')
        self.process = subprocess.Popen(
            ['bash', '-c', 'set -e\n' + '\n'.join(lines) + self.EPILOGUE], cwd=cwd,
            stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
            env={**os.environ, 'PYTHONUNBUFFERED': '1', 'DOCS_TEST_JOBS': str(jobs_path)})

    def stop(self):
        """SIGINT to its process group, as a Ctrl-C, once its children's ids are in the jobs
        file; its exit code, after STOP_TIMEOUT a SIGKILL of the group (and None)."""
        if self.process.poll() is not None:
            return self.process.returncode
        self.jobs_path.write_text(' '.join(map(str, children(self.process.pid))))
        try:
            os.killpg(self.process.pid, signal.SIGINT)
            return self.process.wait(STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()
            return None


def run_block(block, cwd, probe, session):
    """Run the block's shells (Shell) in `cwd`, a shell once the nodes of the shells before
    it are on the graph (`# shell 1, first`); once the graph shows every node the block
    starts, in /vcable, and every name it names (Block.names), wait for each shell that
    starts no node to end (`make run`), then stop the others with SIGINT, first to last
    ("Ctrl-C after the run").  Every shell, every command of it and every process it
    started must end with exit code 0.  The graph seen and the output."""
    log_path = cwd / f'block-{block.line}.log'
    shells, seen = [], {}

    def wait_for(nodes, names=None):
        def absent():
            seen.clear()
            seen.update(graph(probe))
            return missing(nodes, names or {}, seen, log_path.read_text())
        session.spin_until(lambda: not absent(), GRAPH_TIMEOUT,
                           what=lambda: f'{block}: {", ".join(absent())}\n{log_path.read_text()}')

    with open(log_path, 'w') as log:
        try:
            for at, lines in enumerate(block.shells()):
                wait_for(block.nodes([line for shell in block.shells()[:at] for line in shell]))
                shells.append(Shell(lines, cwd, log, cwd / f'jobs-{block.line}-{at}'))
            wait_for(block.nodes(), block.names())
            for shell, lines in zip(shells, block.shells()):
                if not block.nodes(lines):
                    try:
                        shell.process.wait(END_TIMEOUT)
                    except subprocess.TimeoutExpired:
                        pytest.fail(f'{block}: {lines} still running after {END_TIMEOUT} s')
        finally:
            codes = [shell.stop() for shell in shells]
    output = log_path.read_text()
    assert codes == [0] * len(shells), f'{block}: exit codes {codes}\n{output}'
    exits = re.findall(rf'^{re.escape(EXIT)} (\d+) ', output, re.M)
    jobs = sum(word == '&' for line in block.lines for word in shell_words(line))
    assert exits == ['0'] * (len(shells) + jobs), f'{block}: exit codes {exits}\n{output}'
    return dict(seen), output


RAN = {}    # Block.key(): (the graph seen, the output) of a run in this session


@pytest.mark.parametrize('page', RUN_PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_page_runs_as_written(page, session, tmp_path):
    """The page's blocks (run_blocks) run in order (run_block), from a view of the
    repository (repository_view), in this session's private domain on loopback.  A block
    that runs the same commands as one run before (the tour's on another page) is not run
    again: its nodes and names are looked up in that run's graph."""
    from rclpy.node import Node

    probe = session.add(Node('docs_probe', context=session.context))
    cwd = repository_view(tmp_path)
    for block in run_blocks(page):
        if block.key() not in RAN:
            RAN[block.key()] = run_block(block, cwd, probe, session)
        seen, output = RAN[block.key()]
        absent = missing(block.nodes(), block.names(), seen, output)
        assert not absent, f'{block}: no {", ".join(absent)} on its graph\n{output}'
