"""Sphinx configuration of the workbench's API reference (``make docs``, warnings are errors)."""

project = "workbench"
author = "the workbench developers"
copyright = "2026, the workbench developers"
extensions = ["sphinx.ext.autodoc", "numpydoc", "myst_parser"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
autodoc_default_options = {"members": True, "undoc-members": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_validation_checks = set()
numpydoc_xref_param_type = False
html_theme = "alabaster"
suppress_warnings = ["myst.header"]
