# The fixtures of the firmware tests; their helpers live in fwhelpers.py (importable by name, unlike a
# conftest module, whose name every test folder shares).
from fwhelpers import _toolchain, harness_bin, host_tool, paper_dir, paper_header, profile, profile_dir  # noqa: F401
