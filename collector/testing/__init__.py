"""Test support for collector and its plug-ins: the simulator of raw recordings with exact
truth, and the contract suites every input backend and format passes."""
