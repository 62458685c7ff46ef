"""Package data, installed as scenegen.resources.manifests (see pyproject.toml)."""
