"""Files in and out: input backends and their one cleaning stage, output formats, the text
parser, atomic file-system operations."""
