"""``--help`` of the nodes, and the parameter tables of their reference pages: one place.

A node's ``main()`` passes a :class:`NodeHelp` to :func:`~vehicle_longdyn.nodes.common.run_node`;
``-h``/``--help`` before ``--ros-args`` then prints the usage, what the node does, its topics
and every parameter (name, type, default, unit, allowed range, whether it can change at run
time, meaning) and returns 0 before rclpy is initialised: nothing starts, nothing is written.

The parameters are ``(name, default, metadata)`` triples, the shape of
:func:`vehicle_longdyn.io.config.parameter_specs`; the metadata keys read are ``unit``,
``desc``, ``lo``, ``hi``, ``lo_open``, ``hi_open``, ``choices`` and ``runtime`` (missing keys
mean none). :func:`parameter_table_markdown` renders the same rows for ``docs/tools/*.md``
(a test checks the pages are current), so ``--help`` and the pages cannot disagree.

No rclpy import here: ``--help`` is fast and works without a ROS environment.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import os
import shutil
import textwrap
from typing import Any, Callable, Iterable, List, Optional, Sequence, Tuple

HELP_FLAGS = ('-h', '--help')
ParameterSpec = Tuple[str, Any, dict]


def wants_help(argv: Optional[Sequence[str]]) -> bool:
    """True when ``-h``/``--help`` is among the node's own arguments (before ``--ros-args``)."""
    args = list(argv or [])[1:]
    if '--ros-args' in args:
        args = args[:args.index('--ros-args')]
    return any(arg in HELP_FLAGS for arg in args)


def _type_and_default(default: Any) -> Tuple[str, str]:
    if isinstance(default, tuple):
        return 'double[]', '[' + ', '.join(f'{v:g}' for v in default) + ']'
    if isinstance(default, bool):
        return 'bool', str(default).lower()
    if isinstance(default, float):
        return 'double', f'{default:g}'
    if isinstance(default, int):
        return 'int', str(default)
    return 'string', repr(default) if default == '' else str(default)


def _allowed(meta: dict) -> str:
    if meta.get('choices'):
        return 'one of ' + ' | '.join(meta['choices'])
    parts = []
    if meta.get('lo') is not None:
        parts.append(('> ' if meta.get('lo_open') else '>= ') + f"{meta['lo']:g}")
    if meta.get('hi') is not None:
        parts.append(('< ' if meta.get('hi_open') else '<= ') + f"{meta['hi']:g}")
    return ' and '.join(parts) if parts else 'any'


def parameter_rows(specs: Iterable[ParameterSpec]) -> List[Tuple[str, ...]]:
    """``(name, type, default, unit, allowed, run time, meaning)`` strings per parameter."""
    rows = []
    for name, default, meta in specs:
        kind, shown = _type_and_default(default)
        rows.append((name, kind, shown, meta.get('unit') or '', _allowed(meta),
                     'yes' if meta.get('runtime') else 'no', meta.get('desc') or ''))
    return rows


def parameter_table_markdown(specs: Iterable[ParameterSpec]) -> str:
    """The parameter table of a reference page (Markdown, one row per parameter)."""
    lines = ['| parameter | type | default | unit | allowed | run time | meaning |',
             '|---|---|---|---|---|---|---|']
    for name, kind, shown, unit, allowed, runtime, desc in parameter_rows(specs):
        cells = [c.replace('|', '\\|') for c in (unit, allowed, desc)]
        lines.append(f'| `{name}` | {kind} | `{shown}` | {cells[0]} | {cells[1]} | {runtime} | '
                     f'{cells[2]} |')
    return '\n'.join(lines) + '\n'


def parameter_table_text(specs: Iterable[ParameterSpec], width: int = 100) -> str:
    """The parameters as aligned plain text for a terminal (meaning wrapped below)."""
    rows = parameter_rows(specs)
    head = ('name', 'type', 'default', 'unit', 'allowed', 'run time')
    cols = [max([len(head[i])] + [len(r[i]) for r in rows]) for i in range(len(head))]
    cols[2] = min(cols[2], 24)
    out = ['  ' + '  '.join(h.ljust(cols[i]) for i, h in enumerate(head)).rstrip()]
    for row in rows:
        out.append('  ' + '  '.join(row[i].ljust(cols[i]) for i in range(len(head))).rstrip())
        if row[6]:
            out.extend(textwrap.wrap(row[6], width=max(40, width - 6),
                                     initial_indent='      ', subsequent_indent='      '))
    return '\n'.join(out)


@dataclass(frozen=True)
class NodeHelp:
    """What ``NODE --help`` prints.

    ``parameters`` is called only when the help is printed (it may import the config specs).
    """

    prog: str
    summary: str
    parameters: Callable[[], Iterable[ParameterSpec]] = lambda: ()
    usage: str = '[--ros-args [--params-file FILE] [-p NAME:=VALUE] [-r FROM:=TO] ...]'
    details: str = ''
    reference: str = ''

    def text(self, width: Optional[int] = None) -> str:
        width = width or min(shutil.get_terminal_size((100, 24)).columns, 120)
        parts = [f'usage: {self.prog} [-h] {self.usage}',
                 f'       ros2 run vehicle_longdyn {self.prog} [-h] {self.usage}', '',
                 textwrap.fill(' '.join(self.summary.split()), width)]
        if self.details:
            parts += ['', self.details.rstrip()]
        specs = list(self.parameters())
        if specs:
            parts += ['', 'parameters (set with --ros-args -p NAME:=VALUE or --params-file FILE; '
                      '"run time: yes" = ros2 param set works while it runs):',
                      parameter_table_text(specs, width)]
        parts += ['', 'options:', '  -h, --help  show this help and exit (starts nothing, '
                  'writes nothing)']
        if self.reference:
            parts += ['', f'reference: {self.reference}']
        return '\n'.join(parts)

    @classmethod
    def of_node(cls, prog: str, parameter_sets: Sequence[Any], summary: str,
                **kwargs) -> 'NodeHelp':
        """The help of the node ``prog`` that declares ``parameter_sets``
        (:class:`~vehicle_longdyn.io.parameter_set.ParameterSet`); its reference page is
        :func:`reference_page`. ``.parameters()`` lists their specs (the docs tables use it)."""
        return cls(prog=prog, summary=summary, reference=reference_page(prog),
                   parameters=functools.partial(specs_of, tuple(parameter_sets)), **kwargs)


def specs_of(parameter_sets: Sequence[Any]) -> List[ParameterSpec]:
    """The (name, default, metadata) triples of ``parameter_sets``, in order."""
    return [spec for parameter_set in parameter_sets for spec in parameter_set.specs()]


def print_help_if_asked(node_help: Optional[NodeHelp], argv: Optional[Sequence[str]],
                        write: Callable[[str], Any] = print) -> bool:
    """Print ``node_help`` and return True when ``argv`` asks for it (the caller returns 0)."""
    if node_help is None or not wants_help(argv):
        return False
    write(node_help.text())
    return True


def reference_page(prog: str) -> str:
    """The reference page of an executable, relative to the repository root."""
    return os.path.join('docs', 'tools', f'{prog}.md')


__all__ = ['NodeHelp', 'parameter_rows', 'parameter_table_markdown', 'parameter_table_text',
           'print_help_if_asked', 'reference_page', 'specs_of', 'wants_help']
