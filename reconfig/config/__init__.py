"""Reading scenes and settings: TOML tables, validation, the scene dataclasses."""
