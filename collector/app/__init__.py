"""The commands' jobs: options, the run pipeline, ingest, convert, validate, build, progress,
schemas."""
