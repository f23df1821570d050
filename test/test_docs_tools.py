"""The per-tool reference pages (docs/tools/*.md) are complete and current.

Every executable has a page that the README and the index link; each flag a CLI tool's parser
takes is on its page; the node parameter tables are the ones generated from the specs (the
same rows ``--help`` prints; the sim's table is the one in docs/interfaces.md), so a new
parameter or flag fails here until it is documented.
"""

from __future__ import annotations

import importlib
import os
import re

import pytest

from conftest import REPO
from test_help import console_scripts

DOCS = os.path.join(REPO, 'docs', 'tools')
CLI_PARSERS = {'replay': 'vehicle_longdyn.cli.replay', 'cycle': 'vehicle_longdyn.cli.cycle',
               'performance': 'vehicle_longdyn.cli.performance',
               'coastdown_fit': 'vehicle_longdyn.cli.coastdown_fit',
               'sweep': 'vehicle_longdyn.cli.sweep',
               'play': 'vehicle_longdyn.nodes.play', 'demo': 'vehicle_longdyn.demo',
               'bag_repair': 'vehicle_longdyn.cli.bag_repair'}


def page(name):
    with open(os.path.join(DOCS, f'{name}.md'), encoding='utf-8') as stream:
        return stream.read()


@pytest.mark.parametrize('name', console_scripts() + ['demo'])
def test_every_executable_has_a_page_linked_from_readme_and_index(name):
    assert os.path.isfile(os.path.join(DOCS, f'{name}.md')), f'docs/tools/{name}.md missing'
    readme = open(os.path.join(REPO, 'README.md'), encoding='utf-8').read()
    assert f'(docs/tools/{name}.md)' in readme
    assert f'({name}.md)' in page('README')
    assert 'Exit status' in page(name) or 'exit status' in page(name)


def _options(module_name):
    parser = importlib.import_module(module_name).build_parser()
    options = set()
    for action in parser._actions:   # argparse has no public list of its option strings
        options.update(s for s in action.option_strings if s.startswith('--'))
    return options - {'--help'}


@pytest.mark.parametrize('name', sorted(CLI_PARSERS))
def test_every_flag_is_documented(name):
    text = page(name)
    missing = sorted(opt for opt in _options(CLI_PARSERS[name])
                     if not re.search(re.escape(opt) + r'\b', text))
    assert not missing, f'docs/tools/{name}.md lacks {missing}'


def test_sim_page_points_to_the_one_parameter_reference():
    assert re.search(r'\(\.\./interfaces\.md#parameter-reference\)', page('sim'))


def test_coastdown_parameter_table_is_generated_from_the_settings():
    from vehicle_longdyn.nodes.coastdown import settings_specs
    from vehicle_longdyn.nodes.help import parameter_table_markdown
    assert parameter_table_markdown(settings_specs()) in page('coastdown')


def test_cruise_parameter_table_is_generated_from_the_settings():
    from vehicle_longdyn.nodes.cruise import settings_specs
    from vehicle_longdyn.nodes.help import parameter_table_markdown
    assert parameter_table_markdown(settings_specs()) in page('cruise')


def test_relative_links_of_the_pages_resolve():
    for name in os.listdir(DOCS):
        text = page(name[:-3])
        for target in re.findall(r'\]\(([^)#:]+)(?:#[^)]*)?\)', text):
            path = os.path.normpath(os.path.join(DOCS, target))
            assert os.path.exists(path), f'docs/tools/{name}: broken link {target}'
