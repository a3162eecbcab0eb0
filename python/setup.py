# The cffi extension and package layout; metadata is in pyproject.toml.
from setuptools import setup

setup(
    packages=["sonarbridge", "sonarbridge.experiments", "sonarbridge.importers"],
    package_data={"sonarbridge": ["rigs/*.toml"]},
    cffi_modules=["sonarbridge/_build_ffi.py:ffibuilder"],
)
