"""The examples in the package's docstrings run as shown."""

import doctest

import pytest

import underwater_nav
import underwater_nav.adversary
import underwater_nav.attack


@pytest.mark.parametrize("module", [underwater_nav, underwater_nav.adversary, underwater_nav.attack])
def test_docstring_examples(module):
    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0
