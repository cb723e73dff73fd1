"""Where the tests find the repository and the shared data."""
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.path.join(ROOT, "..", "shared")
SUNNYBROOK_CASES = os.path.join(SHARED, "data", "sunnybrook")
SUNNYBROOK = os.path.join(SUNNYBROOK_CASES, "SC-HF-I-2", "dicom")
CLI = os.path.join(ROOT, "tools", "cli.py")
NO_SUNNYBROOK = "the Sunnybrook studies are not beside the repository (../shared/data/sunnybrook)"


def sunnybrook_case(name: str = "SC-HF-I-2") -> str:
    """The folder of a shared Sunnybrook case, or the test skipped with the one reason."""
    folder = os.path.join(SUNNYBROOK_CASES, name)
    if not os.path.isdir(folder):
        pytest.skip(NO_SUNNYBROOK)
    return folder
