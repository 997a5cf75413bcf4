"""What the reading tests share: the case file that ``estimate`` takes."""

import pytest

from tests.clirun import unknown_case


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    return unknown_case(tmp_path_factory.mktemp("case"))
