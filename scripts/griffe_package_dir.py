"""A griffe extension for the documentation site: the subpackages pyproject.toml maps from
top-level folders (``package-dir``: ``backends/`` is ``skatesim.backends``, ...) are
attached to ``skatesim`` so mkdocstrings finds them by their import names.

Griffe reads a package from its folder, and these folders are not inside ``skatesim/``.
Used by mkdocs.yml (``extensions: [scripts/griffe_package_dir.py]``).
"""
from __future__ import annotations

import tomllib
from pathlib import Path

import griffe

ROOT = Path(__file__).resolve().parent.parent


def mapped_subpackages(root: Path = ROOT) -> dict[str, Path]:
    """``{"backends": ROOT/"backends", ...}``: the ``skatesim.*`` entries of pyproject's package-dir."""
    config = tomllib.loads((root / "pyproject.toml").read_text())
    package_dir = config["tool"]["setuptools"].get("package-dir", {})
    return {name.split(".", 1)[1]: root / folder for name, folder in package_dir.items()
            if name.startswith("skatesim.") and name.count(".") == 1}


class PackageDir(griffe.Extension):
    """Attach each mapped folder to the ``skatesim`` package as the subpackage it installs as."""

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs) -> None:
        if pkg.name != "skatesim":
            return
        for name, folder in mapped_subpackages().items():
            if name in pkg.members or not (folder / "__init__.py").is_file():
                continue
            sub = griffe.GriffeLoader(extensions=loader.extensions, docstring_parser=loader.docstring_parser,
                                      docstring_options=loader.docstring_options,
                                      modules_collection=griffe.ModulesCollection()).load(folder)
            sub.name = name
            pkg.set_member(name, sub)
