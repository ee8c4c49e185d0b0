"""PGDE offspring generator (see docs/generator.md)."""
