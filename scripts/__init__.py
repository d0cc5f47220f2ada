"""baryon's Python tools (installed as the package `baryon_tools`, see
pyproject.toml; each module also runs as a script from scripts/)."""
