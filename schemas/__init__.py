"""JSON Schemas of every file collector writes, installed as ``collector.schemas_data``."""
