# Copyright 2026 The adaptive_regulator developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The docs agree with the tree and with the commands.

- Every relative link in README.md, CHANGELOG.md and docs/**/*.md resolves to a file,
  and every `#anchor` to a heading of the target page (GitHub's slugs).
- Every `--flag` that a page shows on a command line exists in that command's parser.
  The commands are the installed console scripts of this distribution; each one's flags
  come from its own `--help`. A command line is a line of a code block, or an inline
  code span, that starts with the command's name (optionally `.venv/bin/`); what
  follows `--ros-args` is ROS's and is not checked.
- docs/commands.md shows every flag of every command, and only those.
- Every `python -m MODULE` on a page names a module of the tree.
"""

import contextlib
import functools
import importlib.metadata
import io
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAGES = sorted([ROOT / 'README.md', ROOT / 'CHANGELOG.md', *(ROOT / 'docs').rglob('*.md')])
DIST = 'adaptive_regulator'
COMMANDS_PAGE = ROOT / 'docs' / 'commands.md'
# The node executables read argv with its program name, as ROS executables do, so their
# --help needs one.
ROS_ARGV = ('record', 'controller', 'sim')
# Options of other programs that the pages name on their own, in inline code.
OTHER_PROGRAMS = {'--params-file': 'ROS', '--nthreads': 'dask worker', '--native': 'py-spy',
                  '--durations': 'pytest', '--clock': 'ros2 bag play'}

LINK = re.compile(r'(?<!!)\[[^\]]*\]\(([^)\s]+)(?:\s+"[^"]*")?\)|!\[[^\]]*\]\(([^)\s]+)\)')
HEADING = re.compile(r'^(#{1,6})\s+(.*?)\s*#*\s*$')
FENCE = re.compile(r'^\s*(```|~~~)')
INLINE = re.compile(r'(`+)(.+?)\1')
FLAG = re.compile(r'(?<![\w-])--[A-Za-z0-9][\w-]*')
PYTHON_M = re.compile(r'python3?\s+-m\s+([A-Za-z_][\w.]*)')


def slug(heading):
    """Return GitHub's anchor of a heading: lowercase, spaces to '-', punctuation dropped."""
    text = re.sub(r'`|\*\*|__', '', heading)
    text = re.sub(r'\[([^\]]*)\]\([^)]*\)', r'\1', text)
    return re.sub(r'[^\w\- ]', '', text.strip().lower()).replace(' ', '-')


def split_page(text):
    """Return (prose lines, code-block lines) of a Markdown page, fences left out."""
    prose, code, in_code = [], [], False
    for line in text.splitlines():
        if FENCE.match(line):
            in_code = not in_code
        elif in_code:
            code.append(line)
        else:
            prose.append(line)
    return prose, code


def anchors(path):
    """Return the anchors of a page's headings, with GitHub's -1, -2 suffixes for repeats."""
    seen, out = {}, set()
    for line in split_page(path.read_text())[0]:
        match = HEADING.match(line)
        if match:
            base = slug(match.group(2))
            count = seen.get(base, 0)
            seen[base] = count + 1
            out.add(base if count == 0 else f'{base}-{count}')
    return out


def link_errors(page, root=ROOT):
    """Return the relative links of a page that miss their file or their heading."""
    errors = []
    prose = '\n'.join(split_page(page.read_text())[0])
    prose = INLINE.sub('', prose)
    for match in LINK.finditer(prose):
        target = match.group(1) or match.group(2)
        if re.match(r'[a-z][a-z0-9+.-]*:', target):
            continue
        file_part, _, anchor = target.partition('#')
        dest = (page.parent / file_part).resolve() if file_part else page
        if not dest.exists():
            errors.append(f'{page.relative_to(root)}: {target}: no such file')
        elif anchor and (dest.suffix != '.md' or anchor not in anchors(dest)):
            errors.append(f'{page.relative_to(root)}: {target}: no such heading')
    return errors


def code_lines(text):
    """Return a page's code-block lines (continuations joined) and its inline code spans."""
    prose, code = split_page(text)
    joined, pending = [], ''
    for line in code:
        if line.rstrip().endswith('\\'):
            pending += line.rstrip()[:-1] + ' '
            continue
        joined.append(pending + line)
        pending = ''
    return joined + [m.group(2) for line in prose for m in INLINE.finditer(line)]


def shown_flags(text, names):
    """Return each command's flags on the page's lines that start with its name, whole lines."""
    shown = {name: set() for name in names}
    for candidate in code_lines(text):
        words = candidate.strip().removeprefix('$ ').split()
        if words and words[0].removeprefix('.venv/bin/') in names:
            shown[words[0].removeprefix('.venv/bin/')] |= set(FLAG.findall(candidate))
    return shown


def command_lines(text, names):
    """Return (command, words) for each command line of a page: code blocks, inline code."""
    found = []
    for candidate in code_lines(text):
        for part in re.split(r'&&|\|\||;|\|', candidate.split(' #')[0]):
            words = part.strip().removeprefix('$ ').split()
            if not words:
                continue
            name = words[0].removeprefix('.venv/bin/')
            if name in names:
                if '--ros-args' in words:
                    words = words[:words.index('--ros-args')]
                found.append((name, words[1:]))
    return found


def flag_errors(text, flags):
    """
    Return the flags that a page shows for a command and the command's parser lacks.

    An inline code span that starts with a flag (`--friction both`) names no command: its
    flags must exist in some command's parser, or be another program's.
    """
    errors = []
    known = set(OTHER_PROGRAMS).union(*flags.values())
    for span in INLINE.finditer('\n'.join(split_page(text)[0])):
        if span.group(2).startswith('--'):
            errors += [f'any {f}' for f in FLAG.findall(span.group(2)) if f not in known]
    for name, words in command_lines(text, flags):
        for word in words:
            for flag in FLAG.findall(word.split('=')[0]):
                if flag not in flags[name]:
                    errors.append(f'{name} {flag}')
    return errors


def help_flags(name, main):
    """Return the options that a command's --help lists."""
    out = io.StringIO()
    argv = [name, '--help'] if name in ROS_ARGV else ['--help']
    with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
        main(argv)
    assert 'usage:' in out.getvalue(), f'{name} --help printed no usage'
    return set(FLAG.findall(out.getvalue())) | {'--help'}


@functools.cache
def command_flags():
    """Return each console script of the distribution, with the options of its parser."""
    scripts = {ep.name: ep for ep in importlib.metadata.entry_points(group='console_scripts')
               if ep.dist is not None and ep.dist.name.replace('-', '_') == DIST}
    assert scripts, 'the package is not installed (make setup)'
    return {name: help_flags(name, ep.load()) | {'--ros-args'} for name, ep in scripts.items()}


def commands_page_errors(text, flags):
    """Return the flags of a parser that the page lacks, and the page's flags no parser has."""
    shown = shown_flags(text, flags)
    errors = []
    for name in sorted(flags):
        errors += [f'{name} {f}: not on the page' for f in sorted(
            flags[name] - shown[name] - {'--help', '--ros-args'} - set(OTHER_PROGRAMS))]
        errors += [f'{name} {f}: no such flag' for f in sorted(shown[name] - flags[name])]
    return errors


def placeholder(module):
    """Tell whether MODULE is a pattern (`tools.commands.COMMAND`, `tools.<module>`)."""
    return module.endswith('.') or any(part.isupper() for part in module.split('.'))


def module_exists(module):
    """Tell whether MODULE is a module or package of this tree."""
    path = ROOT.joinpath(*module.split('.'))
    return path.with_suffix('.py').is_file() or (path / '__init__.py').is_file()


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_links_resolve(page):
    assert link_errors(page) == []


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_flags_exist(page):
    assert flag_errors(page.read_text(), command_flags()) == []


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_python_m_modules_exist(page):
    text = '\n'.join(m.group(2) for m in INLINE.finditer(page.read_text()))
    text += '\n' + '\n'.join(split_page(page.read_text())[1])
    missing = [m for m in PYTHON_M.findall(text)
               if m.split('.')[0] in (DIST, 'sim_bridge') and not placeholder(m)
               and not module_exists(m)]
    assert missing == []


def test_a_flag_that_does_not_exist_fails(tmp_path):
    """The checks catch a synthetic page's unknown flag, dead link and dead anchor."""
    flags = command_flags()
    page = tmp_path / 'page.md'
    page.write_text('# A page\n\n## Section two\n\n'
                    '[ok](#section-two) [bad anchor](#section-three) [gone](missing.md)\n\n'
                    '```bash\n.venv/bin/tune config/paper_two_link.yaml --trials 5 \\\n'
                    '    --no-friction\n'
                    'controller --ros-args --params-file x.yaml -p autostart:=false\n'
                    '$ sim --gui --ros-args -p gui:=true\n'
                    '```\n\n'
                    'Run `verdict X.yaml --candidates S.json --timeout 60 --bogus` or '
                    '`demo --mode realtime --rate 500`, with `--friction both` but not '
                    '`--no-friction`.\n')
    assert '--trials' in flags['tune'] and '--candidates' in flags['verdict']
    assert flag_errors(page.read_text(), flags) == [
        'any --no-friction', 'tune --no-friction', 'sim --gui', 'verdict --bogus']
    assert [e.split(': ', 1)[1] for e in link_errors(page, tmp_path)] == [
        '#section-three: no such heading', 'missing.md: no such file']


def test_the_commands_page_shows_every_flag_of_every_command():
    assert commands_page_errors(COMMANDS_PAGE.read_text(), command_flags()) == []


def test_a_flag_missing_from_the_commands_page_fails():
    flags = {'demo': {'--duration', '--rate', '--help', '--ros-args'}, 'bound': {'--help'}}
    page = ('```bash\ndemo [--duration S] \\\n    [--bogus | --duration S]\n```\n\n'
            'Then `bound X.yaml`.\n')
    assert commands_page_errors(page, flags) == ['demo --rate: not on the page',
                                                 'demo --bogus: no such flag']


def test_slug_follows_github():
    assert slug('Scale-out: local workers and Dask') == 'scale-out-local-workers-and-dask'
    assert slug('`~/state` layout') == 'state-layout'
    assert slug('Gain conditions (32)-(33)') == 'gain-conditions-32-33'
    assert slug("The controller's callback") == 'the-controllers-callback'
    assert slug('`bound PARAMS.yaml [MORE.yaml ...]`') == 'bound-paramsyaml-moreyaml-'
