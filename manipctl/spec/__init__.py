"""The file format: strict YAML loading, positions, diagnostics and the pydantic models."""
