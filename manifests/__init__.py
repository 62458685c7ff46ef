"""Package data: mapped into the installed package as scenegen.resources.manifests (pyproject.toml)."""
