"""Package data, installed as scenegen.resources.materials (see pyproject.toml)."""
