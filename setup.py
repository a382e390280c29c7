"""Packaging hook: ship the repository's models/ and scenarios/ inside the wheel.

The MJCF part files and the built-in scenarios live at the repository's top (models/,
scenarios/), where people read and edit them. A wheel must carry them too, so this copies
both into ``mjbench/_data/`` of the build; :mod:`mjbench.resources` finds them there in an
installed wheel and at the repository's top in a checkout or an editable install. Everything
else is in pyproject.toml.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
DATA_FOLDERS = ("models", "scenarios")


class BuildPyWithData(build_py):
    """``build_py`` that also copies models/ and scenarios/ to ``mjbench/_data/`` (not for editable installs)."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install reads the repository's folders in place
        for name in DATA_FOLDERS:
            source = ROOT / name
            if not source.is_dir():
                raise SystemExit(f"setup.py: {source} is missing; build from a full checkout or its sdist")
            target = Path(self.build_lib) / "mjbench" / "_data" / name
            shutil.rmtree(target, ignore_errors=True)
            shutil.copytree(source, target, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


setup(cmdclass={"build_py": BuildPyWithData})
