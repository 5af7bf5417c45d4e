"""setuptools entry for the cffi extension; the metadata lives in pyproject.toml.

``cffi_modules`` runs roughgas_service/_build_kernel.py, which links the kernel's static archive
(../build/libroughgas.a, or $ROUGHGAS_KERNEL_DIR) into ``roughgas_service._kernel``.
"""
from setuptools import setup

setup(cffi_modules=["roughgas_service/_build_kernel.py:ffibuilder"])
