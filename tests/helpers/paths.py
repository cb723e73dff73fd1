"""Where the tests find the repository and the shared data."""
import os

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.path.join(ROOT, "..", "shared")
SUNNYBROOK_CASES = os.path.join(SHARED, "data", "sunnybrook")
SUNNYBROOK = os.path.join(SUNNYBROOK_CASES, "SC-HF-I-2", "dicom")
CLI = os.path.join(ROOT, "tools", "cli.py")
