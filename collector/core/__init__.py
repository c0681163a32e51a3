"""Primitives with no domain model: errors, time and quaternion arithmetic, row blocks,
forked children."""
