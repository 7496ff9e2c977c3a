"""pytest setup for the HIL tests: the harness and helper modules live next to the tests."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
