"""The recipes of the registered layouts, installed as ``collector.pipelines`` (package data)."""
