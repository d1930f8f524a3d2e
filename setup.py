"""Build hook of stokesfil; everything else is in pyproject.toml.

It ships the top-level ``verification/`` directory (the verification suite as data) inside
the package as ``stokesfil.verification_suite``, so an installed wheel runs ``stokesfil
verify`` (read through :mod:`importlib.resources`), while the checkout keeps one copy of the
suite at its top level. An editable install maps the same name onto that directory.
"""

from setuptools import find_namespace_packages, setup

setup(
    # namespace packages too: a directory without __init__.py still ships
    packages=find_namespace_packages(include=["stokesfil", "stokesfil.*"],
                                     exclude=["*.__pycache__"])
    + ["stokesfil.verification_suite"],
    package_dir={"stokesfil.verification_suite": "verification"},
)
