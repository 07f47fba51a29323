"""The examples in the package's docstrings run as shown."""

import doctest

import underwater_nav


def test_package_docstring_examples():
    result = doctest.testmod(underwater_nav)
    assert result.attempted > 0 and result.failed == 0
