"""PGDE offspring generator (see docs/dev/pgde_generator.md)."""
