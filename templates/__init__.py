"""Jinja2 templates of the rendered artifacts, shipped as the package ``jetgen.templates``."""
