"""Package data: mapped into the installed package as scenegen.resources.materials (pyproject.toml)."""
