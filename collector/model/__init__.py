"""The neutral models the layers exchange: streams, recording and manifest, recipe, compiled
recording, sync diagnostics, report, dataset index. Nothing here reads or writes a file format."""
