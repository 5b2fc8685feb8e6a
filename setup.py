"""The one part of the build pyproject.toml cannot say without a warning: the anchor
foot-friction model in C (world/anchor_c.py). Optional: where it does not compile, the
world runs the same model in Python. No floating-point contraction: the same bits as
the Python model."""
from setuptools import Extension, setup

setup(ext_modules=[Extension("world._anchor", sources=["world/_anchor.c"],
                             extra_compile_args=["-O2", "-ffp-contract=off"], optional=True)])
