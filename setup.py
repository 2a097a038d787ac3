"""Package discovery for setuptools (the rest of the build is in pyproject.toml).

The folders ``runtime/`` and ``export/`` are installed as ``bislim6d.runtime`` and
``bislim6d.export``. Every package below them is found here, so a new subpackage can
never be left out of a wheel; pyproject.toml's ``packages.find`` cannot add the
``bislim6d.`` prefix to what it finds.
"""

from setuptools import find_packages, setup

FOLDERS = {"bislim6d.runtime": "runtime", "bislim6d.export": "export"}

setup(
    package_dir=FOLDERS,
    packages=[
        f"bislim6d.{name}"
        for folder in FOLDERS.values()
        for name in find_packages(include=[folder, f"{folder}.*"])
    ],
)
