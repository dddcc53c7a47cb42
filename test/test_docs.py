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
"""

import functools
import itertools
import re
import shlex
import subprocess
import sys
import unicodedata
from importlib.metadata import distribution
from operator import itemgetter

import pytest

from support.package_files import BIN, ROOT, executables
from vcable_ros.contract import NAMESPACE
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
    """The page's lines as runs, [(is_code, lines)]: one run of code lines per fenced or
    indented code block, the prose between them (a fence line is a blank prose line)."""
    tagged = []
    fenced = False
    previous_blank = True
    for line in text.split('\n'):
        if FENCE.match(line):
            fenced = not fenced
            tagged.append((False, ''))
        elif fenced or (line.startswith(('    ', '\t')) and previous_blank and line.strip()):
            tagged.append((True, line))
            # An indented block goes on while lines stay indented.
            previous_blank = not fenced
            continue
        else:
            tagged.append((False, line))
        previous_blank = not line.strip()
    return [(is_code, [line for _, line in group])
            for is_code, group in itertools.groupby(tagged, key=itemgetter(0))]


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
    prose = [line if not is_code else '' for is_code, lines in pieces for line in lines]
    return '\n'.join(prose), [line for is_code, lines in pieces if is_code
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


def commands(snippet):
    """The commands of one line of shell: lists of words, split at separators.  A `|`
    inside a word (`constant|smooth`, a synopsis's alternatives) is not a pipe."""
    lexer = shlex.shlex(re.sub(r'(?<=\S)\|(?=\S)', '/', snippet), posix=True,
                        punctuation_chars=True)
    lexer.whitespace_split = True
    segments = [[]]
    for word in lexer:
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
        from vcable_ros.nodes.bringup import FIXED, NODE_SCHEMAS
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
