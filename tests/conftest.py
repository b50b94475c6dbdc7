import os
import sys

# The slow reference implementations in tests/reference.py are imported by name.
sys.path.insert(0, os.path.dirname(__file__))
